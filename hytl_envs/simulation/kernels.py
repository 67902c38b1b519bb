"""numba kernels of :class:`hytl_envs.simulation.FastController`: one control step of robosuite's OSC_POSE.

:func:`osc_control_step` runs all the MuJoCo substeps of one control step in compiled code. It
calls MuJoCo (``mj_step1``, ``mj_jacSite``, ``mj_step2``; ``mj_forward`` and ``mj_step`` without
lite physics) and numpy's own BLAS (``cblas_dgemv``) through their C entry points, whose
addresses are passed in as integers, so that the compiled code can be cached on disk
(``cache=True``: a function that referenced a ctypes function object could not be).

Bitwise equality with robosuite is the design rule, since any rounding difference is amplified
by contacts over an episode:

- robosuite's own numba functions (``opspace_matrices``, ``nullspace_torques``,
  ``orientation_error``) are called as they are;
- where robosuite calls ``np.dot`` from Python on a matrix and a vector, numpy calls
  ``cblas_dgemv`` of the OpenBLAS it bundles (with FMA kernels whose rounding a plain loop does
  not reproduce); :func:`_gemv` makes the same call with the same arguments;
- element-wise arithmetic is written in the order robosuite's numpy expressions evaluate it
  (numba, without ``fastmath``, neither fuses nor reorders floating-point operations).

Importing this module imports numba and robosuite.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error

#: Indexes into the function-address array passed to :func:`osc_control_step`.
MJ_STEP1, MJ_STEP2, MJ_FORWARD, MJ_STEP, MJ_JACSITE, CBLAS_DGEMV = range(6)
#: CBLAS enum values.
CBLAS_ROW_MAJOR, CBLAS_COL_MAJOR, CBLAS_NO_TRANS = 101, 102, 111

_VOID_PTR = ir.IntType(8).as_pointer()


def _njit(function):
    """``numba.njit(cache=True)``, or without the on-disk cache where numba finds no writable place for it.

    numba caches next to this file when it can, else in its user-wide cache directory
    (``NUMBA_CACHE_DIR``); with neither writable it refuses ``cache=True`` at decoration time.
    """
    try:
        return numba.njit(cache=True)(function)
    except RuntimeError:
        return numba.njit(cache=False)(function)


_DOUBLE_PTR = ir.DoubleType().as_pointer()


def _as_i64(builder: ir.IRBuilder, value: ir.Value) -> ir.Value:
    width = value.type.width
    if width == 64:
        return value
    return builder.zext(value, ir.IntType(64)) if width < 64 else builder.trunc(value, ir.IntType(64))


@intrinsic
def _call_model_data(typingctx, function, model, data):
    """Call ``void function(const mjModel*, mjData*)`` at the address ``function``."""

    def codegen(context, builder, signature, args):
        function_type = ir.FunctionType(ir.VoidType(), [_VOID_PTR, _VOID_PTR])
        pointer = builder.inttoptr(_as_i64(builder, args[0]), function_type.as_pointer())
        builder.call(
            pointer,
            [
                builder.inttoptr(_as_i64(builder, args[1]), _VOID_PTR),
                builder.inttoptr(_as_i64(builder, args[2]), _VOID_PTR),
            ],
        )
        return context.get_dummy_value()

    return types.void(function, model, data), codegen


@intrinsic
def _call_jac_site(typingctx, function, model, data, jacp, jacr, site_id):
    """Call ``mj_jacSite(m, d, jacp, jacr, site_id)`` at the address ``function``."""

    def codegen(context, builder, signature, args):
        function_type = ir.FunctionType(
            ir.VoidType(), [_VOID_PTR, _VOID_PTR, _DOUBLE_PTR, _DOUBLE_PTR, ir.IntType(32)]
        )
        pointer = builder.inttoptr(_as_i64(builder, args[0]), function_type.as_pointer())
        builder.call(
            pointer,
            [
                builder.inttoptr(_as_i64(builder, args[1]), _VOID_PTR),
                builder.inttoptr(_as_i64(builder, args[2]), _VOID_PTR),
                builder.inttoptr(_as_i64(builder, args[3]), _DOUBLE_PTR),
                builder.inttoptr(_as_i64(builder, args[4]), _DOUBLE_PTR),
                builder.trunc(_as_i64(builder, args[5]), ir.IntType(32)),
            ],
        )
        return context.get_dummy_value()

    return types.void(function, model, data, jacp, jacr, site_id), codegen


@intrinsic
def _call_dgemv(typingctx, function, order, rows, cols, lda, matrix, vector, out):
    """``out = matrix @ vector`` through ILP64 ``cblas_dgemv(order, NoTrans, rows, cols, 1, A, lda, x, 1, 0, y, 1)``."""

    def codegen(context, builder, signature, args):
        i32, i64, double = ir.IntType(32), ir.IntType(64), ir.DoubleType()
        function_type = ir.FunctionType(
            ir.VoidType(),
            [i32, i32, i64, i64, double, _DOUBLE_PTR, i64, _DOUBLE_PTR, i64, double, _DOUBLE_PTR, i64],
        )
        pointer = builder.inttoptr(_as_i64(builder, args[0]), function_type.as_pointer())
        one = ir.Constant(i64, 1)
        builder.call(
            pointer,
            [
                builder.trunc(_as_i64(builder, args[1]), i32),
                ir.Constant(i32, CBLAS_NO_TRANS),
                _as_i64(builder, args[2]),
                _as_i64(builder, args[3]),
                ir.Constant(double, 1.0),
                builder.inttoptr(_as_i64(builder, args[5]), _DOUBLE_PTR),
                _as_i64(builder, args[4]),
                builder.inttoptr(_as_i64(builder, args[6]), _DOUBLE_PTR),
                one,
                ir.Constant(double, 0.0),
                builder.inttoptr(_as_i64(builder, args[7]), _DOUBLE_PTR),
                one,
            ],
        )
        return context.get_dummy_value()

    return types.void(function, order, rows, cols, lda, matrix, vector, out), codegen


@_njit
def _gemv(dgemv, matrix, vector, out):
    """``out[:] = np.dot(matrix, vector)`` exactly as numpy computes it (same BLAS call).

    numpy passes a C-contiguous matrix as row-major and any other (here: F-contiguous) one as
    column-major; ``vector`` and ``out`` must be contiguous.
    """
    rows, cols = matrix.shape
    itemsize = matrix.itemsize
    if matrix.strides[1] == itemsize and matrix.strides[0] == cols * itemsize:
        order, lda = CBLAS_ROW_MAJOR, max(cols, 1)
    elif matrix.strides[0] == itemsize and matrix.strides[1] == rows * itemsize:
        order, lda = CBLAS_COL_MAJOR, max(rows, 1)
    else:
        raise ValueError("_gemv needs a C- or F-contiguous matrix")
    _call_dgemv(dgemv, order, rows, cols, lda, matrix.ctypes.data, vector.ctypes.data, out.ctypes.data)


@_njit
def osc_control_step(
    functions,
    model,
    data,
    n_substeps,
    lite_physics,
    update_first,
    qpos,
    qvel,
    qM,
    qfrc_bias,
    site_xpos,
    site_xmat,
    ctrl,
    site_id,
    qpos_index,
    qvel_index,
    actuator_index,
    mass_index,
    goal_pos,
    goal_ori,
    kp,
    kd,
    initial_joint,
    uncouple,
    ctrl_low,
    ctrl_high,
    jacp,
    jacr,
    ref_pos,
    ref_ori_mat,
    ref_pos_vel,
    ref_ori_vel,
    J_pos,
    J_ori,
    J_full,
    joint_pos,
    joint_vel,
    mass_matrix,
    torques,
    last_qpos,
    last_qvel,
):
    """Run the ``n_substeps`` MuJoCo substeps of one control step of robosuite's OSC_POSE.

    Per substep, as ``BaseEnv.step`` → ``FixedBaseRobot.control`` →
    ``OperationalSpaceController.run_controller`` with absolute world-frame goals on a fixed
    base: ``mj_step1`` (lite physics; else ``mj_forward`` twice, the env's and the controller
    update's), the controller's state update (``Controller.update``), the OSC torques, their
    clipping to the actuators' control range into ``ctrl``, then ``mj_step2`` (else ``mj_step``).
    The gripper's ``ctrl`` is constant over a control step and set by the caller.

    With ``update_first`` false the first substep uses the controller state passed in
    (``ref_pos`` … ``mass_matrix``) instead of refreshing it. ``ref_pos`` … ``torques`` are left holding the controller state of the last substep (what
    robosuite's controller holds after ``env.step``), ``last_qpos`` / ``last_qvel`` the joint
    state the last substep's controllers read.
    """
    n_arm = qvel_index.shape[0]
    desired_force = np.empty(3)
    desired_torque = np.empty(3)
    vel_pos_error = np.empty(3)
    vel_ori_error = np.empty(3)
    decoupled_force = np.empty(3)
    decoupled_torque = np.empty(3)
    desired_wrench = np.empty(6)
    decoupled_wrench = np.empty(6)
    for substep in range(n_substeps):
        if lite_physics:
            _call_model_data(functions[MJ_STEP1], model, data)
        else:
            _call_model_data(functions[MJ_FORWARD], model, data)
            _call_model_data(functions[MJ_FORWARD], model, data)

        # Controller.update (_update_single_reference, joint state, mass matrix). robosuite
        # skips it while the controller's new_update flag is down (after a reset, until its
        # first run_controller): that substep then runs on the cached state.
        if substep > 0 or update_first:
            _call_jac_site(functions[MJ_JACSITE], model, data, jacp.ctypes.data, jacr.ctypes.data, site_id)
            for i in range(3):
                ref_pos[i] = site_xpos[site_id, i]
                for j in range(3):
                    ref_ori_mat[i, j] = site_xmat[site_id, 3 * i + j]
            _gemv(functions[CBLAS_DGEMV], jacp, qvel, ref_pos_vel)
            _gemv(functions[CBLAS_DGEMV], jacr, qvel, ref_ori_vel)
            for j in range(n_arm):
                column = qvel_index[j]
                for i in range(3):
                    J_pos[i, j] = jacp[i, column]
                    J_ori[i, j] = jacr[i, column]
                    J_full[i, j] = jacp[i, column]
                    J_full[3 + i, j] = jacr[i, column]
                joint_pos[j] = qpos[qpos_index[j]]
                joint_vel[j] = qvel[column]
                for k in range(n_arm):
                    address = mass_index[j, k]
                    mass_matrix[j, k] = qM[address] if address >= 0 else 0.0

        # OperationalSpaceController.run_controller; the fixed base's site velocity is zero.
        ori_error = orientation_error(goal_ori, ref_ori_mat)
        for i in range(3):
            vel_pos_error[i] = -(ref_pos_vel[i] - 0.0)
            vel_ori_error[i] = -(ref_ori_vel[i] - 0.0)
            desired_force[i] = (goal_pos[i] - ref_pos[i]) * kp[i] + vel_pos_error[i] * kd[i]
            desired_torque[i] = ori_error[i] * kp[3 + i] + vel_ori_error[i] * kd[3 + i]
        lambda_full, lambda_pos, lambda_ori, nullspace_matrix = opspace_matrices(
            mass_matrix, J_full, J_pos, J_ori
        )
        if uncouple:
            _gemv(functions[CBLAS_DGEMV], lambda_pos, desired_force, decoupled_force)
            _gemv(functions[CBLAS_DGEMV], lambda_ori, desired_torque, decoupled_torque)
            decoupled_wrench[:3] = decoupled_force
            decoupled_wrench[3:] = decoupled_torque
        else:
            desired_wrench[:3] = desired_force
            desired_wrench[3:] = desired_torque
            _gemv(functions[CBLAS_DGEMV], lambda_full, desired_wrench, decoupled_wrench)
        _gemv(functions[CBLAS_DGEMV], J_full.T, decoupled_wrench, torques)
        for j in range(n_arm):
            torques[j] = torques[j] + qfrc_bias[qvel_index[j]]
        null_torques = nullspace_torques(mass_matrix, nullspace_matrix, initial_joint, joint_pos, joint_vel)
        for j in range(n_arm):
            torques[j] += null_torques[j]
            # FixedBaseRobot.control: np.clip(torques, ctrlrange low, high)
            ctrl[actuator_index[j]] = min(max(torques[j], ctrl_low[j]), ctrl_high[j])

        if substep == n_substeps - 1:
            # The joint state the last substep's controllers read, before mj_step2 integrates it
            # (the caller hands the gripper controller its part).
            last_qpos[:] = qpos
            last_qvel[:] = qvel
        if lite_physics:
            _call_model_data(functions[MJ_STEP2], model, data)
        else:
            _call_model_data(functions[MJ_STEP], model, data)
