"""Exact copies: a deep copy or a pickled-and-loaded env continues bit-identically, on every task."""

from __future__ import annotations

import copy
import pickle

import gymnasium
import numpy as np
import pytest

from hytl_envs.registration import ENV_IDS

SIMULATOR_ARRAYS = (
    *("qpos", "qvel", "act", "ctrl", "qacc", "qacc_warmstart", "xpos", "xquat"),
    *("site_xpos", "site_xmat", "qM", "qfrc_bias", "geom_xpos", "sensordata"),
)
COPIERS = {"deepcopy": copy.deepcopy, "pickle": lambda env: pickle.loads(pickle.dumps(env))}


def simulator_arrays(env: gymnasium.Env) -> dict[str, np.ndarray]:
    """Every fixed-size array of MuJoCo's data, and the contacts."""
    data = env.unwrapped.sim_env.sim.data._data
    arrays = {name: np.array(getattr(data, name)) for name in SIMULATOR_ARRAYS}
    arrays["time"] = np.array(data.time)
    arrays["contacts"] = np.array([(c.geom1, c.geom2, *c.pos) for c in data.contact[: data.ncon]])
    return arrays


def assert_same_transition(first: tuple, second: tuple) -> None:
    (
        (obs_a, reward_a, terminated_a, truncated_a, info_a),
        (obs_b, reward_b, terminated_b, truncated_b, info_b),
    ) = (
        first,
        second,
    )
    for key in obs_a:
        np.testing.assert_array_equal(obs_a[key], obs_b[key])
    assert (reward_a, terminated_a, truncated_a) == (reward_b, terminated_b, truncated_b)
    assert info_a.keys() == info_b.keys()
    for key in info_a:
        np.testing.assert_array_equal(info_a[key], info_b[key], err_msg=key)


@pytest.mark.parametrize("how", sorted(COPIERS))
@pytest.mark.parametrize(
    "env_id",
    # Lift in the default suite, every other task with the slow tests (pytest -m slow)
    [
        pytest.param(env_id, marks=() if env_id == "HyTL-Lift-v0" else pytest.mark.slow)
        for env_id in sorted(ENV_IDS)
    ],
)
def test_copy_mid_episode_continues_bit_identically(env_id: str, how: str) -> None:
    env = gymnasium.make(env_id)
    env.reset(seed=3)
    env.action_space.seed(7)
    for _ in range(3):
        env.step(env.action_space.sample())
    before = simulator_arrays(env)

    twin = COPIERS[how](env)

    assert twin is not env and twin.unwrapped.sim_env is not env.unwrapped.sim_env
    copied = simulator_arrays(twin)
    for name, value in before.items():
        np.testing.assert_array_equal(copied[name], value, err_msg=name)
    assert twin.unwrapped.progressed_formula == env.unwrapped.progressed_formula
    assert twin.unwrapped.labels() == env.unwrapped.labels()
    assert twin.unwrapped.gripper_yaw() == env.unwrapped.gripper_yaw()
    for name in ("grasp", "reach", "push"):
        np.testing.assert_array_equal(twin.unwrapped.keypoints()[name], env.unwrapped.keypoints()[name])
    # same action sequence on both: the same episode, call by call, to its end
    actions = [env.action_space.sample() for _ in range(40)]
    for action in actions:
        transition = env.step(action)
        assert_same_transition(transition, twin.step(action))
        if transition[2] or transition[3]:
            break
    else:
        pytest.fail("the episode did not end within 40 calls")
    for name, value in simulator_arrays(env).items():
        np.testing.assert_array_equal(simulator_arrays(twin)[name], value, err_msg=name)
    assert twin.unwrapped.np_random.random() == env.unwrapped.np_random.random()
    # robosuite's rng (and the placement samplers sharing it): an unseeded reset repeats too
    obs_a, _ = env.reset()
    obs_b, _ = twin.reset()
    np.testing.assert_array_equal(obs_a["state"], obs_b["state"])
    env.close()
    twin.close()


def test_copy_of_the_slow_loop_and_of_a_closed_env() -> None:
    env = gymnasium.make("HyTL-Lift-v0", fast=False)
    env.reset(seed=1)
    action = (0, np.full(8, 0.3, np.float32))
    env.step(action)
    twin = pickle.loads(pickle.dumps(env))
    assert not twin.unwrapped._arm.fast
    assert_same_transition(env.step(action), twin.step(action))
    env.close()
    closed = copy.deepcopy(env)
    with pytest.raises(RuntimeError, match="closed"):
        closed.reset()
    twin.close()


def test_the_copy_has_no_low_level_observer() -> None:
    env = gymnasium.make("HyTL-Lift-v0")
    calls = []
    env.unwrapped.low_level_observer = lambda command, steps: calls.append(steps)
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    assert twin.unwrapped.low_level_observer is None
    twin.step((0, np.zeros(8, np.float32)))
    assert calls == [0]
    env.close()
    twin.close()


@pytest.mark.parametrize("how", sorted(COPIERS))
def test_a_flat_env_copies_as_a_flat_env(how: str) -> None:
    env = gymnasium.make("HyTL-Lift-Flat-v0")
    env.reset(seed=2)
    env.action_space.seed(2)
    env.step(env.action_space.sample())
    twin = COPIERS[how](env)
    assert twin.unwrapped.action_space == env.unwrapped.action_space == gymnasium.spaces.Box(-1, 1, (13,))
    for _ in range(3):
        action = env.action_space.sample()
        assert_same_transition(env.step(action), twin.step(action))
    env.close()
    twin.close()
