"""RunOptions (the one definition of every run option) and RunFolder (the one map of a run folder)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from hytl_sb3.cli.train import build_parser
from hytl_sb3.runs import RunError, RunFolder, RunOptions, find_runs
from hytl_sb3.runs.options import preset_from_json, preset_to_json
from hytl_sb3.sweep.grid import GRID_OPTIONS, TRIAL_OPTION_TYPES


def test_every_option_has_one_flag_and_one_sweep_type() -> None:
    flags = {action.dest for action in build_parser()._actions}
    for name in RunOptions.names():
        assert name in flags or name == "env_kwargs", name  # env_kwargs is the repeatable --env-kwarg
        assert (name in TRIAL_OPTION_TYPES) != (name in GRID_OPTIONS), name
    assert "--env-kwarg" in build_parser().format_help()


def test_resolved_fills_the_intervals_and_refuses_bad_counts() -> None:
    options = RunOptions(env="HyTL-Lift-v0", algo="hytl", steps=5000).resolved()
    assert (options.eval_every, options.checkpoint_every, options.eval_episodes) == (500, 500, 5)
    assert RunOptions(env="HyTL-Lift-v0", algo="hytl", steps=5, eval_every=3).resolved().eval_every == 3
    with pytest.raises(RunError, match="--steps is required"):
        RunOptions(env="HyTL-Lift-v0", algo="hytl").resolved()
    with pytest.raises(RunError, match="--keep-checkpoints must be positive, got -1"):
        RunOptions(env="HyTL-Lift-v0", algo="hytl", steps=10, keep_checkpoints=-1).resolved()
    with pytest.raises(RunError, match=r"unknown env id 'this:HyTL-Lift-v0'; valid ids: HyTL-Lift-v0"):
        RunOptions(env="this:HyTL-Lift-v0", algo="hytl", steps=10).resolved()
    with pytest.raises(RunError, match=r"unknown --algo 'hytel'; valid presets: sac, maple"):
        RunOptions(env="HyTL-Lift-v0", algo="hytel", steps=10).resolved()


def test_from_mapping_checks_keys_and_types() -> None:
    options = RunOptions.from_mapping({"env": "HyTL-Lift-v0", "steps": "1_000", "vec_env": "dummy"})
    assert (options.steps, options.vec_env) == (1000, "dummy")
    with pytest.raises(RunError, match=r"run.toml: unknown option\(s\) \['stepz'\].*valid options:.*steps"):
        RunOptions.from_mapping({"stepz": 10}, where="run.toml")
    with pytest.raises(RunError, match="n_envs: expected an integer"):
        RunOptions.from_mapping({"n_envs": "two"})
    with pytest.raises(RunError, match="vec_env"):
        RunOptions.from_mapping({"vec_env": "threads"})


def test_preset_applies_profile_overrides_and_the_run_seed() -> None:
    options = RunOptions(env="HyTL-Lift-v0", algo="maple", profile="cpu", steps=10, seed=3)
    preset = options.preset({"batch_size": "64"})
    learner = preset.hyperparameters
    assert (preset.name, learner["seed"], learner["batch_size"], learner["learning_rate"]) == (
        "maple",
        3,
        64,
        3e-4,
    )
    with pytest.raises(RunError, match="set by the run itself"):
        options.preset({"seed": 1})
    with pytest.raises(RunError, match="batch_sise"):
        options.preset({"batch_sise": 64})


def test_run_folder_names_every_file(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "run")
    assert run.config_file == tmp_path / "run" / "config.json"
    assert run.checkpoint(1200).weights == tmp_path / "run" / "checkpoints" / "step_000001200" / "weights.pth"
    assert run.staging_checkpoint(1200).path.name == ".step_000001200.partial"
    assert run.next_session() == (0, tmp_path / "run" / "logs" / "session_0")
    for number in (0, 1, 10, 2):
        (run.logs_dir / f"session_{number}").mkdir(parents=True)
    assert [path.name for path in run.session_dirs()] == ["session_0", "session_1", "session_2", "session_10"]
    assert run.next_session()[0] == 4
    assert run.checkpoints() == [] and run.latest_name() is None


def test_read_config_errors_are_one_line(tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    with pytest.raises(RunError, match="is not a run folder of hytl-train"):
        run.read_config()
    run.config_file.write_bytes(b"\x89PNG\x00\xff")
    with pytest.raises(RunError, match=r"config\.json is corrupt"):
        run.read_config()
    run.config_file.write_text("[1, 2]")
    with pytest.raises(RunError, match="no table of options"):
        run.read_config()


def test_evaluations_append_read_and_truncate(tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    assert run.read_evaluations() == {}
    for steps in (100, 200, 300):
        run.append_evaluation(
            {"low_level_steps": steps, "success_rate": steps / 300}, ("low_level_steps", "success_rate")
        )
    assert run.read_evaluations()["low_level_steps"].tolist() == [100, 200, 300]
    run.truncate_evaluations(200)
    assert run.read_evaluations()["success_rate"].tolist() == pytest.approx([1 / 3, 2 / 3])


def test_find_runs_searches_below_the_paths(tmp_path: Path) -> None:
    for name in ("sweep/Lift/hytl/seed_0", "sweep/Lift/hytl/seed_1", "single"):
        (tmp_path / name).mkdir(parents=True)
        (tmp_path / name / "config.json").write_text("{}")
    (tmp_path / "sweep" / "summary.csv").write_text("")
    found = find_runs([tmp_path / "single", tmp_path / "sweep", tmp_path / "single"])
    assert [run.path.relative_to(tmp_path).as_posix() for run in found] == [
        "single",
        "sweep/Lift/hytl/seed_0",
        "sweep/Lift/hytl/seed_1",
    ]


def test_run_options_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        RunOptions().steps = 3  # type: ignore[misc]


def test_recorded_presets_read_back_exactly() -> None:
    options = RunOptions(env="HyTL-Lift-v0", algo="hytl", profile="cpu", steps=10, seed=3)
    preset = options.preset({"discrete_entropy_scales": "0.97,0.5", "target_update_interval": "2"})
    recorded = json.loads(json.dumps(preset_to_json(preset)))
    assert recorded["batch_size"] == 256 and recorded["target_update_interval"] == 2
    assert preset_from_json(recorded) == preset
    # Version 1 records held MAPLE's scales where the run used the task's own: read as the default.
    legacy = preset_from_json(recorded, version=1)
    assert "discrete_entropy_scales" not in legacy.hyperparameters
    with pytest.raises(RunError, match=r"recorded preset.*bogus"):
        preset_from_json({**recorded, "bogus": 1})
    with pytest.raises(RunError, match="batch_size: expected an integer"):
        preset_from_json({**recorded, "batch_size": "many"})


def test_a_run_gets_the_env_arguments_its_preset_needs_unless_it_set_them(capsys) -> None:
    from hytl_sb3.runs.train import _with_required_env_kwargs

    stack = RunOptions(env="HyTL-Stack-v0", algo="hytl", profile="cpu", steps=10)
    effective = _with_required_env_kwargs(stack, stack.preset())
    assert effective.env_kwargs == {"time_feature": True}  # what config.json then records
    assert "time_feature=True" in capsys.readouterr().out
    chosen = dataclasses.replace(stack, env_kwargs={"time_feature": False, "horizon": 50})
    assert _with_required_env_kwargs(chosen, chosen.preset()).env_kwargs == chosen.env_kwargs
    lift = RunOptions(env="HyTL-Lift-v0", algo="hytl", profile="cpu", steps=10)
    assert _with_required_env_kwargs(lift, lift.preset()) == lift
    bootstrapping = stack.preset({"bootstrap_time_limits": True})
    assert _with_required_env_kwargs(stack, bootstrapping).env_kwargs == {}
