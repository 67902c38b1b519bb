"""HyTL-Lift-v0 end to end: every primitive driven by scripted parameters, rewards, episodes."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import hytl_envs  # noqa: F401
from hytl_envs.ltl import TRUE, parse
from hytl_envs.wrappers import FlattenHybridAction

CUBE = slice(11, 14)  # cube position in the state vector
CUBE_QUAT = slice(14, 18)
GRIPPER_QPOS = slice(7, 9)
ABOVE = np.array([0.0, 0.0, 0.1])  # the lift target, over the cube


@pytest.fixture(scope="module")
def env():
    env = gymnasium.make("HyTL-Lift-v0", seed=0).unwrapped
    yield env
    env.close()


def cube_yaw(state: np.ndarray) -> float:
    x, y, z, w = state[CUBE_QUAT]
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def grasp_cube(env, obs):
    """Grasp at the cube with the yaw of its faces nearest the gripper's (cube: every 90°)."""
    yaw = cube_yaw(obs["state"])
    action = env.encode_action("grasp", target=obs["state"][CUBE], yaw=yaw, symmetry=np.pi / 2)
    np.testing.assert_array_equal(
        action[1],
        env.encode_action("grasp", target=obs["state"][CUBE], yaw=yaw + np.pi / 2, symmetry=np.pi / 2)[1],
    )
    return env.step(action)


def test_spaces_and_interface(env):
    assert env.primitive_names == ("atomic", "reach", "grasp", "push", "release")
    assert env.propositions == ("cube_grasped", "cube_lifted")
    assert env.formula == parse("F(cube_grasped & F cube_lifted)")
    assert env.action_space == gymnasium.spaces.Tuple(
        (gymnasium.spaces.Discrete(5), gymnasium.spaces.Box(-1, 1, (8,), np.float32))
    )
    assert env.observation_space["state"].shape == (21,)
    assert env.observation_space["ltl"].dtype == np.int16
    assert env.observation_space["ltl"].high.max() == len(env.vocabulary) - 1
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["state"][:3], info["eef_pos"], atol=1e-6)
    np.testing.assert_array_equal(obs["ltl"], env.vocabulary.encode(env.formula, 32))
    keypoints = env.keypoints()
    np.testing.assert_allclose(keypoints["grasp"][0], obs["state"][CUBE], atol=1e-6)
    np.testing.assert_allclose(keypoints["reach"][0], obs["state"][CUBE] + ABOVE, atol=1e-6)
    assert keypoints["push"] == []


@pytest.mark.parametrize("target", [(-0.15, 0.10, 0.90), (0.05, -0.15, 0.85)])
def test_reach_ends_within_2cm(env, target):
    env.reset(seed=2)
    _, reward, terminated, _, info = env.step(env.encode_action("reach", target=target))
    assert info["primitive"] == "reach" and info["primitive_reached"]
    assert np.linalg.norm(info["eef_pos"] - np.array(target)) < 0.02
    assert 1 <= info["low_level_steps"] <= 15
    assert not terminated
    # far from the reach keypoint (10 cm above the cube): penalised
    assert info["r_aff"] < 0
    assert reward == pytest.approx(info["r_env"] + info["r_aff"] + info["r_phi"])


@pytest.mark.parametrize("seed", [3, 4])
def test_grasp_then_lift_satisfies_formula(env, seed):
    obs, _ = env.reset(seed=seed)
    cube = obs["state"][CUBE].copy()
    obs, reward, terminated, truncated, info = grasp_cube(env, obs)
    assert env.propositions == ("cube_grasped", "cube_lifted")
    np.testing.assert_array_equal(info["label_vector"], [True, False])
    assert env.label_names(info["label_vector"]) == {"cube_grasped"}
    assert info["ltl"] == "F cube_lifted"
    assert info["r_aff"] == 0.0  # the target is the grasp keypoint
    assert info["primitive_reached"] and not terminated
    np.testing.assert_array_equal(obs["ltl"], env.vocabulary.encode(parse("F cube_lifted"), 32))

    obs, reward, terminated, truncated, info = env.step(env.encode_action("reach", target=cube + ABOVE))
    assert env.label_names(info["label_vector"]) == {"cube_grasped", "cube_lifted"}
    assert obs["state"][CUBE][2] > cube[2] + 0.04
    assert env.progressed_formula == TRUE and info["ltl"] == "true"
    assert not terminated and not truncated and info["is_success"]  # success does not end it
    assert info["r_phi"] == 1.0
    assert info["r_env"] == pytest.approx(5.0)  # robosuite's lift stage, scaled to 5
    assert reward == pytest.approx(info["r_env"] + info["r_aff"] + info["r_phi"])
    assert obs["ltl"][0] == env.vocabulary.encode(TRUE, 32)[0]

    # The formula stays true: r_phi is paid at every later call, until the budget truncates.
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(env.encode_action("atomic"))
        assert not terminated and info["is_success"] and info["ltl"] == "true" and info["r_phi"] == 1.0
        # the hold keeps it up
        assert env.label_names(info["label_vector"]) == {"cube_grasped", "cube_lifted"}
        np.testing.assert_array_equal(obs["ltl"], env.vocabulary.encode(TRUE, 32))
    assert info["episode_low_level_steps"] == env.horizon


def test_terminate_on_success_ends_the_episode_once_true():
    env = gymnasium.make("HyTL-Lift-v0", terminate_on_success=True, seed=0).unwrapped
    try:
        obs, _ = env.reset(seed=3)
        cube = obs["state"][CUBE].copy()
        grasp_cube(env, obs)
        _, _, terminated, truncated, info = env.step(env.encode_action("reach", target=cube + ABOVE))
        assert terminated and not truncated and info["is_success"] and info["r_phi"] == 1.0
        with pytest.raises(RuntimeError, match="call reset"):
            env.step(env.encode_action("atomic"))
    finally:
        env.close()


def test_time_feature_is_the_share_of_the_budget_left_at_the_end_of_the_state():
    timed = gymnasium.make("HyTL-Lift-v0", time_feature=True, seed=0)
    plain = gymnasium.make("HyTL-Lift-v0", seed=0)
    try:
        assert timed.observation_space["state"].shape[0] == plain.observation_space["state"].shape[0] + 1
        obs, _ = timed.reset(seed=3)
        plain_obs, _ = plain.reset(seed=3)
        assert obs["state"][-1] == 1.0 and timed.observation_space.contains(obs)
        np.testing.assert_array_equal(obs["state"][:-1], plain_obs["state"])
        truncated, used = False, 0
        while not truncated:
            obs, _, _, truncated, info = timed.step(
                timed.unwrapped.encode_action("reach", target=[0.0, 0.0, 1.1])
            )
            plain_obs, *_ = plain.step(plain.unwrapped.encode_action("reach", target=[0.0, 0.0, 1.1]))
            used += int(info["low_level_steps"])
            assert obs["state"][-1] == pytest.approx(max(0.0, 1.0 - used / 150), abs=1e-6)
            np.testing.assert_array_equal(obs["state"][:-1], plain_obs["state"])
        assert obs["state"][-1] == 0.0 and timed.observation_space.contains(obs)
        obs, _ = timed.reset(seed=4)
        assert obs["state"][-1] == 1.0
    finally:
        timed.close()
        plain.close()


def test_a_violated_formula_terminates_with_the_penalty():
    env = gymnasium.make("HyTL-Lift-v0", ltl="!cube_grasped U cube_lifted", seed=0).unwrapped
    try:
        obs, _ = env.reset(seed=3)
        _, reward, terminated, _, info = grasp_cube(env, obs)
        assert info["ltl"] == "false" and terminated and not info["is_success"]
        assert info["r_phi"] == -1.0
        assert reward == pytest.approx(info["r_env"] + info["r_aff"] - 1.0)
    finally:
        env.close()


def test_release_opens_gripper_and_drops_cube():
    # a formula that stays open after the lift, so that the episode goes on to the release
    env = gymnasium.make("HyTL-Lift-v0", ltl="F(cube_lifted & F(!cube_grasped & !cube_lifted))", seed=0)
    env = env.unwrapped
    try:
        obs, _ = env.reset(seed=5)
        cube = obs["state"][CUBE].copy()
        grasp_cube(env, obs)
        obs, _, terminated, _, info = env.step(env.encode_action("reach", target=cube + ABOVE))
        assert info["ltl"] == "F(!cube_grasped & !cube_lifted)" and not terminated
        opening_held = obs["state"][GRIPPER_QPOS][0] - obs["state"][GRIPPER_QPOS][1]
        assert obs["state"][CUBE][2] > cube[2] + 0.05
        obs, _, terminated, _, info = env.step(env.encode_action("release"))
        opening = obs["state"][GRIPPER_QPOS][0] - obs["state"][GRIPPER_QPOS][1]
        assert info["low_level_steps"] == env.primitive_config.release_steps == 10
        assert opening > opening_held + 0.01
        resting = 0.80 + env.sim_env.cube.size[2]  # the cube's centre when it rests on the table
        assert obs["state"][CUBE][2] == pytest.approx(resting, abs=0.005)
        assert env.label_names(info["label_vector"]) == set()
        assert not terminated and info["is_success"]
    finally:
        env.close()


def test_push_moves_cube(env):
    obs, _ = env.reset(seed=6)
    cube = obs["state"][CUBE].copy()
    start = cube + np.array([-0.08, 0.0, 0.0])
    action = env.encode_action("push", target=start, yaw=np.pi / 2, delta=(0.16, 0.0, 0.0))
    obs, _, _, _, info = env.step(action)
    moved = obs["state"][CUBE] - cube
    assert moved[0] > 0.03  # pushed along +x
    assert abs(moved[1]) < 0.03
    assert info["low_level_steps"] <= 20


def test_atomic_moves_by_delta(env):
    obs, _ = env.reset(seed=7)
    eef = obs["state"][:3].copy()
    obs, _, _, _, info = env.step(env.encode_action("atomic", delta=(0.0, 0.0, -0.04)))
    assert info["low_level_steps"] == 1 and info["r_aff"] == 0.0
    # the goal is 4 cm below; one 0.1 s control step from rest covers part of it
    moved = obs["state"][:3] - eef
    assert moved[2] < -0.01
    assert np.linalg.norm(moved[:2]) < 0.5 * abs(moved[2])


def test_affordance_penalty(env):
    obs, _ = env.reset(seed=8)
    far = obs["state"][CUBE] + np.array([0.0, 0.15, 0.0])
    _, reward, _, _, info = env.step(env.encode_action("grasp", target=far, yaw=0.0))
    # 15 cm off in y, threshold 3 cm: 1 - tanh(10 · 0.12) = 0.166...
    target = far.copy()
    target[2] = min(target[2], 0.85)
    excess = np.maximum(np.abs(env.keypoints()["grasp"][0] - target) - 0.03, 0).sum()
    assert info["affordance"] < 0.3
    assert info["r_aff"] == pytest.approx(-15.0 * (1.0 - info["affordance"]))
    assert excess > 0.1
    assert reward == pytest.approx(info["r_env"] + info["r_aff"] + info["r_phi"])


def test_truncation_at_budget(env):
    env.reset(seed=9)
    total, calls = 0, 0
    while True:
        _, _, terminated, truncated, info = env.step(env.encode_action("reach", target=(0.1, 0.25, 0.95)))
        total += info["low_level_steps"]
        calls += 1
        assert not terminated
        if truncated:
            break
        assert total < 150
    assert total == info["episode_low_level_steps"] >= 150


def test_seeded_determinism(env):
    rng = np.random.default_rng(0)
    actions = [(int(rng.integers(5)), rng.uniform(-1, 1, 8).astype(np.float32)) for _ in range(6)]

    def rollout():
        obs, _ = env.reset(seed=11)
        trajectory = [obs["state"]]
        for action in actions:
            obs, reward, *_ = env.step(action)
            trajectory.append(np.append(obs["state"], reward))
        return trajectory

    first, second = rollout(), rollout()
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other, _ = env.reset(seed=12)
    assert not np.array_equal(other["state"], first[0])


def test_out_of_range_params_are_clipped(env):
    params = np.array([3.0, -7.0, 2.0, 0, 0, 0, 0, 0], dtype=np.float32)
    env.reset(seed=14)
    clipped = env.step((1, np.clip(params, -1, 1)))[0]["state"]
    env.reset(seed=14)
    raw = env.step((1, params))[0]["state"]
    np.testing.assert_array_equal(clipped, raw)


@pytest.mark.parametrize(
    ("action", "match"),
    [
        ((1, np.full(8, np.nan)), "finite"),
        ((0, np.array([0, 0, np.inf, 0, 0, 0, 0, 0])), "finite"),
        ((1, np.zeros(7)), r"Tuple\(Discrete\(5\)"),
        ((5, np.zeros(8)), r"Tuple\(Discrete\(5\)"),
        ((-1, np.zeros(8)), "primitive index"),
        ((1.5, np.zeros(8)), "primitive index"),
        (np.zeros(13), r"Tuple\(Discrete\(5\)"),
        ((1, "abcdefgh"), "not real numbers"),
        ((1, ["0.5"] * 8), "not real numbers"),
        ((1, np.full(8, 1 + 2j)), "not real numbers"),
        ((1, {"target": (0, 0, 0.9)}), "not real numbers"),
        ((1, None), "not real numbers"),
        ((1, [None] * 8), "not real numbers"),
        ((1, [[0.0] * 4] * 2), r"bad parameter shape \(2, 4\)"),
        ((1, [[0.0, 1.0], [0.0]]), "not real numbers"),
    ],
)
def test_bad_actions_raise(env, action, match):
    env.reset(seed=15)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ("abcdefgh", "not real numbers"),
        (np.full(8, 1 + 2j), "not real numbers"),
        ({"target": (0, 0, 0.9)}, "not real numbers"),
        (None, "not real numbers"),
        ([[0.0] * 4] * 2, "bad parameter shape"),
    ],
)
def test_bad_action_messages_name_the_space(env, params, match):
    env.reset(seed=15)
    with pytest.raises(ValueError, match=match) as error:
        env.step((1, params))
    space = "Tuple(Discrete(5), Box(-1.0, 1.0, (8,), float32))"
    assert f"expected a (primitive, parameters) pair in {space}, got (1, " in str(error.value)


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.full(13, np.nan), "finite"),
        (np.zeros(8), r"bad action shape \(8,\)"),
        ("a" * 13, "not real numbers"),
        (np.full(13, 1j), "not real numbers"),
        ({"primitive": 1}, "not real numbers"),
        (None, "not real numbers"),
        ([[0.0] * 13, [0.0]], "not real numbers"),
        ([[0.0] * 13], r"bad action shape \(1, 13\)"),
    ],
)
def test_bad_flat_actions_raise(env, action, match):
    flat = FlattenHybridAction(env)
    flat.reset(seed=15)
    with pytest.raises(ValueError, match=match) as error:
        flat.step(action)
    if match != "finite":
        assert "expected an action in Box(-1.0, 1.0, (13,), float32)" in str(error.value)


def test_a_closed_env_refuses_reset_and_step():
    env = gymnasium.make("HyTL-Lift-v0", seed=0)
    env.reset(seed=0)
    action = env.unwrapped.encode_action("atomic")
    env.close()
    env.close()  # harmless
    for call in (
        env.reset,
        env.unwrapped.reset,
        lambda: env.step(action),
        lambda: env.unwrapped.step(action),
    ):
        with pytest.raises(RuntimeError, match="the env is closed; make a new one"):
            call()


def test_encode_action_requires_its_arguments(env):
    with pytest.raises(ValueError, match="target"):
        env.encode_action("grasp")
    with pytest.raises(ValueError, match="unknown primitive"):
        env.encode_action("lift")
    index, params = env.encode_action("release")
    assert index == 4 and params.dtype == np.float32 and not params.any()


def test_render_rgb_array(offscreen_rendering):
    env = gymnasium.make("HyTL-Lift-v0", render_mode="rgb_array", seed=0, render_size=(64, 80))
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (64, 80, 3) and frame.dtype == np.uint8
        assert frame.std() > 5  # a scene, not a blank buffer
    finally:
        env.close()


def test_without_the_compiled_loop_the_env_falls_back_to_robosuite_step(monkeypatch):
    """Where numpy's OpenBLAS cannot be found (not Linux, another BLAS), the env still works."""
    from hytl_envs.simulation import fast_control

    def unavailable():
        raise RuntimeError("FastController needs numpy's bundled OpenBLAS; none is loaded from site-packages")

    monkeypatch.setattr(fast_control, "c_functions", unavailable)
    with pytest.warns(UserWarning, match="fast low-level loop unavailable"):
        fallback = gymnasium.make("HyTL-Lift-v0").unwrapped
    assert fallback._arm.fast is False
    fallback.reset(seed=3)
    *_, info = fallback.step(fallback.encode_action("reach", target=np.array([0.0, 0.0, 0.9])))
    assert info["low_level_steps"] >= 1
    with pytest.raises(RuntimeError, match="unavailable here"):
        fallback._arm.fast = True
    fallback.close()


def test_separately_built_envs_agree_after_the_same_seeded_reset():
    """Model-level randomness (Lift's cube size) must not differ between instances."""
    first, second = gymnasium.make("HyTL-Lift-v0").unwrapped, gymnasium.make("HyTL-Lift-v0").unwrapped
    try:
        np.testing.assert_array_equal(first.reset(seed=4)[0]["state"], second.reset(seed=4)[0]["state"])
        action = first.encode_action("reach", target=np.array([0.0, 0.05, 0.9]))
        assert first.step(action)[1] == second.step(action)[1]
    finally:
        first.close()
        second.close()


def test_a_formula_object_is_checked_like_text(env):
    from hytl_envs.ltl import Eventually, Not, Prop

    with pytest.raises(ValueError, match=r"not co-safe.*task propositions: cube_grasped, cube_lifted"):
        type(env)(ltl=Not(Eventually(Prop("cube_grasped"))))


def test_stepping_after_the_episode_ended_is_refused(env):
    env.reset(seed=7)
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(env.encode_action("reach", target=(0.1, 0.25, 0.95)))
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(env.encode_action("atomic"))
