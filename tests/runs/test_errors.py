"""Only damage is a one-line error; a bug, ours or a library's, propagates with its traceback."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

import hytl_sb3.runs.__main__ as run_main
import hytl_sb3.runs.envs as run_envs
from hytl_sb3.presets import get_preset
from hytl_sb3.runs import RunError
from hytl_sb3.runs.callbacks import LowLevelStepCounter
from hytl_sb3.runs.evaluation import evaluate, step_count


class _WithoutStepCounts(gymnasium.Wrapper):
    """An env whose ``info`` lacks the low-level step counts of the HyTL envs."""

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        info = {k: v for k, v in info.items() if k not in ("low_level_steps", "episode_low_level_steps")}
        return observation, reward, terminated, truncated, info


class _FirstPrimitive:
    """A stand-in model: ``predict`` always calls the first primitive."""

    def __init__(self, env) -> None:
        self.action = np.zeros(env.action_space.shape, np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return self.action[None], None


def test_an_env_without_low_level_steps_is_an_error_naming_the_key(make_env) -> None:
    env = DummyVecEnv([lambda: _WithoutStepCounts(make_env())])
    with pytest.raises(ValueError, match="no 'low_level_steps'"):
        evaluate(_FirstPrimitive(env), env, episodes=1, seed=0)
    counter = LowLevelStepCounter(budget=100)
    counter.model = SimpleNamespace(num_low_level_steps=0)  # the counter adds the step to the model's count
    counter.locals = {"infos": [{"is_success": False}], "dones": np.array([False])}
    with pytest.raises(ValueError, match="no 'low_level_steps'"):
        counter._on_step()
    counter.locals = {"infos": [{"low_level_steps": 3}], "dones": np.array([True])}
    with pytest.raises(ValueError, match="no 'episode_low_level_steps'"):
        counter._on_step()
    assert step_count({"low_level_steps": np.int64(15)}, "low_level_steps") == 15


def test_the_counter_adds_the_step_in_progress_to_the_models_count_and_stops_at_the_budget() -> None:
    counter = LowLevelStepCounter(budget=100, counters={"low_level_steps": 90, "primitive_calls": 9})
    counter.model = SimpleNamespace(num_low_level_steps=90, logger=configure(None, []))  # stored so far
    counter.locals = {"infos": [{"low_level_steps": 4}], "dones": np.array([False])}
    assert counter._on_step() is True
    assert (counter.low_level_steps, counter.primitive_calls) == (94, 10)
    counter.model.num_low_level_steps = 94  # SB3 stored that step
    counter.locals = {
        "infos": [{"low_level_steps": 6, "episode_low_level_steps": 30}],
        "dones": np.array([True]),
    }
    assert counter._on_step() is False  # 100: the budget is spent
    assert (counter.low_level_steps, counter.episodes, list(counter.recent_lengths)) == (100, 1, [30])


def test_the_counter_logs_each_primitives_share_of_the_recent_calls_and_keeps_them_in_its_state() -> None:
    counter = LowLevelStepCounter(counters={"recent_primitives": ["grasp"] * 999})
    counter.model = SimpleNamespace(num_low_level_steps=0, logger=configure(None, []))
    for primitive in ("atomic", "atomic", "release"):  # the window of 1000 drops the oldest grasps
        counter.locals = {
            "infos": [{"low_level_steps": 1, "primitive": primitive}],
            "dones": np.array([False]),
        }
        counter._on_step()
    assert counter.primitive_shares() == {"grasp": 0.997, "atomic": 0.002, "release": 0.001}
    logged = counter.model.logger.name_to_value
    assert (logged["rollout/calls_grasp"], logged["rollout/calls_release"]) == (0.997, 0.001)
    restored = LowLevelStepCounter(counters=counter.state())
    assert restored.primitive_shares() == counter.primitive_shares()


def test_the_fake_env_reports_the_step_counts_the_counter_reads(make_env) -> None:
    env = DummyVecEnv([make_env])
    result = evaluate(_FirstPrimitive(env), env, episodes=2, seed=0)
    assert [episode.low_level_steps for episode in result.episodes] == [1, 1]  # atomic: one step


def test_an_unknown_env_kwarg_is_refused_by_name_before_any_env_is_built(monkeypatch) -> None:
    monkeypatch.setattr(run_envs, "_make_flat_env", pytest.fail)
    with pytest.raises(RunError, match=r"takes no argument 'not_an_argument'; valid: ltl, reward_phi"):
        run_envs.make_vec_env("HyTL-Lift-v0", get_preset("maple"), env_kwargs={"not_an_argument": 1})


def test_a_run_refuses_an_action_space_env_kwarg_before_any_env_is_built(monkeypatch) -> None:
    monkeypatch.setattr(run_envs, "_make_flat_env", pytest.fail)
    with pytest.raises(RunError, match=r"^--env-kwarg: a run sets action_space itself"):
        run_envs.make_vec_env("HyTL-Lift-v0", get_preset("maple"), env_kwargs={"action_space": "flat"})


def test_a_type_error_while_building_an_env_propagates(monkeypatch) -> None:
    def broken(*args, **kwargs):
        raise TypeError("a bug in a wrapper")

    monkeypatch.setattr(run_envs, "flatten_env", broken)
    with pytest.raises(TypeError, match="a bug in a wrapper"):
        run_envs.make_vec_env("HyTL-Lift-v0", get_preset("maple"), vec_env="dummy")


@pytest.mark.parametrize(
    "content,message",
    [
        (None, "is missing"),
        ("{not json", "is corrupt"),
        ('{"run_dir": "x"}', "needs a run_dir (a path) and options (a table)"),
        ('{"run_dir": "x", "options": {}, "threads": "2"}', "threads must be a positive integer"),
    ],
)
def test_a_missing_or_malformed_spec_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, message: str
) -> None:
    spec = tmp_path / "trial.json"
    if content is not None:
        spec.write_text(content)
    with pytest.raises(SystemExit) as exit_info:
        run_main.main([str(spec)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.startswith("error: ") and err.count("\n") == 1
    assert message in err


def test_a_key_error_inside_a_trial_propagates(tmp_path: Path, monkeypatch) -> None:
    def broken(*args, **kwargs):
        raise KeyError("a bug in training")

    monkeypatch.setattr(run_main, "train_run", broken)
    spec = tmp_path / "trial.json"
    options = {"env": "HyTL-Lift-v0", "algo": "maple", "steps": 10}
    spec.write_text(json.dumps({"run_dir": str(tmp_path / "run"), "options": options}))
    with pytest.raises(KeyError, match="a bug in training"):
        run_main.main([str(spec)])
