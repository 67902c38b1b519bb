"""FastController: robosuite's physics and bookkeeping, from one compiled control step.

The compiled step makes the same floating-point operations through the same libraries as
robosuite, and its trajectories are bitwise robosuite's on this machine. The tests hold it to
1e-6 on the joint positions: a single rounding difference (a matrix in the other
memory layout, an FMA) stays ~1e-14 until a contact event amplifies it to ~1e-2 (measured on
Stack), so the tolerance still catches any deviation from robosuite's maths.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from hytl_envs.simulation import FastController
from hytl_envs.simulation.fast_control import random_osc_actions as random_actions

TOLERANCE = 1e-6
STEPS = 150


def run_stock_and_fast(make_env, task: str, actions, **kwargs):
    """The same actions from the same seeded start, with robosuite's ``env.step`` and with the
    compiled step: ``(stock env, fast env, its FastController)``."""
    stock = make_env(task, **kwargs)
    for action in actions:
        stock.step(action)
    env = make_env(task, **kwargs)
    fast = FastController(env)
    for action in actions:
        fast.step(action)
    return stock, env, fast


@pytest.fixture(scope="module")
def lift_pair(make_robosuite_env):
    """A stock and a fast Lift run of the same 150 actions from the same seeded start."""
    return run_stock_and_fast(make_robosuite_env, "Lift", random_actions(STEPS, seed=1))


def test_lift_matches_robosuite_over_150_steps(lift_pair):
    stock, env, _ = lift_pair
    assert np.abs(env.sim.data.qpos - stock.sim.data.qpos).max() < TOLERANCE
    assert np.abs(env.sim.data.qvel - stock.sim.data.qvel).max() < 1e-4
    assert env.sim.data.time == stock.sim.data.time


@pytest.mark.slow
def test_stack_matches_robosuite_over_150_steps(make_robosuite_env):
    stock, env, _ = run_stock_and_fast(make_robosuite_env, "Stack", random_actions(STEPS, seed=2))
    assert np.abs(env.sim.data.qpos - stock.sim.data.qpos).max() < TOLERANCE


def test_without_lite_physics_matches_robosuite(make_robosuite_env):
    """lite_physics=False: robosuite's mj_forward (env and controller update) and mj_step per substep."""
    actions = random_actions(40, seed=5)
    stock, env, _ = run_stock_and_fast(make_robosuite_env, "Lift", actions, lite_physics=False)
    assert np.abs(env.sim.data.qpos - stock.sim.data.qpos).max() < TOLERANCE


def test_bookkeeping_matches_robosuite(lift_pair):
    stock, env, _ = lift_pair
    assert env.timestep == stock.timestep == STEPS
    assert env.cur_time == stock.cur_time
    assert env.done == stock.done
    robot, stock_robot = env.robots[0], stock.robots[0]
    np.testing.assert_array_equal(
        robot.gripper["right"].current_action, stock_robot.gripper["right"].current_action
    )
    arm, stock_arm = robot.part_controllers["right"], stock_robot.part_controllers["right"]
    np.testing.assert_array_equal(arm.goal_pos, stock_arm.goal_pos)
    np.testing.assert_array_equal(arm.goal_ori, stock_arm.goal_ori)
    for name in ("ref_pos", "ref_ori_mat", "J_full", "joint_pos", "mass_matrix"):
        np.testing.assert_allclose(getattr(arm, name), getattr(stock_arm, name), atol=TOLERANCE, err_msg=name)
    # the controller holds the last substep's state: the kinematics MuJoCo last computed
    np.testing.assert_array_equal(
        arm.ref_pos, env.sim.data.site_xpos[env.sim.model.site_name2id(arm.ref_name)]
    )
    grip, stock_grip = robot.part_controllers["right_gripper"], stock_robot.part_controllers["right_gripper"]
    np.testing.assert_array_equal(grip.goal_qvel, stock_grip.goal_qvel)
    np.testing.assert_allclose(grip.joint_pos, stock_grip.joint_pos, atol=TOLERANCE)


def test_refresh_observations_equals_robosuites(lift_pair):
    stock, env, fast = lift_pair
    observations = fast.observations()
    expected = stock._get_observations()
    assert list(observations) == list(expected)
    for key in expected:
        np.testing.assert_allclose(observations[key], expected[key], atol=1e-5, err_msg=key)
    for name, observable in env._observables.items():
        stock_observable = stock._observables[name]
        assert observable._time_since_last_sample == stock_observable._time_since_last_sample
        assert observable._sampled == stock_observable._sampled
    # the lazy refresh measured the current state, as robosuite's last substep did
    current = env._get_observations(force_update=True)
    for key in current:
        np.testing.assert_array_equal(observations[key], current[key], err_msg=key)


def test_mixing_with_env_step(make_robosuite_env):
    actions = random_actions(40, seed=3)
    stock = make_robosuite_env("Lift")
    for action in actions:
        stock.step(action)
    env = make_robosuite_env("Lift")
    fast = FastController(env)
    for index, action in enumerate(actions):
        if index % 10 < 5:
            fast.step(action)
        else:
            fast.refresh_observations()
            env.step(action)
    assert env.timestep == stock.timestep
    assert np.abs(env.sim.data.qpos - stock.sim.data.qpos).max() < TOLERANCE
    fast.refresh_observations()
    expected = stock._get_observations()
    for key, value in env._get_observations().items():
        np.testing.assert_allclose(value, expected[key], atol=1e-5, err_msg=key)


@pytest.mark.parametrize("hard_reset", [False, True])
def test_reset_then_step(make_robosuite_env, hard_reset):
    actions = random_actions(50, seed=4)
    stock = make_robosuite_env("Lift", hard_reset=hard_reset)
    env = make_robosuite_env("Lift", hard_reset=hard_reset)
    fast = FastController(env)
    for action in actions[:20]:
        stock.step(action)
        fast.step(action)
    stock.reset()
    env.reset()
    np.testing.assert_array_equal(env.sim.data.qpos, stock.sim.data.qpos)
    # robosuite runs the first substep after a reset on the controller state cached at reset
    assert not env.robots[0].part_controllers["right"].new_update
    for action in actions[20:]:
        stock.step(action)
        fast.step(action)
    assert env.timestep == stock.timestep == 30
    assert np.abs(env.sim.data.qpos - stock.sim.data.qpos).max() < TOLERANCE
    observations = fast.observations()
    np.testing.assert_allclose(
        observations["robot0_joint_pos"], stock._get_observations()["robot0_joint_pos"], atol=1e-5
    )


def test_step_raises_like_robosuite(make_robosuite_env):
    env = make_robosuite_env("Lift")
    fast = FastController(env)
    with pytest.raises(ValueError, match="shape"):
        fast.step(np.zeros(6))
    env.done = True
    with pytest.raises(ValueError, match="terminated"):
        fast.step(random_actions(1, seed=0)[0])


def test_rejects_unsupported_controllers(make_robosuite_env):
    from robosuite.controllers import load_composite_controller_config

    basic = load_composite_controller_config(controller="BASIC")  # delta, base frame
    env = make_robosuite_env("Lift", controller_configs=basic)
    with pytest.raises(ValueError, match="absolute"):
        FastController(env)


def test_kernel_compiles_once_and_loads_from_cache(lift_pair):
    from hytl_envs.simulation import kernels

    assert len(kernels.osc_control_step.signatures) == 1
    script = textwrap.dedent(
        """
        from hytl_envs.simulation import FastController, kernels
        from hytl_envs.simulation.fast_control import random_osc_actions, stock_robosuite_env
        fast = FastController(stock_robosuite_env("Lift"))
        fast.step(random_osc_actions(1, seed=0)[0])
        stats = kernels.osc_control_step.stats
        print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120
    )
    hits, misses = map(int, result.stdout.split()[-2:])
    assert (hits, misses) == (1, 0)
