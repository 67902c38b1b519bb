"""The scripted solutions: they satisfy each task's formula within the budget.

The default suite runs one unseen episode per task and Cleanup's custom orders; the full
10-seed rates (the bar: 8/10, Peg Insertion 6/10) run behind ``-m expensive``.
"""

from __future__ import annotations

import gymnasium
import pytest

import hytl_envs  # noqa: F401
from hytl_envs.scripted import CleanupPolicy, make_policy, run_episode, success_rate

#: id -> the smallest success rate a task's script must reach over 10 unseen seeds.
REQUIRED_RATE = {
    "HyTL-Lift-v0": 0.8,
    "HyTL-Stack-v0": 0.8,
    "HyTL-NutAssembly-v0": 0.8,
    "HyTL-Cleanup-v0": 0.8,
    "HyTL-PegInsertion-v0": 0.6,
}
#: Seeds the scripts were not tuned on (tuning: 0-9).
UNSEEN = range(100, 110)


@pytest.mark.parametrize("env_id", sorted(REQUIRED_RATE))
def test_one_unseen_episode_succeeds(env_id):
    env = gymnasium.make(env_id, seed=0)
    try:
        result = run_episode(env, seed=UNSEEN.start)
        assert result["is_success"], result
        assert result["success_low_level_steps"] <= 150 <= result["low_level_steps"]
        # Once done, the policy holds: the formula stays true to the end of the episode.
        assert set(result["primitives"][result["success_calls"] :]) <= {"atomic"}
    finally:
        env.close()


@pytest.mark.parametrize(
    ("ltl", "first"),
    [("F(spam_in_bin & F jello_pushed)", "spam_in_bin"), ("F(jello_pushed & F spam_in_bin)", "jello_pushed")],
)
def test_cleanup_follows_the_formulas_order(ltl, first):
    env = gymnasium.make("HyTL-Cleanup-v0", ltl=ltl, seed=0)
    try:
        policy = make_policy(env)
        assert isinstance(policy, CleanupPolicy)
        obs, _ = env.reset(seed=UNSEEN.start)
        seen = []
        while True:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            labels = env.unwrapped.label_names(info["label_vector"])
            seen.extend(name for name in sorted(labels) if name not in seen)
            if terminated or truncated:
                break
        assert info["is_success"] and seen[0] == first
    finally:
        env.close()


def test_make_policy_refuses_other_envs():
    env = gymnasium.make("CartPole-v1")
    with pytest.raises(ValueError, match="no scripted policy"):
        make_policy(env)


@pytest.mark.expensive
@pytest.mark.parametrize("env_id", sorted(REQUIRED_RATE))
def test_success_rate_on_unseen_seeds(env_id):
    env = gymnasium.make(env_id, seed=0)
    try:
        assert success_rate(env, UNSEEN) >= REQUIRED_RATE[env_id]
    finally:
        env.close()
