"""Every script and example answers bad input as the command-line tools do, and keeps robosuite quiet."""

from __future__ import annotations

import logging
import runpy
import sys
from pathlib import Path

import pytest

from hytl_envs.logs import ROBOSUITE_LOGGER, quiet_robosuite, robosuite_is_quiet

ROOT = Path(__file__).resolve().parents[2]
#: A bad command line for each script and example, and what its one-line error says.
BAD_INPUT = {
    "scripts/scripted_demo.py": (["--tasks", "HyTL-Lfit-v0"], "unknown env id 'HyTL-Lfit-v0'; valid ids: HyTL-Lift-v0"),
    "scripts/ltl_demo.py": (["--trace", "nut_grasped", "nut_reachd"], "nut_reachd is not a proposition of the formula"),
    "scripts/bench_env.py": (["--steps", "0"], "argument --steps: expected a positive integer, got 0"),
    "scripts/bench_ltl.py": (["--conjuncts", "0"], "argument --conjuncts: expected a positive integer, got 0"),
    "scripts/bench_learning.py": (["--algos", "hytll"], "argument --algos: invalid choice: 'hytll'"),
    "scripts/bench_physics.py": (["--task", "Lfit"], "--task 'Lfit' is not a robosuite task; tasks: Door"),
    "scripts/bench_predict.py": (["--calls", "many"], "argument --calls: expected a positive integer, got 'many'"),
    "scripts/bench_train.py": (["--rounds", "-1"], "argument --rounds: expected a positive integer, got -1"),
    "scripts/fingerprint.py": (["--steps", "0"], "argument --steps: expected a positive integer, got 0"),
    "scripts/profile_train.py": (["--env", "Lift"], "unknown env id 'Lift'"),
    "examples/gymnasium_vector_loop.py": (["--env", "HyTL-Lfit-v0"], "unknown env id 'HyTL-Lfit-v0'"),
    "examples/sb3_ppo.py": (["--steps", "0"], "argument --steps: expected a positive integer, got 0"),
    "examples/sb3_contrib_tqc.py": (["--bogus"], "unrecognized arguments: --bogus"),
    "examples/torchrl_rollout.py": (["--env", "HyTL-Lift-Flat-v9"], "unknown env id 'HyTL-Lift-Flat-v9'"),
    "scripts/plot_train_logs.py": (["run", "--labels", "a", "b", "--out", "f.png"], "2 labels for 1 runs"),
    "scripts/q_bias.py": (["no-such-run"], "'no-such-run' is not a run folder of hytl-train"),
    "scripts/probe_grasp_aim.py": (["run", "--rows", "0"], "argument --rows: expected a positive integer, got 0"),
    "scripts/record_minari.py": (["HyTL-Lift-v0", "--episodes", "0"], "argument --episodes: expected a positive integer, got 0"),
}  # fmt: skip


def _run(script: str, argv: list[str], monkeypatch: pytest.MonkeyPatch) -> int | str | None:
    monkeypatch.setattr(sys, "argv", [str(ROOT / script), *argv])
    monkeypatch.syspath_prepend(str((ROOT / script).parent))
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_path(str(ROOT / script), run_name="__main__")
    return exit_info.value.code


def test_every_script_and_example_has_a_bad_input_case() -> None:
    files = {
        str(path.relative_to(ROOT))
        for folder in ("scripts", "examples")
        for path in (ROOT / folder).glob("*.py")
    }
    assert files == set(BAD_INPUT)


@pytest.mark.parametrize("script", sorted(BAD_INPUT))
def test_bad_input_is_one_line_and_exit_status_2(
    script: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    argv, message = BAD_INPUT[script]
    assert _run(script, argv, monkeypatch) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("error: ") and captured.err.count("\n") == 1, captured.err
    assert message in captured.err and "Traceback" not in captured.err + captured.out


def test_a_malformed_formula_shows_the_caret(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    assert _run("scripts/ltl_demo.py", ["--formula", "F(a & b"], monkeypatch) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["error: argument --formula: the '(' at position 1 is never closed: expected ')' before "
                     "the end of the formula", "  F(a & b", "   ^"]  # fmt: skip


def test_scripts_keep_robosuite_quiet_unless_verbose(monkeypatch: pytest.MonkeyPatch, capfd) -> None:
    """The vector-loop example builds a real env: robosuite's INFO line never reaches its handler."""
    script = str(ROOT / "examples" / "gymnasium_vector_loop.py")
    try:
        quiet_robosuite(verbose=True)  # as in a fresh process: nothing filtered yet
        monkeypatch.setattr(sys, "argv", [script, "--envs", "1", "--calls", "1"])
        runpy.run_path(script, run_name="__main__")
        output = "".join(capfd.readouterr())
        assert "low_level_steps" in output  # the example ran, and built its env
        assert "[robosuite" not in output and "Logging error" not in output, output
        assert robosuite_is_quiet()
        monkeypatch.setattr(sys, "argv", [script, "--envs", "1", "--calls", "1", "--verbose"])
        monkeypatch.setattr(logging.getLogger(ROBOSUITE_LOGGER), "handlers", [])  # no stale stream
        runpy.run_path(script, run_name="__main__")
        assert not robosuite_is_quiet()  # --verbose lets them through
    finally:
        quiet_robosuite(verbose=False)


PAPER_METHODS = {"sac", "maple", "maple-way", "maple-ltl2action", "traps-tf-ltl", "hytl"}
#: The sweep files in scripts/ and the grid each one's comment and the docs promise: methods,
#: seeds, the low-level step budget per task and the profile.
SWEEP_FILES = {
    "scripts/lift_comparison.toml": (PAPER_METHODS, (0, 1, 2), {"HyTL-Lift-v0": 100_000}, "cpu"),
    "scripts/lift_main_job.toml": ({"hytl"}, (0, 1, 2, 3, 4), {"HyTL-Lift-v0": 100_000}, "cpu"),
    "scripts/lift_main_job_waypoint_parameters.toml": (
        {"hytl"},
        (0, 1, 2, 3, 4),
        {"HyTL-Lift-v0": 100_000},
        "cpu",
    ),
    "scripts/lift_main_job_time_limits.toml": ({"hytl"}, (0, 1, 2, 3, 4), {"HyTL-Lift-v0": 100_000}, "cpu"),
    "scripts/stack.toml": ({"hytl", "maple"}, (0, 1), {"HyTL-Stack-v0": 300_000}, "cpu"),
    "scripts/stack_450k.toml": ({"hytl", "maple"}, (0, 1), {"HyTL-Stack-v0": 450_000}, "cpu"),
    "scripts/stack_450k_waypoint_parameters.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 450_000}, "cpu"),
    "scripts/stack_time_limits.toml": ({"hytl"}, (0,), {"HyTL-Stack-v0": 200_000}, "cpu"),
    "scripts/stack_450k_time_limits.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 450_000}, "cpu"),
    "scripts/stack_450k_maple_time_limits.toml": ({"maple"}, (0, 1), {"HyTL-Stack-v0": 450_000}, "cpu"),
    "scripts/stack_discrete_entropy.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 450_000}, "cpu"),
    "scripts/stack_discrete_entropy_maple.toml": ({"maple"}, (0, 1), {"HyTL-Stack-v0": 450_000}, "cpu"),
    "scripts/stack_bonus_once.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 300_000}, "cpu"),
    "scripts/stack_demos.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 300_000}, "cpu"),
    "scripts/stack_demos_critics4.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 300_000}, "cpu"),
    "scripts/stack_demos_bc.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 300_000}, "cpu"),
    "scripts/stack_demos_bc_critics4.toml": ({"hytl"}, (0, 1), {"HyTL-Stack-v0": 300_000}, "cpu"),
    "scripts/reproduce_paper.toml": (
        PAPER_METHODS,
        tuple(range(6)),
        {
            "HyTL-Stack-v0": 3_000_000,
            "HyTL-NutAssembly-v0": 6_000_000,
            "HyTL-Cleanup-v0": 9_000_000,
            "HyTL-PegInsertion-v0": 9_000_000,
        },
        None,  # the paper's settings: no profile
    ),
}


@pytest.mark.parametrize("name", sorted(SWEEP_FILES))
def test_sweep_files_expand_to_their_grids(name: str) -> None:
    from hytl_sb3.sweep.grid import expand, load_sweep_config

    methods, seeds, steps, profile = SWEEP_FILES[name]
    trials = expand(load_sweep_config(ROOT / name))
    assert len(trials) == len(methods) * len(seeds) * len(steps)
    assert {trial.method for trial in trials} == methods
    assert sorted({trial.seed for trial in trials}) == list(seeds)
    assert {trial.task: trial.options["steps"] for trial in trials} == steps
    assert {trial.options.get("profile") for trial in trials} == {profile}


def test_the_waypoint_runs_differ_from_their_baseline_by_their_option_only() -> None:
    from hytl_sb3.runs.options import RunOptions
    from hytl_sb3.sweep.grid import expand, load_sweep_config

    def hytl_options(name: str) -> dict[int, dict]:
        trials = expand(load_sweep_config(ROOT / name))
        return {trial.seed: trial.options for trial in trials if trial.method == "hytl"}

    # Stack's baseline pins the waypoint in the parameter head, as the profile had it then.
    base = hytl_options("scripts/stack_450k.toml")
    assert {options["waypoint_in_parameters"] for options in base.values()} == {True}
    assert hytl_options("scripts/stack_450k_waypoint_parameters.toml") == {
        seed: {**options, "waypoint_in_parameters": False} for seed, options in base.items()
    }
    # On Lift the option's runs are the main job under the profile as it is now.
    main_job = hytl_options("scripts/lift_main_job.toml")
    assert "waypoint_in_parameters" not in next(iter(main_job.values()))
    option = hytl_options("scripts/lift_main_job_waypoint_parameters.toml")
    assert option == {
        seed: {**options, "waypoint_in_parameters": False} for seed, options in main_job.items()
    }
    for seed, options in main_job.items():
        presets = []
        for values in (options, option[seed]):
            run = {name: value for name, value in values.items() if name in RunOptions.names()}
            fields = {name: value for name, value in values.items() if name not in RunOptions.names()}
            run_options = RunOptions.from_mapping(
                {"env": "HyTL-Lift-v0", "algo": "hytl", "seed": seed, **run}
            )
            presets.append(run_options.preset(fields))
        assert presets[0] == presets[1]
        assert presets[0].hyperparameters["waypoint_in_parameters"] is False


def test_the_time_limit_runs_differ_from_the_option_by_their_two_settings_and_budget_only() -> None:
    from hytl_sb3.sweep.grid import expand, load_sweep_config

    def options(name: str) -> dict[int, dict]:
        return {trial.seed: trial.options for trial in expand(load_sweep_config(ROOT / name))}

    option = options("scripts/stack_450k_waypoint_parameters.toml")
    time_limits = {"bootstrap_time_limits": False, "env_kwargs": {"time_feature": True}}
    assert options("scripts/stack_time_limits.toml") == {0: {**option[0], "steps": 200_000, **time_limits}}
    assert options("scripts/stack_450k_time_limits.toml") == {
        seed: {**seed_options, **time_limits} for seed, seed_options in option.items()
    }
    maple = {
        trial.seed: trial.options
        for trial in expand(load_sweep_config(ROOT / "scripts/stack_450k.toml"))
        if trial.method == "maple"
    }
    pinned = {"waypoint_in_parameters": True}  # the hytl runs' architecture then, no-op for maple
    assert options("scripts/stack_450k_maple_time_limits.toml") == {
        seed: {**{k: v for k, v in seed_options.items() if k not in pinned}, **time_limits}
        for seed, seed_options in maple.items()
    }
    lift_option = options("scripts/lift_main_job_waypoint_parameters.toml")
    assert options("scripts/lift_main_job_time_limits.toml") == {
        seed: {**seed_options, **time_limits} for seed, seed_options in lift_option.items()
    }


def test_the_lift_main_job_sweep_is_the_readme_command_over_five_seeds() -> None:
    """The sweep's trials are the README's main job (``--eval-every 10000 --eval-episodes 20``,
    the cpu profile, hytl on Lift) at the 100k budget its target is measured at."""
    from hytl_sb3.sweep.grid import expand, load_sweep_config

    for trial in expand(load_sweep_config(ROOT / "scripts/lift_main_job.toml")):
        assert trial.options["eval_every"] == 10_000 and trial.options["eval_episodes"] == 20
        assert "waypoint_guidance" not in trial.options and "entropy_switch_steps" not in trial.options


def test_the_stack_screens_differ_from_the_stack_sweep_by_their_options_only() -> None:
    from hytl_sb3.sweep.grid import expand, load_sweep_config

    screen = {
        trial.seed: trial.options
        for trial in expand(load_sweep_config(ROOT / "scripts/stack_bonus_once.toml"))
    }
    sweep = {
        trial.seed: trial.options
        for trial in expand(load_sweep_config(ROOT / "scripts/stack.toml"))
        if trial.method == "hytl"
    }
    assert screen == {seed: {**options, "waypoint_bonus_once": True} for seed, options in sweep.items()}
    demos = {
        trial.seed: trial.options for trial in expand(load_sweep_config(ROOT / "scripts/stack_demos.toml"))
    }
    assert demos == {
        seed: {**options, "demos": 20, "prior_batch_fraction": 0.5} for seed, options in screen.items()
    }
    critics = {
        trial.seed: trial.options
        for trial in expand(load_sweep_config(ROOT / "scripts/stack_demos_critics4.toml"))
    }
    assert critics == {seed: {**options, "n_critics": 4} for seed, options in demos.items()}
    cloning = {
        trial.seed: trial.options for trial in expand(load_sweep_config(ROOT / "scripts/stack_demos_bc.toml"))
    }
    assert cloning == {seed: {**options, "bc_weight": 1.0} for seed, options in demos.items()}
    both = {
        trial.seed: trial.options
        for trial in expand(load_sweep_config(ROOT / "scripts/stack_demos_bc_critics4.toml"))
    }
    assert both == {seed: {**options, "n_critics": 4} for seed, options in cloning.items()}


def test_every_sweep_file_in_scripts_is_checked() -> None:
    assert {f"scripts/{path.name}" for path in (ROOT / "scripts").glob("*.toml")} == set(SWEEP_FILES)


def test_the_earlier_stack_runs_pin_the_guidance_they_ran_with_and_the_450k_sweep_takes_the_profile() -> None:
    from hytl_sb3.runs.options import RunOptions
    from hytl_sb3.sweep.grid import expand, load_sweep_config

    for trial in expand(load_sweep_config(ROOT / "scripts/stack.toml")):
        assert trial.options["waypoint_guidance"] == "released"
        assert trial.options["entropy_switch_steps"] == 8_000
    for name in ("lift_comparison", "stack", "stack_450k", "stack_bonus_once", "stack_demos"):
        for trial in expand(load_sweep_config(ROOT / f"scripts/{name}.toml")):
            assert trial.options["waypoint_in_parameters"] is True, name  # the profile's then
    for trial in expand(load_sweep_config(ROOT / "scripts/stack_450k.toml")):
        assert "waypoint_guidance" not in trial.options and "entropy_switch_steps" not in trial.options
        preset = RunOptions(env=trial.task, algo=trial.method, profile="cpu").preset()
        assert preset.hyperparameters["waypoint_guidance"] == "none"
        assert preset.hyperparameters["entropy_switch_steps"] > 8_000  # Stack's own switch
