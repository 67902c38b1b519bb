"""A compiled low-level control step with exactly the physics of robosuite's ``env.step``.

robosuite 1.5.2 runs its OSC controller, property look-ups and observable updates in Python at
every MuJoCo substep (50 per control step at 10 Hz); MuJoCo itself is ~15 % of the time
(``docs/performance.md``). :class:`FastController` runs the substeps of a control step in
one numba-compiled function (:func:`hytl_envs.simulation.kernels.osc_control_step`) that calls
MuJoCo directly, with the same maths as robosuite's, bit for bit, and keeps the Python per
control step to what robosuite computes once per control step (the goals, the gripper command).
Observables are refreshed lazily, by :meth:`FastController.refresh_observations`.

robosuite, numba and scipy are imported when a :class:`FastController` is built, not when this
module is imported.
"""

from __future__ import annotations

import ctypes
import glob
import os
import warnings
from collections import OrderedDict
from typing import Any

import numpy as np

_C_FUNCTIONS: np.ndarray | None = None


def _loaded_library(fragment: str, directory: str) -> str | None:
    """Path of an already loaded shared library under ``directory`` whose name contains ``fragment``."""
    directory = os.path.realpath(directory)
    with open("/proc/self/maps") as maps:
        for line in maps:
            path = line.split()[-1]
            if fragment in os.path.basename(path) and os.path.dirname(os.path.realpath(path)) == directory:
                return path
    return None


def c_functions() -> np.ndarray:
    """Addresses of the C functions the kernel calls, indexed as in :mod:`hytl_envs.simulation.kernels`.

    MuJoCo's from the ``libmujoco`` the ``mujoco`` bindings load; ``cblas_dgemv`` from the
    OpenBLAS numpy bundles and calls in ``np.dot`` (ILP64 builds: ``cblas_dgemv64_``, numpy ≥ 2:
    ``scipy_cblas_dgemv64_``).
    """
    global _C_FUNCTIONS
    if _C_FUNCTIONS is not None:
        return _C_FUNCTIONS
    import mujoco

    mujoco_dir = os.path.dirname(mujoco.__file__)
    candidates = [os.path.join(mujoco_dir, f"libmujoco.so.{mujoco.__version__}")]
    candidates += sorted(glob.glob(os.path.join(mujoco_dir, "libmujoco.so*")))
    mujoco_lib = ctypes.CDLL(next(path for path in candidates if os.path.exists(path)))

    np.dot(np.ones((2, 2)), np.ones(2))  # make sure numpy's BLAS is loaded
    numpy_dir = os.path.dirname(np.__file__)
    blas_path = None
    for directory in (numpy_dir + ".libs", os.path.join(numpy_dir, ".libs")):
        blas_path = blas_path or _loaded_library("openblas", directory)
    if blas_path is None:
        raise RuntimeError("FastController needs numpy's bundled OpenBLAS; none is loaded from site-packages")
    blas = ctypes.CDLL(blas_path)
    for name in ("cblas_dgemv64_", "scipy_cblas_dgemv64_"):
        if hasattr(blas, name):
            dgemv = getattr(blas, name)
            break
    else:
        raise RuntimeError(f"no ILP64 cblas_dgemv in {blas_path}: numpy's dot cannot be reproduced")

    def address(function: Any) -> int:
        return ctypes.cast(function, ctypes.c_void_p).value

    _C_FUNCTIONS = np.array(
        [
            address(mujoco_lib.mj_step1),
            address(mujoco_lib.mj_step2),
            address(mujoco_lib.mj_forward),
            address(mujoco_lib.mj_step),
            address(mujoco_lib.mj_jacSite),
            address(dgemv),
        ],
        dtype=np.int64,
    )
    return _C_FUNCTIONS


def _sample(observable: Any, obs_cache: dict[str, Any]) -> None:
    """Take a new measurement of ``observable``: the body of robosuite's ``Observable.update``."""
    obs = np.array(observable._filter(observable._corrupter(observable._sensor(obs_cache))))
    observable._current_observed_value = obs[0] if len(obs.shape) == 1 and obs.shape[0] == 1 else obs
    obs_cache[observable.name] = np.array(observable._current_observed_value)


class FastController:
    """Low-level control steps of a single-arm robosuite env, with robosuite's physics, compiled.

    The env must use the BASIC composite controller with an OSC_POSE arm (``input_type=
    "absolute"``, ``input_ref_frame="world"``, fixed impedance, no interpolator) on a fixed
    base and a ``SimpleGripController`` gripper (robosuite's ``GRIP``), e.g. a stock ``Lift`` or
    ``Stack`` with ``robots="Panda"``. Anything else raises ``ValueError`` at construction.

    :meth:`step` has exactly the physics of ``env.step(action)``: for the same actions from the
    same state, ``sim.data`` is bitwise the same (tests check 150 steps). It also advances what
    later code reads: ``env.timestep``, ``env.cur_time``, ``env.done`` (the horizon only: no
    reward is computed, and a task's own ``_post_action`` is not called), the arm controller's
    goal and state (``goal_pos``, ``goal_ori``, ``ref_pos`` …, ``J_full``, ``mass_matrix``,
    ``torques``), the gripper's ``current_action`` and its controller's goal. Not advanced:
    the robot's ``recent_*`` proprioception buffers (read only by ``Robot.js_energy`` and
    ``Robot.ee_ft_integral``, which no stock task uses), and the observables, which robosuite
    updates at every substep and :meth:`refresh_observations` brings up to date on demand.

    Two robosuite details the equality rests on: after a reset the controller's ``new_update``
    flag is down, so robosuite runs the first substep on the state cached at the reset (the
    kernel does too); and robosuite's mass matrix is F-contiguous (numpy's fancy indexing),
    which changes how ``np.dot`` rounds in its nullspace torques (the kernel keeps the layout).

    Typical use, one control step per low-level step, observables read once per primitive::

        fast = FastController(env)
        for action in actions:
            fast.step(action)
        observations = fast.observations()  # refresh, then env._get_observations()

    Mixing with robosuite's own ``env.step`` is safe: call :meth:`refresh_observations` before
    it, after fast steps (:class:`~hytl_envs.simulation.arm.RobosuiteArm` does). ``env.reset()``
    (hard or not) needs nothing: the next call notices it.

    Args:
        env: a built robosuite env (``robosuite.make(...)`` or a task class), with
            ``macros.ENABLE_NUMBA`` on (robosuite's default).
    """

    def __init__(self, env: Any) -> None:
        from robosuite.utils.control_utils import opspace_matrices
        from scipy.spatial.transform import Rotation

        if not hasattr(opspace_matrices, "py_func"):
            raise ValueError("FastController needs robosuite's numba kernels (macros.ENABLE_NUMBA = True)")
        from hytl_envs.simulation import kernels

        self.env = env
        self._kernel = kernels.osc_control_step
        self._rotation = Rotation
        self._functions = c_functions()
        self._pending_substeps = 0
        self._synced_timestep = env.timestep
        self._warned_inexact = False
        self._bind()

    # -- set-up ----------------------------------------------------------------------------

    def _bind(self) -> None:
        """Resolve the sim, the controllers and their indexes (again after a hard reset)."""
        import mujoco
        from robosuite.controllers.composite.composite_controller import CompositeController
        from robosuite.controllers.parts.arm.osc import OperationalSpaceController
        from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController
        from robosuite.environments.robot_env import RobotEnv
        from robosuite.robots.fixed_base_robot import FixedBaseRobot

        env = self.env
        if len(env.robots) != 1:
            raise ValueError("FastController supports single-robot envs only")
        robot = env.robots[0]
        if not isinstance(robot, FixedBaseRobot) or type(robot).control is not FixedBaseRobot.control:
            raise ValueError("FastController needs a fixed-base robot with robosuite's own control()")
        if type(env)._pre_action is not RobotEnv._pre_action:
            raise ValueError(f"{type(env).__name__} overrides _pre_action: its physics would differ")
        composite = robot.composite_controller
        if type(composite) is not CompositeController or len(robot.arms) != 1:
            raise ValueError("FastController needs the BASIC composite controller of a single arm")
        arm = robot.arms[0]
        parts = list(composite.part_controllers)
        grip_part = next((part for part in parts if part in composite.grippers), None)
        if grip_part is None or set(parts) != {arm, grip_part}:
            raise ValueError(f"FastController needs exactly an arm and a gripper controller, got {parts}")
        arm_ctrl = composite.part_controllers[arm]
        grip_ctrl = composite.part_controllers[grip_part]
        if not (
            type(arm_ctrl) is OperationalSpaceController
            and arm_ctrl.use_ori
            and arm_ctrl.input_type == "absolute"
            and arm_ctrl.input_ref_frame == "world"
            and arm_ctrl.impedance_mode == "fixed"
            and arm_ctrl.interpolator_pos is None
            and arm_ctrl.interpolator_ori is None
            and arm_ctrl.num_ref_sites == 1
            and arm_ctrl.lite_physics == env.lite_physics
        ):
            raise ValueError("the arm controller must be OSC_POSE, absolute, world frame, fixed impedance")
        if type(grip_ctrl) is not SimpleGripController or grip_ctrl.interpolator is not None:
            raise ValueError("the gripper controller must be robosuite's GRIP without interpolator")
        if not all(robot._enabled_parts.get(part, False) for part in parts):
            raise ValueError("every part controller must be enabled")

        sim = env.sim
        model, data = sim.model._model, sim.data._data
        center_id = model.site(f"{arm_ctrl.naming_prefix}{arm_ctrl.part_name}_center").id
        if model.body_weldid[model.site_bodyid[center_id]] != 0:
            raise ValueError("the arm's base moves: FastController assumes a fixed base")

        self._sim, self._model, self._data = sim, model, data
        self._robot, self._composite = robot, composite
        self._arm_ctrl, self._grip_ctrl = arm_ctrl, grip_ctrl
        self._arm_part, self._grip_part = arm, grip_part
        self._gripper = composite.grippers[grip_part]
        self._arm_slice = slice(*composite._action_split_indexes[arm])
        self._grip_slice = slice(*composite._action_split_indexes[grip_part])
        self._action_dim = robot.action_dim
        self._n_substeps = int(env.control_timestep / env.model_timestep)
        self._lite_physics = bool(env.lite_physics)
        self._site_id = model.site(arm_ctrl.ref_name).id
        self._center_id = center_id
        self._qpos_index = np.asarray(arm_ctrl.qpos_index, dtype=np.int64)
        self._qvel_index = np.asarray(arm_ctrl.qvel_index, dtype=np.int64)
        arm_actuators = np.asarray(robot._ref_actuators_indexes_dict[arm], dtype=np.int64)
        self._arm_actuators = arm_actuators
        self._ctrl_low = np.ascontiguousarray(model.actuator_ctrlrange[arm_actuators, 0])
        self._ctrl_high = np.ascontiguousarray(model.actuator_ctrlrange[arm_actuators, 1])
        grip_actuators = np.asarray(robot._ref_actuators_indexes_dict[grip_part], dtype=np.int64)
        self._grip_actuators = grip_actuators
        self._grip_low = model.actuator_ctrlrange[grip_actuators, 0].copy()
        self._grip_high = model.actuator_ctrlrange[grip_actuators, 1].copy()
        self._grip_qpos_index = np.asarray(grip_ctrl.qpos_index, dtype=np.int64)
        self._grip_qvel_index = np.asarray(grip_ctrl.qvel_index, dtype=np.int64)

        # Where each entry of the arm's dense mass matrix lives in the sparse qM (-1: none):
        # mj_fullM of qM's own addresses (+1, so that 0 marks a structural zero).
        dense = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, dense, np.arange(1, model.nM + 1, dtype=np.float64))
        block = dense[np.ix_(self._qvel_index, self._qvel_index)]
        self._mass_index = np.ascontiguousarray(block.astype(np.int64) - 1)

        n_arm = len(self._qvel_index)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._joint_pos = np.zeros(n_arm)
        self._joint_vel = np.zeros(n_arm)
        # robosuite's mass matrix is `full[qvel_index, :][:, qvel_index]`, which numpy lays out
        # F-contiguous; np.dot, and so robosuite's nullspace torques, round differently for the
        # two layouts: keep robosuite's.
        index = list(arm_ctrl.qvel_index)
        layout_probe = np.zeros((model.nv, model.nv))[index, :][:, index]
        self._mass_matrix = np.zeros(
            (n_arm, n_arm), order="F" if not layout_probe.flags.c_contiguous else "C"
        )
        self._torques = np.zeros(n_arm)
        self._last_qpos = np.zeros(model.nq)
        self._last_qvel = np.zeros(model.nv)
        # MjData's arrays are views into its buffers: take them once.
        self._views = (
            data.qpos,
            data.qvel,
            data.qM,
            data.qfrc_bias,
            data.site_xpos,
            data.site_xmat,
            data.ctrl,
        )

    def _sync(self) -> None:
        """Re-bind after a hard reset; forget pending substeps after a reset or an outside step."""
        env = self.env
        if (
            env.sim is not self._sim
            or env.sim.data._data is not self._data
            or env.robots[0].composite_controller is not self._composite
        ):
            self._bind()
            self._pending_substeps = 0
        if env.timestep != self._synced_timestep:
            self._pending_substeps = 0
            self._synced_timestep = env.timestep

    def state(self) -> dict[str, Any]:
        """The bookkeeping of observables this controller has not refreshed yet (for copies)."""
        return {
            "pending_substeps": self._pending_substeps,
            "synced_timestep": self._synced_timestep,
            "warned_inexact": self._warned_inexact,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Take the :meth:`state` of a controller of an env built with the same arguments."""
        self._pending_substeps = state["pending_substeps"]
        self._synced_timestep = state["synced_timestep"]
        self._warned_inexact = state["warned_inexact"]

    # -- stepping --------------------------------------------------------------------------

    def step(self, action: np.ndarray) -> None:
        """Take one control step: the physics of ``env.step(action)``, without its observables and reward.

        Args:
            action: robosuite's action, ``[goal xyz (world), goal axis-angle (world), gripper]``
                for the Panda.

        Raises:
            ValueError: wrong action size, or the episode is done (as robosuite).
        """
        env = self.env
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (self._action_dim,):
            raise ValueError(f"expected an action of shape ({self._action_dim},), got {action.shape}")
        if env.done:
            raise ValueError("executing action in terminated episode")
        self._sync()
        env.timestep += 1

        # What robosuite does once per control step (CompositeController.set_goal and the
        # gripper's controller, whose output is constant over the control step).
        arm_ctrl, grip_ctrl = self._arm_ctrl, self._grip_ctrl
        arm_action = action[self._arm_slice]
        arm_ctrl.goal_pos = arm_action[0:3].copy()
        arm_ctrl.goal_ori = self._rotation.from_rotvec(arm_action[3:6]).as_matrix()
        grip_ctrl.set_goal(self._gripper.format_action(action[self._grip_slice]))
        vels = grip_ctrl.run_controller()
        qpos, qvel, qM, qfrc_bias, site_xpos, site_xmat, ctrl = self._views
        update_first = bool(arm_ctrl.new_update)
        if not update_first:
            # robosuite's first substep after a reset runs on the controller state cached then
            np.copyto(self._joint_pos, arm_ctrl.joint_pos)
            np.copyto(self._joint_vel, arm_ctrl.joint_vel)
            np.copyto(self._mass_matrix, arm_ctrl.mass_matrix)
        ctrl[self._grip_actuators] = np.clip(vels, self._grip_low, self._grip_high)

        self._kernel(
            self._functions,
            self._model._address,
            self._data._address,
            self._n_substeps,
            self._lite_physics,
            update_first,
            qpos,
            qvel,
            qM,
            qfrc_bias,
            site_xpos,
            site_xmat,
            ctrl,
            self._site_id,
            self._qpos_index,
            self._qvel_index,
            self._arm_actuators,
            self._mass_index,
            arm_ctrl.goal_pos,
            arm_ctrl.goal_ori,
            arm_ctrl.kp,
            arm_ctrl.kd,
            arm_ctrl.initial_joint,
            arm_ctrl.uncoupling,
            self._ctrl_low,
            self._ctrl_high,
            self._jacp,
            self._jacr,
            arm_ctrl.ref_pos,
            arm_ctrl.ref_ori_mat,
            arm_ctrl.ref_pos_vel,
            arm_ctrl.ref_ori_vel,
            arm_ctrl.J_pos,
            arm_ctrl.J_ori,
            arm_ctrl.J_full,
            self._joint_pos,
            self._joint_vel,
            self._mass_matrix,
            self._torques,
            self._last_qpos,
            self._last_qvel,
        )

        # The controllers' state as robosuite leaves it: that of the last substep.
        arm_ctrl.joint_pos = self._joint_pos.copy()
        arm_ctrl.joint_vel = self._joint_vel.copy()
        arm_ctrl.mass_matrix = self._mass_matrix.copy(order="K")
        arm_ctrl.torques = self._torques.copy()
        arm_ctrl.origin_pos = np.array(site_xpos[self._center_id])
        arm_ctrl.origin_ori = np.array(site_xmat[self._center_id].reshape([3, 3]))
        arm_ctrl.new_update = True
        if self._n_substeps > 1:
            grip_ctrl.joint_pos = self._last_qpos[self._grip_qpos_index]
            grip_ctrl.joint_vel = self._last_qvel[self._grip_qvel_index]
        applied = self._composite._applied_action_dict
        applied[self._arm_part] = arm_ctrl.torques
        applied[self._grip_part] = vels

        env.cur_time += env.control_timestep
        env.done = (env.timestep >= env.horizon) and not env.ignore_done
        self._pending_substeps += self._n_substeps
        self._synced_timestep = env.timestep

    # -- observables -----------------------------------------------------------------------

    def refresh_observations(self) -> None:
        """Bring robosuite's observables to where ``env.step`` would have left them.

        Replays each observable's sampling clock over the substeps taken since the last refresh
        (robosuite updates them at every substep) and takes the measurements it would have
        taken, in robosuite's order, from the current state. robosuite's default observables
        (sampling at the control frequency, no delay) sample at a control step's last substep:
        for them the result equals ``env.step``'s exactly. An observable that would have sampled
        at an earlier substep gets the current state instead (warned once); stateful filters
        and random corrupters or delayers see fewer calls than under ``env.step``.
        """
        self._sync()
        n = self._pending_substeps
        if n == 0:
            return
        self._pending_substeps = 0
        from robosuite.utils.observables import NO_DELAY

        env = self.env
        dt = env.model_timestep
        replayed: dict[tuple[float, bool, float, float], tuple[float, bool, int]] = {}
        to_sample = []
        for observable in env._observables.values():
            if not observable._enabled:
                continue
            state = (
                observable._time_since_last_sample,
                observable._sampled,
                observable._sampling_timestep,
                observable._current_delay,
            )
            deterministic = observable._delayer is NO_DELAY
            if deterministic and state in replayed:
                result = replayed[state]
            else:
                result = self._replay_clock(observable, *state, n, dt)
                if deterministic:
                    replayed[state] = result
            observable._time_since_last_sample, observable._sampled, last_sample = result[:3]
            if deterministic:
                observable._current_delay = 0.0
            if last_sample >= 0:
                to_sample.append(observable)
                if last_sample != n - 1 and not self._warned_inexact:
                    self._warned_inexact = True
                    warnings.warn(
                        f"observable {observable.name} samples before a control step's last substep: "
                        "refresh_observations gives it the current state instead",
                        stacklevel=2,
                    )
        obs_cache = env._obs_cache
        for observable in to_sample:
            _sample(observable, obs_cache)

    @staticmethod
    def _replay_clock(
        observable: Any, elapsed: float, sampled: bool, period: float, delay: float, n: int, dt: float
    ) -> tuple[float, bool, int]:
        """``Observable.update``'s clock over ``n`` substeps: (elapsed, sampled, last sampling substep or -1)."""
        last_sample = -1
        for substep in range(n):
            elapsed += dt
            if not sampled and period - delay >= elapsed:
                sampled = True
                delay = observable._delayer()
                last_sample = substep
            if elapsed >= period:
                if not sampled:
                    delay = observable._delayer()
                    last_sample = substep
                elapsed %= period
                sampled = False
        observable._current_delay = delay
        return elapsed, sampled, last_sample

    def observations(self) -> OrderedDict:
        """:meth:`refresh_observations`, then robosuite's ``env._get_observations()``."""
        self.refresh_observations()
        return self.env._get_observations()


def stock_robosuite_env(task: str = "Lift", seed: int = 0, **kwargs: Any) -> Any:
    """A stock robosuite task under the HyTL controller (:func:`~hytl_envs.simulation.arm.controller_config`), reset.

    For tests and benchmarks of the compiled step: Panda, no cameras or renderer, 10 Hz, a
    horizon never reached and ``hard_reset=False``; ``kwargs`` (any ``robosuite.make``
    argument) override these.
    """
    import robosuite

    from hytl_envs.simulation.arm import controller_config

    settings = {
        "robots": "Panda",
        "controller_configs": controller_config("Panda"),
        "has_renderer": False,
        "has_offscreen_renderer": False,
        "use_camera_obs": False,
        "control_freq": 10,
        "horizon": 10**9,
        "hard_reset": False,
        "seed": seed,
    }
    env = robosuite.make(task, **{**settings, **kwargs})
    env.reset()
    return env


def random_osc_actions(n: int, seed: int) -> list[np.ndarray]:
    """``n`` sensible absolute OSC_POSE actions for tests and benchmarks.

    Goals in the primitive workspace (x ∈ [−0.3, 0.15], y ∈ [−0.3, 0.3], z ∈ [0.8, 1.0]),
    top-down orientations ``euler(π, 0, yaw)`` as axis-angle, gripper ±1.
    """
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    actions = []
    for _ in range(n):
        goal = rng.uniform([-0.3, -0.3, 0.8], [0.15, 0.3, 1.0])
        rotvec = Rotation.from_euler("xyz", [np.pi, 0.0, rng.uniform(-np.pi, np.pi)]).as_rotvec()
        actions.append(np.concatenate([goal, rotvec, [rng.choice([-1.0, 1.0])]]))
    return actions
