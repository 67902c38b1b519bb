"""The fast low-level loop has robosuite's physics on every task.

For each registered task, the same random primitive commands from the same seeded state are
executed once with the compiled loop (``fast=True``) and once with robosuite's own ``env.step``
(``fast=False``) over a full 150-low-level-step episode: the joint positions, the number of
low-level steps and every observation and reward along the way must match.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.registration import ENV_IDS

HORIZON = 150


@pytest.fixture(scope="module", params=sorted(ENV_IDS))
def env(request):
    env = gymnasium.make(request.param, seed=0).unwrapped
    yield env
    env.close()


def run_episode(env, fast: bool, seed: int) -> tuple[np.ndarray, int, list[np.ndarray], list[float]]:
    """One episode of seeded random primitives: final qpos, low-level steps, states, rewards."""
    rng = np.random.default_rng(seed)
    env._arm.fast = fast
    try:
        obs, _ = env.reset(seed=seed)
        states, rewards, info = [obs["state"]], [], {"episode_low_level_steps": 0}
        while info["episode_low_level_steps"] < HORIZON:
            action = (int(rng.integers(5)), rng.uniform(-1, 1, 8).astype(np.float32))
            obs, reward, terminated, truncated, info = env.step(action)
            states.append(obs["state"])
            rewards.append(float(reward))
            if terminated or truncated:
                break
    finally:
        env._arm.fast = True
    return env.sim_env.sim.data.qpos.copy(), info["episode_low_level_steps"], states, rewards


@pytest.mark.slow
def test_fast_loop_matches_robosuite_step(env):
    fast_qpos, fast_steps, fast_states, fast_rewards = run_episode(env, fast=True, seed=21)
    stock_qpos, stock_steps, stock_states, stock_rewards = run_episode(env, fast=False, seed=21)
    assert fast_steps == stock_steps >= HORIZON  # a whole episode (the last primitive runs to its end)
    np.testing.assert_allclose(fast_qpos, stock_qpos, rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.stack(fast_states), np.stack(stock_states), rtol=0, atol=1e-6)
    np.testing.assert_allclose(fast_rewards, stock_rewards, rtol=0, atol=1e-6)
