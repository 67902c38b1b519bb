"""The fake HyTL env of ``tests/conftest.py`` (its interface is the real envs') and ``env_facts``."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from hytl_envs.ltl import Vocabulary
from hytl_envs.wrappers import FlattenHybridAction
from hytl_sb3.presets import EnvFacts, env_facts


def public_attributes(env: gymnasium.Env) -> set[str]:
    return {name for name in dir(env) if not name.startswith("_")}


def test_fake_env_passes_gymnasium_checker(fake_env_class) -> None:
    check_env(fake_env_class(), skip_render_check=True)


def test_fake_env_has_exactly_the_public_attributes_of_a_real_env(fake_env_class) -> None:
    import hytl_envs  # noqa: F401  (registers the ids)

    real = gymnasium.make("HyTL-Lift-v0")
    try:
        assert public_attributes(fake_env_class()) == public_attributes(real.unwrapped)
    finally:
        real.close()


def test_fake_env_reports_the_info_keys_of_a_real_env(fake_env_class) -> None:
    import hytl_envs  # noqa: F401  (registers the ids)

    real, fake = gymnasium.make("HyTL-Lift-v0").unwrapped, fake_env_class()
    try:
        assert set(fake.reset(seed=0)[1]) == set(real.reset(seed=0)[1])
        release = real.encode_action("release")
        assert set(fake.step(release)[4]) == set(real.step(release)[4])
    finally:
        real.close()


def test_fake_env_rewards_the_formula_primitive_and_the_state_parameter(make_env) -> None:
    env = make_env()
    observation, _ = env.reset(seed=0)
    formula = env.unwrapped.vocabulary.decode(observation["ltl"])
    right = env.unwrapped.primitive_names.index("reach" if str(formula) == "F a" else "grasp")
    action = -np.ones(env.action_space.shape, np.float32)
    action[right] = 1.0
    action[len(env.unwrapped.primitive_names)] = observation["state"][-1]  # the object state: the target
    _, reward, terminated, _, info = env.step(action)
    optimum = env.unwrapped.reward_phi + env.unwrapped.task.max_task_reward
    assert reward == pytest.approx(optimum) and terminated and info["is_success"]


def test_env_facts_reads_plain_wrapped_and_vectorised_envs(fake_env_class, make_env) -> None:
    expected = EnvFacts(
        env_id=None,
        primitive_names=("atomic", "reach", "grasp", "push", "release"),
        vocabulary=Vocabulary(("a", "b")),
        discrete_entropy_factor=None,
        time_feature=False,
    )
    for env in (fake_env_class(), make_env(), DummyVecEnv([make_env, make_env])):
        assert env_facts(env) == expected
    # Workers of a SubprocVecEnv read their env through gymnasium's get_wrapper_attr.
    subproc = SubprocVecEnv([make_env, make_env])
    try:
        facts = env_facts(subproc)
    finally:
        subproc.close()
    assert facts == expected and facts.num_primitives == 5
    assert facts.token_arities == list(Vocabulary(("a", "b")).arities)


def test_env_facts_reads_a_registered_env(fake_env_class) -> None:
    gymnasium.register(fake_env_class.task.env_id, entry_point=fake_env_class)
    try:
        env = FlattenHybridAction(gymnasium.make(fake_env_class.task.env_id))
        assert env_facts(env).env_id == "HyTL-Fake-v0"
        assert env_facts(DummyVecEnv([lambda: env])).env_id == "HyTL-Fake-v0"
    finally:
        gymnasium.registry.pop(fake_env_class.task.env_id)


def test_env_facts_refuses_an_env_without_primitives() -> None:
    with pytest.raises(ValueError, match="primitive_names"):
        env_facts(gymnasium.make("CartPole-v1"))
