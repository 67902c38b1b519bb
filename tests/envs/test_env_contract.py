"""The interface contract every registered HyTL env keeps (parametrised over the registry)."""

from __future__ import annotations

import re
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from hytl_envs.env import INFO_KEYS
from hytl_envs.ltl import FALSE, TRUE, Formula, parse
from hytl_envs.registration import ENV_IDS
from hytl_envs.wrappers import FlattenHybridAction

#: Every ``info`` key, at reset and at every step, in order, and the type of its value (flags are
#: 0-d ``bool`` arrays; see ``HyTLEnv._info`` for why).
INFO_TYPES = {
    "r_env": np.float64,
    "r_aff": np.float64,
    "r_phi": np.float64,
    "affordance": np.float64,
    "label_vector": np.ndarray,
    "ltl": str,
    "primitive": str,
    "primitive_reached": np.ndarray,
    "low_level_steps": np.int64,
    "episode_low_level_steps": np.int64,
    "is_success": np.ndarray,
    "eef_pos": np.ndarray,
}


@pytest.fixture(scope="module", params=sorted(ENV_IDS))
def env(request):
    env = gymnasium.make(f"hytl_envs:{request.param}", seed=0)  # the module-prefixed form
    yield env.unwrapped
    env.close()


def test_gymnasium_check_env(env):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gymnasium_check_env(env, skip_render_check=True)


def test_sb3_check_env_on_flattened(env):
    wrapped = FlattenHybridAction(env)
    assert wrapped.action_space == gymnasium.spaces.Box(-1, 1, (13,), np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(wrapped, warn=True)
        # the one warning Gymnasium gives for any wrapper: "different from the unwrapped version"
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        gymnasium_check_env(wrapped, skip_render_check=True)


def test_interface(env):
    assert env.primitive_names == ("atomic", "reach", "grasp", "push", "release")
    assert isinstance(env.formula, Formula)
    assert env.formula.propositions <= set(env.propositions)
    assert isinstance(env.propositions, tuple)
    vocab_size = len(env.vocabulary)
    ltl_space = env.observation_space["ltl"]
    assert ltl_space.dtype == np.int16 and ltl_space.shape == (32,)
    assert ltl_space.low.min() == 0 and ltl_space.high.max() == vocab_size - 1
    state_space = env.observation_space["state"]
    assert state_space.dtype == np.float32 and state_space.shape[0] > 11

    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["state"][:3], info["eef_pos"], atol=1e-6)
    assert info["ltl"] == str(env.formula)
    keypoints = env.keypoints()
    assert set(keypoints) == {"reach", "grasp", "push"}
    for points in keypoints.values():
        for point in points:
            assert np.shape(point) == (3,)


def test_steps_keep_the_contract(env):
    env.reset(seed=1)
    env.action_space.seed(1)
    total = 0
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert list(info) == list(INFO_TYPES)
        assert info["primitive"] in env.primitive_names
        assert info["label_vector"].shape == (len(env.propositions),)
        assert env.label_names(info["label_vector"]) == env.labels()
        assert reward == pytest.approx(info["r_env"] + info["r_aff"] + info["r_phi"])
        assert info["r_aff"] <= 0.0
        assert info["is_success"] == (parse(info["ltl"]) == TRUE)
        assert terminated == (parse(info["ltl"]) == FALSE)  # success does not end the episode
        assert info["low_level_steps"] >= 1
        total += info["low_level_steps"]
        np.testing.assert_array_equal(obs["ltl"], env.vocabulary.encode(parse(info["ltl"]), 32))
        if terminated or truncated:
            break
    assert info["episode_low_level_steps"] == total


def test_reset_and_step_infos_have_the_same_typed_keys(env):
    _, reset_info = env.reset(seed=5)
    env.action_space.seed(5)
    step_info = env.step(env.action_space.sample())[4]
    assert list(reset_info) == list(step_info) == list(INFO_TYPES) == list(INFO_KEYS)
    for info in (reset_info, step_info):
        for key, value in info.items():
            assert type(value) is INFO_TYPES[key], (key, type(value))
            assert np.asarray(value).dtype != object, key
        assert info["is_success"].shape == info["primitive_reached"].shape == ()
        assert info["is_success"].dtype == info["primitive_reached"].dtype == np.bool_
        assert info["label_vector"].dtype == np.bool_
        assert info["label_vector"].shape == (len(env.propositions),)
        assert info["eef_pos"].dtype == np.float64 and info["eef_pos"].shape == (3,)
    # What only a primitive call gives is neutral after a reset.
    assert [reset_info[key] for key in ("r_env", "r_aff", "r_phi", "affordance")] == [0.0] * 4
    assert reset_info["primitive"] == "" and step_info["primitive"] in env.primitive_names
    assert not reset_info["is_success"] and not reset_info["primitive_reached"]
    assert reset_info["low_level_steps"] == reset_info["episode_low_level_steps"] == 0
    assert step_info["low_level_steps"] == step_info["episode_low_level_steps"] >= 1


def test_label_vectors_follow_the_propositions_order(env):
    last = env.propositions[-1]
    vector = env.label_vector({last})
    assert vector.tolist() == [name == last for name in env.propositions]
    assert env.label_names(vector) == {last} and env.label_names(env.label_vector(set())) == set()
    with pytest.raises(ValueError, match="unknown proposition"):
        env.label_vector({"not_a_proposition"})
    with pytest.raises(ValueError, match="one value per proposition"):
        env.label_names([True] * (len(env.propositions) + 1))


def test_seeded_determinism(env):
    def rollout():
        obs, _ = env.reset(seed=7)
        env.action_space.seed(7)
        states = [obs["state"]]
        for _ in range(3):
            obs, reward, *_ = env.step(env.action_space.sample())
            states.append(np.append(obs["state"], reward))
        return np.concatenate(states)

    np.testing.assert_array_equal(rollout(), rollout())


def test_truncation_at_budget(env):
    env.reset(seed=2)
    hold = env.encode_action("atomic")  # zero delta, gripper held: the formula never progresses
    for step in range(1, env.horizon - 10 + 1):
        _, _, terminated, truncated, info = env.step(hold)
        assert not terminated and not truncated, step
    # Long reaches back and forth: the one that overruns the budget runs to its end (MAPLE's),
    # never cut midway, and the episode is then truncated.
    corners = [np.array([-0.25, -0.25, 0.9]), np.array([0.1, 0.25, 0.9])]
    before = info["episode_low_level_steps"]
    for index in range(20):
        _, _, terminated, truncated, info = env.step(env.encode_action("reach", target=corners[index % 2]))
        assert not terminated
        if truncated:
            break
        before = info["episode_low_level_steps"]
        assert before < env.horizon
    assert truncated and info["episode_low_level_steps"] >= env.horizon
    assert info["episode_low_level_steps"] == before + info["low_level_steps"]
    # The last reach ran as long as reaching between the corners takes, budget or not.
    full_length = info["low_level_steps"] == env.primitive_config.max_steps["reach"]
    assert info["low_level_steps"] > env.horizon - before or info["primitive_reached"] or full_length


def test_custom_ltl_accepted(env):
    last = env.propositions[-1]
    custom = gymnasium.make(env.spec.id, ltl=f"F {last}", seed=0).unwrapped
    try:
        assert custom.formula == parse(f"F {last}")
        obs, _ = custom.reset(seed=0)
        np.testing.assert_array_equal(obs["ltl"], custom.vocabulary.encode(parse(f"F {last}"), 32))
    finally:
        custom.close()


@pytest.mark.parametrize("bad", ["F unknown_prop", "G {p}", "F({p} &", "!F {p}"])
def test_invalid_ltl_refused(env, bad):
    listing = re.escape(", ".join(env.propositions))  # every error lists the task's propositions
    with pytest.raises(ValueError, match=listing):
        type(env)(ltl=bad.format(p=env.propositions[0]))


def test_flatten_argmax_and_restriction(env):
    flat = FlattenHybridAction(env)
    params = np.linspace(-1, 1, 8, dtype=np.float32)
    action = np.concatenate([[0.1, 0.9, -0.3, 0.2, 0.0], params]).astype(np.float32)
    primitive, inner = flat.action(action)
    assert primitive == 1
    np.testing.assert_array_equal(inner, params)
    np.testing.assert_array_equal(flat.flatten((primitive, inner)), [-1, 1, -1, -1, -1, *params])

    atomic_only = FlattenHybridAction(env, primitives=("atomic",))
    assert atomic_only.action(action)[0] == 0
    push_or_release = FlattenHybridAction(env, primitives=("release", "push"))
    assert push_or_release.action(action)[0] == 3
    with pytest.raises(ValueError, match="finite"):
        flat.action(np.full(13, np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match=r"Box\(-1.0, 1.0, \(13,\)"):
        flat.action(np.zeros(12, dtype=np.float32))
    with pytest.raises(ValueError, match="subset"):
        FlattenHybridAction(env, primitives=("lift",))
