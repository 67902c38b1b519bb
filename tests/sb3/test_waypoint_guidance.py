"""Tests of the waypoint guidance modes: the paper's ``none``, potential-based shaping and the
released code's term; the planner's task return; no waypoint reached at reset."""

from __future__ import annotations

import numpy as np
import pytest
from small_models import TINY_TRANSFORMER
from stable_baselines3.common.callbacks import BaseCallback

from hytl_sb3 import HybridSAC
from hytl_sb3.hybrid_sac.waypoint_rollout import GUIDANCE_MODES, WaypointRollout
from hytl_sb3.presets import get_preset, make_model, waypoint_guidance
from hytl_sb3.waypoint_planning import WaypointGuidance

pytestmark = pytest.mark.usefixtures("one_torch_thread")

GAMMA = 0.9
WEIGHT = 10.0
WAY_DIST = 0.1
#: Two waypoints straight up from the start at 0.
PLAN = np.array([[[0.0, 0.0, 0.3], [0.0, 0.0, 0.6]]], dtype=np.float32)


def _observation(height: float) -> dict[str, np.ndarray]:
    return {"state": np.array([[0.0, 0.0, height]], dtype=np.float32)}


def _rollout(mode: str) -> WaypointRollout:
    return WaypointRollout(
        1, ["state"], "state", (0, 3), WAY_DIST, WEIGHT, 100, 10, guidance=mode, gamma=GAMMA
    )


def _walk(mode: str, path: list[float], env_reward: float = 0.5) -> tuple[list[float], WaypointRollout]:
    """The stored rewards of one episode whose end effector moves along ``path`` (heights)."""
    rollout = _rollout(mode)
    rollout.start(_observation(path[0]), PLAN)
    stored = []
    for index in range(len(path) - 1):
        done = np.array([index == len(path) - 2])
        _, _, reward = rollout.transition(
            _observation(path[index]),
            _observation(path[index + 1]),
            _observation(path[0]),
            np.full(1, env_reward, dtype=np.float32),
            done,
            lambda observation: PLAN,
            terminated=np.zeros(1, dtype=bool),  # a time limit: the last potential counts
        )
        stored.append(float(reward[0]))
    return stored, rollout


def _potential(height: float, reached: int, completed: bool = False) -> float:
    """Φ of the module doc, for the plan above."""
    distance = 0.0 if completed else abs(height - float(PLAN[0, min(reached, 1), 2]))
    return WAY_DIST * reached - distance


def test_potential_guidance_pays_exactly_the_telescoped_sum_however_long_it_stays() -> None:
    for stay in (1, 5, 20):
        path = [0.0, 0.28] + [0.6] * stay  # reach w_1, then w_2, then stay there
        stored, _ = _walk("potential", path, env_reward=0.0)
        discounted = sum(GAMMA**t * reward for t, reward in enumerate(stored))
        telescoped = WEIGHT * (GAMMA ** len(stored) * _potential(0.6, 2, completed=True) - _potential(0.0, 0))
        assert discounted == pytest.approx(telescoped, abs=1e-4)
        # every call spent at the completed plan pays w·(γ − 1)·Φ: staying is not rewarded
        assert all(reward <= 0 for reward in stored[2:])


def test_potential_guidance_pays_a_stayer_no_more_than_one_who_leaves() -> None:
    stay, _ = _walk("potential", [0.0, 0.28, 0.6, 0.6, 0.6, 0.6], env_reward=0.0)
    leave, _ = _walk("potential", [0.0, 0.28, 0.6, 0.2, -0.1, 0.0], env_reward=0.0)
    discounted = [sum(GAMMA**t * r for t, r in enumerate(rewards)) for rewards in (stay, leave)]
    assert discounted[0] <= discounted[1] + 1e-6  # Φ does not depend on where it goes after


def test_released_guidance_pays_every_call_at_the_last_waypoint() -> None:
    stored, _ = _walk("released", [0.0, 0.28, 0.6, 0.6, 0.6], env_reward=0.0)
    assert stored[2:] == [WEIGHT, WEIGHT]  # what can be farmed


def test_none_adds_nothing_to_the_reward_whatever_the_weight() -> None:
    stored, _ = _walk("none", [0.0, 0.28, 0.6, 0.6], env_reward=0.5)
    assert stored == [0.5, 0.5, 0.5]


@pytest.mark.parametrize("mode", GUIDANCE_MODES)
def test_the_planner_return_is_the_task_reward_alone(mode: str) -> None:
    stored, rollout = _walk(mode, [0.0, 0.28, 0.6, 0.6], env_reward=0.5)
    (episode,) = rollout.finished
    assert episode.episode_return == pytest.approx(1.5)  # three calls of 0.5: no guidance term
    assert mode == "none" or sum(stored) != pytest.approx(1.5)


def test_a_plan_is_not_reached_at_reset_and_one_waypoint_is_earned_per_call() -> None:
    plans = np.array([[[0.0, 0.0, 0.02], [0.0, 0.0, 0.04], [0.0, 0.0, 0.06]]], dtype=np.float32)
    guidance = WaypointGuidance(plans, way_dist=WAY_DIST)  # every waypoint within way_dist of 0
    assert guidance.index[0] == 0 and guidance.reached()[0] == 0
    guidance.advance(np.zeros((1, 3), np.float32))
    assert guidance.index[0] == 1  # one call, one waypoint
    guidance.advance(np.zeros((1, 3), np.float32))
    guidance.advance(np.zeros((1, 3), np.float32))
    assert guidance.index[0] == 2 and guidance.completed[0]
    np.testing.assert_allclose(guidance.progress(), [[1.0]])


def test_a_terminal_state_has_zero_potential() -> None:
    rollout = _rollout("potential")
    rollout.start(_observation(0.0), PLAN)
    _, _, reward = rollout.transition(
        _observation(0.0), _observation(0.1), _observation(0.0), np.zeros(1), np.array([True]),
        lambda observation: PLAN, terminated=np.array([True]),
    )  # fmt: skip
    assert float(reward[0]) == pytest.approx(-WEIGHT * _potential(0.0, 0))


def make_guided_model(make_env, guidance: str, weight: float, learning_starts: int, **overrides) -> HybridSAC:
    """A small ``hytl`` model with three waypoints and the given guidance."""
    return make_model(
        "hytl", make_env(), waypoint_guidance=guidance, waypoint_shaping_weight=weight, n_waypoints=3,
        learning_starts=learning_starts, batch_size=16, net_arch=(16,), transformer_kwargs=TINY_TRANSFORMER,
        low_level_steps_per_gradient_step=None, seed=0, **overrides,
    )  # fmt: skip


def test_potential_guidance_adds_the_plan_progress_to_what_the_policy_sees(make_env) -> None:
    model = make_guided_model(make_env, "potential", 1.0, learning_starts=20)
    model.learn(60)
    progress = model.replay_buffer.observations["waypoint_progress"][: model.replay_buffer.pos, 0]
    assert progress.shape[1] == 1 and ((progress >= 0) & (progress <= 1)).all()
    observation, _ = make_env().reset(seed=0)
    action, state = model.predict(observation, deterministic=True)
    assert len(state) == 3 and action.shape == model.action_space.shape
    assert "waypoint_progress" not in make_model("hytl", make_env()).policy.observation_space.spaces


def test_none_stores_the_env_reward_in_the_replay_buffer(make_env) -> None:
    model = make_guided_model(make_env, "none", 10.0, learning_starts=50)
    rewards = []

    class RecordRewards(BaseCallback):
        """The env rewards of every step, as SB3's rollout received them."""

        def _on_step(self) -> bool:
            rewards.append(float(self.locals["rewards"][0]))
            return True

    model.learn(40, callback=RecordRewards())
    stored = model.replay_buffer.rewards[: model.replay_buffer.pos, 0]
    np.testing.assert_allclose(stored, rewards[: len(stored)], rtol=1e-6)


def test_bad_guidance_is_refused_with_the_valid_modes(make_env) -> None:
    with pytest.raises(ValueError, match="'none', 'potential', 'released'"):
        HybridSAC("MultiInputPolicy", make_env(), waypoint_guidance="farm", use_waypoints=True)
    with pytest.raises(ValueError, match="finite number >= 0"):
        HybridSAC("MultiInputPolicy", make_env(), waypoint_shaping_weight=float("nan"))


def test_profiles_use_the_paper_guidance_and_a_per_task_entropy_switch() -> None:
    for profile in ("paper", "cpu"):
        preset = get_preset("hytl", profile, "HyTL-Stack-v0")
        assert waypoint_guidance(preset) == "none"
        assert preset.waypoint_shaping_weight == 0.0  # resolved: what the run uses
    stack = get_preset("hytl", "cpu", "HyTL-Stack-v0").hyperparameters["entropy_switch_steps"]
    lift = get_preset("hytl", "cpu", "HyTL-Lift-v0").hyperparameters["entropy_switch_steps"]
    assert lift == 8_000 and stack > lift
    assert (
        get_preset("hytl", "cpu", "HyTL-Stack-v0", entropy_switch_steps=5).hyperparameters[
            "entropy_switch_steps"
        ]
        == 5
    )  # the caller's value wins
    shaped = get_preset("hytl", "cpu", "HyTL-Stack-v0", waypoint_guidance="potential")
    assert shaped.waypoint_shaping_weight == 10.0  # the task's weight
    assert (
        get_preset("maple", "cpu", "HyTL-Stack-v0", waypoint_guidance="potential").waypoint_shaping_weight
        == 0.0
    )


def test_runs_record_the_effective_guidance_and_older_runs_read_as_released() -> None:
    from hytl_sb3.runs.options import RunOptions, preset_from_json, preset_to_json

    recorded = preset_to_json(RunOptions(env="HyTL-Stack-v0", algo="hytl", profile="cpu").preset())
    assert recorded["waypoint_guidance"] == "none" and recorded["waypoint_shaping_weight"] == 0.0
    older = {key: value for key, value in recorded.items() if key != "waypoint_guidance"}
    older["waypoint_shaping_weight"] = None
    assert preset_from_json(older, version=2).hyperparameters["waypoint_guidance"] == "released"
    assert preset_from_json(recorded).hyperparameters["waypoint_guidance"] == "none"


def test_make_model_keeps_the_guidance_of_a_profiled_preset(fake_env_class) -> None:
    from hytl_envs.wrappers import FlattenHybridAction

    preset = get_preset("hytl", "cpu", "HyTL-Stack-v0", waypoint_guidance="potential", n_waypoints=3)
    # The profile ends Stack's critic target at the time limit: the env shows the time left.
    env = FlattenHybridAction(fake_env_class(time_feature=True))
    model = make_model(preset, env)  # make_model's own default profile changes nothing
    assert model.waypoint_guidance == "potential" and model.waypoint_shaping_weight == 10.0
    assert model._waypoint_rollout is not None and model._waypoint_rollout.mode == "potential"


def _waypoint_sensitivity(model: HybridSAC) -> tuple[float, float, float]:
    """How much the parameter means, the primitive logits and Q move when only the waypoint changes."""
    import torch as th

    samples = model.replay_buffer.sample(8)
    observations = samples.observations
    moved = {**observations, "waypoint": observations["waypoint"] + 0.5}
    policy = model.policy
    with th.no_grad():
        outputs = []
        for batch in (observations, moved):
            features = policy.extract_features(batch, policy.features_extractor)
            log_pi_k, mean, _ = policy.actor.heads(features)
            q = policy.critic(features, policy.critic_actions(samples.actions))[0]
            outputs.append((log_pi_k, mean, q))
    (log_pi_k, mean, q), (moved_log_pi_k, moved_mean, moved_q) = outputs
    return (
        float((moved_mean - mean).abs().max()),
        float((moved_log_pi_k - log_pi_k).abs().max()),
        float((moved_q - q).abs().max()),
    )


@pytest.mark.parametrize("in_parameters", [True, False])
def test_waypoint_in_parameters_decides_whether_the_parameter_policy_reads_the_waypoint(
    make_env, in_parameters: bool
) -> None:
    model = make_model(
        "hytl", make_env(), n_waypoints=3, learning_starts=30, batch_size=16, net_arch=(16,),
        transformer_kwargs=TINY_TRANSFORMER, low_level_steps_per_gradient_step=None, seed=0,
        waypoint_in_parameters=in_parameters,
    )  # fmt: skip
    model.learn(50)  # a few gradient steps: both trunks trained
    parameter_shift, primitive_shift, q_shift = _waypoint_sensitivity(model)
    assert primitive_shift > 1e-6 and q_shift > 1e-6  # π_k and Q read the waypoint either way
    if in_parameters:
        assert model.actor.parameter_trunk is None and parameter_shift > 1e-6
    else:
        assert model.actor.parameter_trunk is not None and parameter_shift == 0.0
        assert model.policy._get_constructor_parameters()["waypoint_in_parameters"] is False


def test_a_saved_model_keeps_the_parameter_policy_without_waypoint(make_env, tmp_path) -> None:
    model = make_model(
        "hytl", make_env(), n_waypoints=3, learning_starts=30, batch_size=16, net_arch=(16,),
        transformer_kwargs=TINY_TRANSFORMER, seed=0, waypoint_in_parameters=False,
    )  # fmt: skip
    model.learn(40)
    model.save(tmp_path / "model")
    loaded = HybridSAC.load(tmp_path / "model", env=make_env())
    assert loaded.waypoint_in_parameters is False and loaded.actor.parameter_trunk is not None
    observation, _ = make_env().reset(seed=1)
    np.testing.assert_allclose(
        loaded.predict(observation, deterministic=True)[0], model.predict(observation, deterministic=True)[0]
    )


def test_the_parameter_policy_without_waypoint_skips_the_plan_progress_too(make_env) -> None:
    model = make_guided_model(make_env, "potential", 1.0, learning_starts=20, waypoint_in_parameters=False)
    extractor = model.policy.features_extractor
    skipped = set(range(extractor.features_dim)) - set(model.actor.parameter_columns.tolist())
    # The waypoint (3), its offset from the end effector (3) and the share of the plan reached.
    assert skipped == set(range(extractor.features_dim - 7, extractor.features_dim))
    assert extractor.waypoint_columns().sum() == 7


def test_waypoint_in_parameters_needs_waypoints(make_env) -> None:
    with pytest.raises(ValueError, match="needs use_waypoints=True"):
        make_model("maple", make_env(), waypoint_in_parameters=False)
    # The cpu profile holds the field for the presets that plan waypoints; a caller naming it on
    # maple is refused all the same.
    with pytest.raises(ValueError, match="needs use_waypoints=True"):
        make_model("maple", make_env(), profile="cpu", waypoint_in_parameters=False)
    cpu = make_model(
        "hytl", make_env(), profile="cpu", net_arch=(16,), transformer_kwargs=TINY_TRANSFORMER, seed=0
    )
    assert cpu.waypoint_in_parameters is False
    assert cpu.policy._get_constructor_parameters()["waypoint_in_parameters"] is False


def test_waypoint_in_parameters_needs_an_extractor_that_names_the_waypoint_columns(make_env) -> None:
    from stable_baselines3.common.torch_layers import CombinedExtractor

    from hytl_sb3.hybrid_sac.policies import HybridSACPolicy

    model = make_model("hytl", make_env(), n_waypoints=3, net_arch=(16,), transformer_kwargs=TINY_TRANSFORMER)
    spaces = (model.policy.observation_space, model.action_space, lambda _: 1e-3)
    policy = HybridSACPolicy(*spaces, features_extractor_class=CombinedExtractor, net_arch=[16])
    assert policy.actor.parameter_trunk is None  # reading every column needs no column names
    with pytest.raises(ValueError, match="CombinedExtractor has no waypoint_columns"):
        HybridSACPolicy(*spaces, features_extractor_class=CombinedExtractor, waypoint_in_parameters=False)
