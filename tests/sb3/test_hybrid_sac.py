"""Tests of HybridSAC on the fake hybrid LTL env: learning, save/load, determinism, logging, planner."""

from __future__ import annotations

import itertools
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from hytl_sb3 import HybridSAC
from hytl_sb3.hybrid_sac.waypoint_rollout import PlannedEpisode
from hytl_sb3.presets import make_model
from hytl_sb3.waypoint_planning import WaypointGuidance

#: Small networks and fast learning for the fake env (the presets keep MAPLE's defaults).
FAST = {
    "learning_rate": 1e-3,
    "batch_size": 64,
    "learning_starts": 200,
    "buffer_size": 10_000,
    "tau": 0.01,
    "net_arch": (64, 64),
    "transformer_kwargs": {"d_model": 16, "n_heads": 2, "n_layers": 1, "dim_feedforward": 32},
    "ltl2action_kwargs": {"hidden_dim": 16, "n_message_passing": 2, "output_dim": 16},
    "n_waypoints": 3,
    "low_level_steps_per_gradient_step": None,  # one gradient step per call: one-call episodes
}
LEARNING_STEPS = 1_200
#: The fake env's optimal return, ``reward_phi + task.max_task_reward`` (see tests/conftest.py).
OPTIMAL_RETURN = 2.0


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def evaluate(
    model: HybridSAC, make_env: Callable[[], gymnasium.Env], episodes: int = 100
) -> dict[str, float]:
    """Deterministic return, primitive accuracy and parameter score on fresh fake episodes."""
    env = make_env()
    returns, correct, parameter_scores = [], [], []
    for episode in range(episodes):
        observation, _ = env.reset(seed=10_000 + episode)
        action, _ = model.predict(observation, deterministic=True)
        _, reward, _, _, info = env.step(action)
        returns.append(reward)
        correct.append(info["is_success"])  # the formula became true: the primitive was right
        parameter_scores.append(info["r_env"])
    return {
        "return": float(np.mean(returns)),
        "primitive_accuracy": float(np.mean(correct)),
        "parameter_score": float(np.mean(parameter_scores)),
    }


def train(
    make_env: Callable[[], gymnasium.Env],
    preset: str,
    steps: int = LEARNING_STEPS,
    seed: int = 0,
    **overrides: Any,
) -> HybridSAC:
    model = make_model(preset, make_env(), seed=seed, **{**FAST, **overrides})
    model.set_logger(configure(None, []))
    return model.learn(steps)


def hytl_and_its_initial_encoder(
    make_env: Callable[[], gymnasium.Env], steps: int
) -> tuple[HybridSAC, dict[str, th.Tensor]]:
    model = make_model("hytl", make_env(), seed=0, **FAST)
    model.set_logger(configure(None, []))
    initial_encoder = {
        k: v.clone() for k, v in model.policy.features_extractor.ltl_encoder.state_dict().items()
    }
    th.set_num_threads(1)
    model.learn(steps)
    return model, initial_encoder


@pytest.fixture(scope="module")
def trained_hytl(make_env) -> tuple[HybridSAC, dict[str, th.Tensor]]:
    """``hytl`` trained until it has learned the fake task (the slow learning test)."""
    return hytl_and_its_initial_encoder(make_env, LEARNING_STEPS)


@pytest.fixture(scope="module")
def briefly_trained_hytl(make_env) -> tuple[HybridSAC, dict[str, th.Tensor]]:
    """``hytl`` after 200 gradient steps: enough for the encoder, the logs, the replay and a save."""
    return hytl_and_its_initial_encoder(make_env, FAST["learning_starts"] + 200)


@pytest.mark.slow
def test_hytl_learns_formula_dependent_primitive_and_state_dependent_parameter(
    trained_hytl, make_env
) -> None:
    scores = evaluate(trained_hytl[0], make_env)
    assert scores["primitive_accuracy"] >= 0.95, scores
    assert scores["return"] >= OPTIMAL_RETURN - 0.15, scores


@pytest.mark.slow
def test_traps_learns_the_fake_task(make_env) -> None:
    scores = evaluate(train(make_env, "traps-tf-ltl"), make_env)
    assert scores["primitive_accuracy"] >= 0.95, scores
    assert scores["return"] >= OPTIMAL_RETURN - 0.15, scores


@pytest.mark.slow
def test_maple_without_the_formula_stays_at_chance_on_the_primitive(make_env) -> None:
    scores = evaluate(train(make_env, "maple"), make_env)
    assert scores["primitive_accuracy"] <= 0.65, scores  # chance is 0.5: the formula is invisible
    assert scores["parameter_score"] >= 0.85, scores  # the state-dependent part is learned


def test_encoder_weights_change_during_training(briefly_trained_hytl) -> None:
    model, initial = briefly_trained_hytl
    final = model.policy.features_extractor.ltl_encoder.state_dict()
    changed = [name for name in initial if not th.equal(initial[name], final[name])]
    assert "token_embedding.weight" in changed and any(name.startswith("blocks.") for name in changed)


def test_train_keys_are_logged(briefly_trained_hytl) -> None:
    model, _ = briefly_trained_hytl
    logged = set(model.logger.name_to_value)
    expected = {
        "train/critic_loss",
        "train/actor_loss",
        "train/ent_coef_discrete",
        "train/ent_coef_continuous",
        "train/ent_coef_discrete_loss",
        "train/ent_coef_continuous_loss",
        "train/target_entropy_discrete",
        "train/target_entropy_continuous",
        "train/planner_loss",
        "train/planner_return_baseline",
    }
    assert expected <= logged, expected - logged


def test_replay_stores_the_current_waypoint(briefly_trained_hytl) -> None:
    model, _ = briefly_trained_hytl
    buffer = model.replay_buffer
    stored = buffer.observations["waypoint"][: buffer.pos, 0]
    assert stored.shape == (buffer.pos, 3) and np.isfinite(stored).all()
    assert np.abs(stored).sum() > 0 and model.last_waypoints.shape == (1, 3, 3)


def first_observations(make_env: Callable[[], gymnasium.Env], episodes: int) -> dict[str, np.ndarray]:
    """The first observations of ``episodes`` fake episodes (seeds 0, 1, ...), vectorised."""
    env = make_env()
    observations = [env.reset(seed=seed)[0] for seed in range(episodes)]
    return {key: np.stack([o[key] for o in observations]) for key in observations[0]}


def test_save_load_round_trip_predicts_the_same(briefly_trained_hytl, make_env, tmp_path: Path) -> None:
    model, _ = briefly_trained_hytl
    batch = first_observations(make_env, 20)
    expected, _ = model.predict(batch, deterministic=True)
    path = tmp_path / "hytl.zip"
    model.save(path)

    loaded = HybridSAC.load(path)
    for name, value in model.policy.state_dict().items():  # every weight restored exactly
        assert th.equal(loaded.policy.state_dict()[name], value), name
    actions, _ = loaded.predict(batch, deterministic=True)
    # The same weights may still give float32 results one ulp apart: the attention kernels
    # PyTorch picks for a freshly loaded module can differ from the trained one's.
    np.testing.assert_allclose(actions, expected, rtol=0, atol=1e-6)
    assert th.equal(loaded.log_ent_coef_discrete, model.log_ent_coef_discrete)
    assert th.equal(loaded.log_ent_coef_continuous, model.log_ent_coef_continuous)
    for name, value in model.policy.planner.state_dict().items():
        assert th.equal(loaded.policy.planner.state_dict()[name], value)
    assert loaded.policy.planner_optimizer.state_dict()["state"]  # Adam moments restored
    assert loaded.ent_coef_optimizer.state_dict()["state"]

    np.savez(tmp_path / "batch.npz", **batch)
    script = textwrap.dedent(
        f"""
        import numpy as np, torch
        from hytl_sb3 import HybridSAC
        data = np.load({str(tmp_path / "batch.npz")!r})
        model = HybridSAC.load({str(path)!r})
        actions, _ = model.predict({{k: data[k] for k in data.files}}, deterministic=True)
        np.save({str(tmp_path / "fresh.npy")!r}, actions)
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, cwd=Path(__file__).parent)
    # A fresh process may pick other CPU kernels too (other thread counts, reduction orders).
    np.testing.assert_allclose(np.load(tmp_path / "fresh.npy"), expected, rtol=0, atol=1e-6)


def test_same_seed_same_result(make_env) -> None:
    def run() -> np.ndarray:
        model = train(make_env, "hytl", steps=120, seed=3, learning_starts=60)
        return th.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()

    np.testing.assert_array_equal(run(), run())


@pytest.mark.slow
def test_vec_envs_evaluate_policy_and_callbacks(make_env) -> None:
    class CountSteps(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.calls = 0

        def _on_step(self) -> bool:
            self.calls += 1
            return True

    for vec_env in (DummyVecEnv([make_env] * 2), SubprocVecEnv([make_env] * 2)):
        model = make_model("hytl", vec_env, seed=0, **{**FAST, "learning_starts": 20})
        callback = CountSteps()
        model.learn(80, callback=callback)
        assert callback.calls == 40 and model.num_timesteps == 80
        mean_return, _ = evaluate_policy(model, vec_env, n_eval_episodes=6, deterministic=True)
        assert np.isfinite(mean_return)
        vec_env.close()


def test_sac_preset_only_uses_the_atomic_primitive(make_env) -> None:
    model = train(make_env, "sac", steps=150, learning_starts=50)
    actions, _ = model.predict(first_observations(make_env, 30))
    assert (actions[:, :5].argmax(axis=1) == 0).all()
    stored = model.replay_buffer.actions[: model.replay_buffer.pos, 0, :5]
    assert (stored.argmax(axis=1) == 0).all()  # warm-up actions too
    assert model.target_entropies()[0] == 0.0  # one allowed primitive: no discrete entropy


def test_sac_continuous_target_counts_the_five_atomic_parameters(make_env) -> None:
    model = make_model("sac", make_env(), entropy_switch_steps=10, **FAST)
    model._n_updates = 10
    assert model.target_entropies() == (0.0, -5.0)


class _CountUpdates(BaseCallback):
    """Records, after every call, the low-level steps it reported and the gradient steps so far."""

    def __init__(self) -> None:
        super().__init__()
        self.low_level_steps: list[int] = []

    def _on_step(self) -> bool:
        self.low_level_steps.append(int(self.locals["infos"][0]["low_level_steps"]))
        return True


def test_update_ratio_counts_low_level_steps_not_calls(make_env) -> None:
    model = make_model(
        "maple",
        make_env(),
        seed=0,
        **{**FAST, "learning_starts": 20, "low_level_steps_per_gradient_step": 3.0},
    )
    model.set_logger(configure(None, []))
    counter = _CountUpdates()
    model.learn(60, callback=counter)
    after_warm_up = sum(counter.low_level_steps[20:])  # calls 21..60 (the warm-up trains nothing)
    assert model._n_updates == after_warm_up // 3
    assert model._low_level_steps_to_train == pytest.approx(after_warm_up % 3)
    assert model.num_low_level_steps == sum(counter.low_level_steps)  # the warm-up counted too
    assert set(counter.low_level_steps) > {1}  # long primitives counted as such
    assert model._n_updates > 40  # more than one gradient step per call: the calls were long
    with pytest.raises(ValueError, match="must be positive"):
        make_model("maple", make_env(), low_level_steps_per_gradient_step=0.0)


def test_entropy_targets_follow_maples_schedule(make_env) -> None:
    model = make_model("hytl", make_env(), entropy_switch_steps=10, **FAST)
    assert model.target_entropies() == pytest.approx((0.97 * np.log(5), 0.0))
    model._n_updates = 10
    assert model.target_entropies() == pytest.approx((0.5 * np.log(5), -8.0))


def test_planner_reinforce_moves_waypoints_towards_higher_return(make_env) -> None:
    model = make_model("hytl", make_env(), seed=0, **{**FAST, "planner_learning_rate": 3e-3})
    model.set_logger(configure(None, []))
    batch = first_observations(make_env, 32)
    rollout = model._waypoint_rollout
    target = np.array([0.3, -0.2, 0.25], dtype=np.float32)

    def distance() -> float:
        plans, _ = model.plan_waypoints(batch, deterministic=True)
        return float(np.linalg.norm(plans[:, 0] - target, axis=1).mean())

    before = distance()
    for _ in range(60):
        plans, _ = model.plan_waypoints(batch)
        for index, plan in enumerate(plans):
            episode: PlannedEpisode = rollout.episode(batch, index, plan)
            episode.episode_return = -float(np.linalg.norm(plan[0] - target))
            rollout.finished.append(episode)
        assert rollout.train_planner(model.policy, model.logger) is not None
    assert distance() < 0.5 * before


def test_waypoint_guidance_moves_on_within_way_dist() -> None:
    plans = np.array([[[0.0, 0.0, 0.1], [0.0, 0.0, 0.5], [0.0, 0.0, 0.9]]], dtype=np.float32)
    guidance = WaypointGuidance(plans, way_dist=0.1)
    guidance.advance(np.zeros((1, 3), np.float32))  # 0.1 away: not within
    assert guidance.index[0] == 0
    guidance.advance(np.array([[0.0, 0.0, 0.45]], np.float32))  # past w_1? no: needs w_1 first
    assert guidance.index[0] == 0
    guidance.advance(np.array([[0.0, 0.0, 0.12]], np.float32))
    assert guidance.index[0] == 1
    guidance.advance(np.array([[0.0, 0.0, 0.52]], np.float32))
    assert not guidance.completed[0]  # the last waypoint is current, not yet reached
    guidance.advance(np.array([[0.0, 0.0, 0.9]], np.float32))
    assert guidance.completed[0]
    assert guidance.index[0] == 2  # the last waypoint stays current
    np.testing.assert_array_equal(guidance.current(), plans[:, 2])


def _guidance_rewards(bonus_once: bool, path: list[float]) -> list[float]:
    """The guidance term of one env whose end effector moves along ``path`` (heights, m) under the
    plan 0.3 → 0.6, weight 10, way_dist 0.1 m; the episode ends at the path's last point."""
    from hytl_sb3.hybrid_sac.waypoint_rollout import WaypointRollout

    plan = np.array([[[0.0, 0.0, 0.3], [0.0, 0.0, 0.6]]], dtype=np.float32)
    rollout = WaypointRollout(
        1, ["state"], "state", (0, 3), 0.1, 10.0, 100, 10, bonus_once=bonus_once, guidance="released"
    )

    def observation(height: float) -> dict[str, np.ndarray]:
        return {"state": np.array([[0.0, 0.0, height]], dtype=np.float32)}

    rollout.start(observation(path[0]), plan)
    rewards = []
    for index, (before, after) in enumerate(itertools.pairwise(path)):
        done = np.array([index == len(path) - 2])
        _, _, stored = rollout.transition(
            observation(before), observation(after), observation(path[0]), np.zeros(1), done, lambda o: plan
        )
        rewards.append(round(float(stored[0]), 4))
    return rewards


def test_waypoint_bonus_once_pays_each_arrival_once_and_nothing_for_staying_at_the_last() -> None:
    # up to w_1 (arrival), towards w_2 (+1 m·10 per m closer), w_2 (arrival), then three calls there
    path = [0.0, 0.25, 0.4, 0.55, 0.58, 0.6, 0.59]
    released = _guidance_rewards(False, path)
    once = _guidance_rewards(True, path)
    assert released == [10.0, 1.5, 10.0, 10.0, 10.0, 10.0]  # every call at the last waypoint pays
    assert once == [10.0, 1.5, 10.0, 0.0, 0.0, 0.0]
    # a plan is never reached at reset: starting at w_1, a call has to end within way_dist of it
    assert _guidance_rewards(True, [0.3, 0.45, 0.6, 0.6]) == [-1.5, -1.5, 0.0]
    assert _guidance_rewards(True, [0.3, 0.32, 0.45, 0.6]) == [10.0, 1.3, 10.0]


def test_predict_carries_waypoint_plans_as_state(make_env) -> None:
    model = make_model("hytl", make_env(), seed=0, **FAST)
    env = make_env()
    observation, _ = env.reset(seed=0)
    action, state = model.predict(observation, deterministic=True)
    assert action.shape == (13,) and state[0].shape == (1, 3, 3)
    again, next_state = model.predict(
        observation, state=state, episode_start=np.zeros(1, bool), deterministic=True
    )
    np.testing.assert_array_equal(next_state[0], state[0])  # same episode: same plan
    assert state[1][0] == 0  # a new plan starts at its first waypoint, whatever the distance
    eef = observation["state"][model.eef_slice[0] : model.eef_slice[1]]
    earned = int(np.linalg.norm(eef - state[0][0, 0]) < model.way_dist)  # the call ended there
    assert next_state[1][0] == earned
    policy_observation, _ = model.waypoint_observation(
        observation, state=state, episode_start=np.zeros(1, bool), deterministic=True
    )
    np.testing.assert_array_equal(policy_observation["waypoint"][0], state[0][0, earned])
    np.testing.assert_array_equal(again, model.predict(policy_observation, deterministic=True)[0][0])


def test_predict_restarts_the_plans_of_the_envs_whose_episode_starts(make_env) -> None:
    model = make_model("hytl", make_env(), seed=0, **FAST)
    batch = first_observations(make_env, 3)
    _, state = model.predict(batch, deterministic=True)
    other_batch = first_observations(make_env, 6)
    other = {key: value[3:] for key, value in other_batch.items()}
    fresh, _ = model.plan_waypoints(other, deterministic=True)
    _, next_state = model.predict(
        other, state=state, episode_start=np.array([False, True, False]), deterministic=True
    )
    np.testing.assert_array_equal(next_state[0][[0, 2]], state[0][[0, 2]])  # their episodes go on
    np.testing.assert_array_equal(next_state[0][1], fresh[1])  # a new episode: a new plan
    assert not np.array_equal(fresh[1], state[0][1])


def test_predict_of_one_observation_is_that_of_a_batch_of_one(make_env) -> None:
    model = make_model("hytl", make_env(), seed=0, **FAST)
    batch = first_observations(make_env, 2)
    actions, state = model.predict(batch, deterministic=True)
    single = {key: value[1] for key, value in batch.items()}
    action, single_state = model.predict(single, deterministic=True)
    assert action.shape == actions.shape[1:]
    np.testing.assert_allclose(action, actions[1], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(single_state[0][0], state[0][1], rtol=1e-6, atol=1e-6)
    observation, _ = model.waypoint_observation(single, deterministic=True)
    assert observation["waypoint"].shape == (1, 3)
    cut = {**single, "state": single["state"][:-1]}  # neither one observation nor a batch
    with pytest.raises(ValueError, match="observation"):
        model.predict(cut, deterministic=True)


class _StopAfter(BaseCallback):
    """Stops learning at the ``calls``-th call and sums the low-level steps of the calls it saw."""

    def __init__(self, calls: int) -> None:
        super().__init__()
        self.calls = calls
        self.low_level_steps = 0

    def _on_step(self) -> bool:
        self.low_level_steps += sum(int(info["low_level_steps"]) for info in self.locals["infos"])
        return self.n_calls < self.calls


@pytest.mark.parametrize("preset", ["hytl", "maple"])
def test_a_callback_that_stops_learning_loses_no_transition(make_env, preset: str) -> None:
    model = make_model(preset, make_env(), seed=0, **{**FAST, "learning_starts": 10})
    model.set_logger(configure(None, []))
    stop = _StopAfter(25)
    model.learn(1_000, callback=stop)
    assert model.num_timesteps == 25
    assert model.replay_buffer.pos == 25  # the step it stopped at is stored too
    assert model.num_low_level_steps == stop.low_level_steps > 25
    assert len(model.ep_info_buffer) == 25  # one-call episodes, the last one included
