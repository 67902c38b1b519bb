"""hytl-sweep: grid validation, and a 2 methods × 1 task × 2 seeds grid with tiny budgets on local Ray.

The Ray tests (marked ``ray``, out of the default suite) are one story on one sweep folder
(Ray start-up and the runs are the cost): Ctrl-C mid-sweep, then the same command resumes it with one trial crashing once, then the
same command again does no work.
"""

from __future__ import annotations

import csv
import glob
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hytl_sb3.cli import plot
from hytl_sb3.runs import RunError
from hytl_sb3.runs.checkpoints import newest_intact
from hytl_sb3.sweep.grid import expand, load_sweep_config, select
from hytl_sb3.sweep.trial import FAIL_ONCE_VARIABLE

#: tests/cli's tiny options, as a sweep table: small networks and budgets (the plumbing, not learning).
TINY_GRID = """
methods = ["maple", "hytl"]
tasks = ["HyTL-Lift-v0"]
seeds = 2

[train]
steps = 200
eval_every = 100
checkpoint_every = 50
eval_episodes = 1
learning_starts = 10
batch_size = 32
buffer_size = 5000
net_arch = [32, 32]
transformer_kwargs = { d_model = 16, n_heads = 2, n_layers = 1, dim_feedforward = 32 }
"""
TRIALS = [f"HyTL-Lift-v0/{method}/seed_{seed}" for method in ("maple", "hytl") for seed in (0, 1)]


def _write(tmp_path: Path, text: str, name: str = "grid.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_grid_merges_tables_and_scales_budgets(tmp_path: Path) -> None:
    grid = _write(
        tmp_path,
        """
methods = ["sac", "hytl"]
tasks = ["HyTL-Stack-v0", "HyTL-PegInsertion-v0"]
seeds = [3, 4]
[train]
steps = 2_000_000
eval_every = 30_000
n_envs = 2
learning_starts = 3000
[task."HyTL-PegInsertion-v0"]
steps = 5_000_000
n_waypoints = 4
[method.sac]
n_envs = 1
""",
    )
    trials = {trial.name: trial for trial in expand(load_sweep_config(grid))}
    assert len(trials) == 2 * 2 * 2
    peg_hytl = trials["HyTL-PegInsertion-v0/hytl/seed_4"]
    assert peg_hytl.steps == 5_000_000 and peg_hytl.options["n_waypoints"] == 4 and peg_hytl.cpus == 2
    assert trials["HyTL-Stack-v0/sac/seed_3"].cpus == 1  # [method.*] wins; CPUs follow n_envs
    assert peg_hytl.run_folder(tmp_path).path == tmp_path / "HyTL-PegInsertion-v0" / "hytl" / "seed_4"

    scaled = {trial.name: trial for trial in expand(load_sweep_config(grid), budget_fraction=0.01)}
    stack = scaled["HyTL-Stack-v0/hytl/seed_3"].options
    assert (stack["steps"], stack["learning_starts"]) == (20_000, 30)
    assert stack["eval_every"] == 2_000  # 30_000 · 1 % = 300, but at most ten evaluations per run
    assert stack["n_envs"] == 2  # not a step count
    assert stack["entropy_switch_steps"] == 2_000  # the paper profile's 200k, scaled
    cpu_grid = _write(
        tmp_path,
        'methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1\n[train]\nsteps = 100_000\nprofile = "cpu"\n',
    )
    (cpu,) = expand(load_sweep_config(cpu_grid), budget_fraction=0.1)
    assert (cpu.options["learning_starts"], cpu.options["entropy_switch_steps"]) == (50, 800)  # the profile's


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        (
            'methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseed = 1',
            "unknown key(s) seed; valid keys: methods",
        ),
        ('methods = ["dqn"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1', "valid presets: sac, maple"),
        ('methods = ["hytl"]\ntasks = ["HyTL-Nope-v0"]\nseeds = 1', "valid ids: HyTL-Lift-v0"),
        (
            'methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1\n[train]\nsteps = 9\nlearnin_rate = 1',
            "unknown key(s) learnin_rate; valid keys: batch_size",
        ),
        (
            'methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1\n[train]\nsteps = 9\nbatch_size = "big"',
            "expected an integer",
        ),
        (
            'methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1\n[train]\nsteps = 9\nseed = 3',
            "come(s) from",
        ),
        ('methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1', "has no steps"),
        (
            'methods = ["hytl"]\ntasks = ["HyTL-Lift-v0"]\nseeds = 1\n[train]\nsteps = 9\n[method.maple]\ntau = 0.1',
            "names no method of the grid",
        ),
    ],
)
def test_bad_sweep_files_fail_naming_the_problem(tmp_path: Path, text: str, fragment: str) -> None:
    with pytest.raises(RunError) as error:
        expand(load_sweep_config(_write(tmp_path, text)))
    assert fragment in str(error.value)


def test_select_keeps_the_named_part_of_the_grid(tmp_path: Path) -> None:
    trials = expand(load_sweep_config(_write(tmp_path, TINY_GRID)))
    assert [trial.name for trial in select(trials)] == TRIALS
    assert [trial.name for trial in select(trials, methods="hytl", seeds="1")] == ["HyTL-Lift-v0/hytl/seed_1"]
    assert [trial.name for trial in select(trials, seeds=" 1, 0 ")] == TRIALS  # grid order
    assert [trial.name for trial in select(trials, tasks="HyTL-Lift-v0", methods="maple")] == TRIALS[:2]


@pytest.mark.parametrize(
    ("selection", "fragment"),
    [
        ({"methods": "hytl,sac"}, "--methods: sac not in the grid; it has maple, hytl"),
        ({"tasks": "HyTL-Stack-v0"}, "--tasks: HyTL-Stack-v0 not in the grid; it has HyTL-Lift-v0"),
        ({"seeds": "1,5"}, "--seeds: 5 not in the grid; it has 0, 1"),
        ({"seeds": "one"}, "--seeds takes integers, got one"),
        ({"methods": " , "}, "--methods names nothing"),
    ],
)
def test_a_selection_outside_the_grid_fails_listing_the_grid(
    tmp_path: Path, selection: dict[str, str], fragment: str
) -> None:
    trials = expand(load_sweep_config(_write(tmp_path, TINY_GRID)))
    with pytest.raises(RunError) as error:
        select(trials, **selection)
    assert fragment in str(error.value)


class _FakeRay:
    """Enough of Ray for ``run_sweep`` to start and stop it without a cluster."""

    def __init__(self) -> None:
        self.initialized = False
        self.init_kwargs: dict[str, Any] = {}

    def init(self, **kwargs: Any) -> None:
        self.initialized, self.init_kwargs = True, kwargs

    def is_initialized(self) -> bool:
        return self.initialized

    def shutdown(self) -> None:
        self.initialized = False


def test_sweep_runs_only_the_selected_trials_and_tables_the_whole_grid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from hytl_sb3.cli import sweep
    from hytl_sb3.sweep import runner

    submitted: list[str] = []

    def fake_run_on_ray(ray, specs, settings, resources, statuses, errors) -> None:
        for spec in specs:
            submitted.append(spec["name"])
            statuses[spec["name"]] = "finished"

    monkeypatch.setattr(runner, "import_ray", _FakeRay)
    monkeypatch.setattr(runner, "run_on_ray", fake_run_on_ray)
    out = tmp_path / "sweep"
    sweep.main([str(_write(tmp_path, TINY_GRID)), "--out", str(out), "--methods", "hytl", "--seeds", "1"])
    assert submitted == ["HyTL-Lift-v0/hytl/seed_1"]
    output = capsys.readouterr().out
    assert "4 trials; 0 skipped (finished), 3 not selected, 1 to run" in output
    assert f"figure: hytl-plot {out}/* --out {out / 'figure.png'}\n" in output  # into the sweep folder
    with (out / "trials.csv").open() as handle:
        statuses = {row["trial"]: row["status"] for row in csv.DictReader(handle)}
    assert statuses == {
        name: "finished" if name.endswith("hytl/seed_1") else "not selected" for name in TRIALS
    }


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        # "local", not Ray's default (None): that joins the cluster `ray start` left or RAY_ADDRESS names
        ([], {"address": "local", "num_cpus": 3}),
        (["--address", "auto"], {"address": "auto"}),
    ],
)
def test_without_address_the_sweep_starts_its_own_ray_even_beside_a_cluster(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv: list[str], expected: dict[str, Any]
) -> None:
    from hytl_sb3.cli import sweep
    from hytl_sb3.sweep import runner

    fake = _FakeRay()
    monkeypatch.setattr(runner, "import_ray", lambda: fake)
    monkeypatch.setattr(runner, "run_on_ray", lambda ray, specs, settings, *rest: None)
    monkeypatch.setenv("RAY_ADDRESS", "192.0.2.1:6379")  # a cluster Ray would join by default
    grid = _write(tmp_path, TINY_GRID)
    num_cpus = [] if argv else ["--num-cpus", "3"]
    sweep.main([str(grid), "--out", str(tmp_path / "sweep"), *num_cpus, *argv])
    assert fake.init_kwargs == {**expected, "include_dashboard": False}  # a joined cluster is not sized


def test_a_bad_selection_is_a_usage_error_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hytl_sb3.cli import sweep

    out = tmp_path / "sweep"
    with pytest.raises(SystemExit) as exit_info:
        sweep.main([str(_write(tmp_path, TINY_GRID)), "--out", str(out), "--methods", "dqn"])
    assert exit_info.value.code == 2
    assert "--methods: dqn not in the grid; it has maple, hytl" in capsys.readouterr().err
    assert not out.exists()


def test_without_ray_it_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib.util

    from hytl_sb3.cli import sweep

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *rest: None if name == "ray" else real_find_spec(name, *rest),
    )
    with pytest.raises(SystemExit) as exit_info:
        sweep.main([str(_write(tmp_path, TINY_GRID)), "--out", str(tmp_path / "sweep")])
    assert exit_info.value.code == 2
    assert 'pip install "hytl[sweep]"' in capsys.readouterr().err


def test_console_script_is_installed() -> None:
    result = subprocess.run(["hytl-sweep", "--help"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and "--budget-fraction" in result.stdout


def _sweep(grid: Path, out: Path, **env: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "hytl_sb3.cli.sweep", str(grid), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # its own process group, which Ctrl-C is sent to as a terminal would
        env={**os.environ, **env},
    )


@pytest.fixture(scope="module")
def story(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    pytest.importorskip("ray")
    tmp = tmp_path_factory.mktemp("sweep")
    grid, out = _write(tmp, TINY_GRID), tmp / "sweep"
    record: dict[str, Any] = {"out": out}

    # 1. SIGTERM to the sweep's own process alone (what a scheduler or `kill` sends; Ctrl-C
    # raises the same KeyboardInterrupt in it) once some trial has written a checkpoint.
    process = _sweep(grid, out)
    try:
        deadline = time.time() + 180
        while not glob.glob(str(out / "*" / "*" / "seed_*" / "checkpoints" / "latest.json")):
            assert process.poll() is None, process.communicate()[0]
            assert time.time() < deadline, "no checkpoint within 180 s"
            time.sleep(0.2)
        process.send_signal(signal.SIGTERM)
        record["interrupted_output"], _ = process.communicate(timeout=180)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    record["interrupted_code"] = process.returncode
    record["after_interrupt"] = {
        name: newest_intact(out / name)[1]["low_level_steps"]
        for name in TRIALS
        if (out / name / "checkpoints" / "latest.json").exists()
    }

    # 2. The same command resumes; one trial that has not finished crashes once after a checkpoint.
    # The trial with the most work left (not started: -1), so that it writes a checkpoint to crash
    # after: one interrupted right at its budget would only write its final model.
    record["crashed"] = min(TRIALS, key=lambda name: record["after_interrupt"].get(name, -1))
    process = _sweep(grid, out, **{FAIL_ONCE_VARIABLE: record["crashed"]})
    record["resumed_output"], _ = process.communicate(timeout=400)
    record["resumed_code"] = process.returncode

    # 3. The same command again: nothing to do.
    started = time.perf_counter()
    process = _sweep(grid, out)
    record["rerun_output"], _ = process.communicate(timeout=120)
    record["rerun_code"], record["rerun_seconds"] = process.returncode, time.perf_counter() - started
    return record


@pytest.mark.ray
def test_sigterm_stops_every_running_trial_with_a_checkpoint(story: dict[str, Any]) -> None:
    out = story["out"]
    assert story["interrupted_code"] == 128 + signal.SIGTERM, story["interrupted_output"]
    assert "run the same command again to resume" in story["interrupted_output"]
    assert story["after_interrupt"], "no trial kept a checkpoint"
    for name, steps in story["after_interrupt"].items():
        if not (out / name / "final_model.zip").exists() or steps < 200:
            log = (out / "logs" / f"{name.replace('/', '__')}.log").read_text()
            assert "SIGTERM received, checkpointing" in log


@pytest.mark.ray
def test_same_command_resumes_and_finishes_the_grid(story: dict[str, Any]) -> None:
    out = story["out"]
    assert story["resumed_code"] == 0, story["resumed_output"]
    for name in TRIALS:
        assert (out / name / "final_model.zip").is_file()
        assert newest_intact(out / name)[1]["low_level_steps"] >= 200
    for name, steps in story["after_interrupt"].items():
        if steps < 200:  # interrupted mid-run: continued from its checkpoint, not restarted
            resumed = json.loads((out / name / "config.json").read_text())["resumed"]
            assert resumed[0]["from_low_level_steps"] == steps

    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert {(row["method"], row["runs_finished"], row["runs"]) for row in rows} == {
        ("hytl", "2", "2"),
        ("maple", "2", "2"),
    }
    for row in rows:
        assert float(row["final_std"]) >= 0 and 0 <= float(row["success_mean"]) <= 1
        assert row["steps_to_90pct"] == "" or int(row["steps_to_90pct"]) > 0  # blank: never rose
        assert 0 <= int(row["compositionality_seeds"]) <= 2 and "compositionality" in row
    assert "| HyTL-Lift-v0 | hytl | 2/2 |" in (out / "summary.md").read_text()
    assert json.loads((out / "sweep.json").read_text())["grid"]["methods"] == ["maple", "hytl"]


@pytest.mark.ray
def test_injected_crash_is_retried_from_its_checkpoint(story: dict[str, Any]) -> None:
    out, crashed = story["out"], story["crashed"]
    log = (out / "logs" / f"{crashed.replace('/', '__')}.log").read_text()
    attempts = log.split("=== hytl-sweep: injected crash (SIGKILL)")
    assert len(attempts) == 2 and "(resumable): " in attempts[1]
    resumed = json.loads((out / crashed / "config.json").read_text())["resumed"]
    assert resumed and resumed[0]["from_low_level_steps"] > 0  # continued from its checkpoint
    assert f"{crashed} finished" in story["resumed_output"]
    assert (out / crashed / "final_model.zip").is_file()


@pytest.mark.ray
def test_finished_sweep_does_no_work(story: dict[str, Any]) -> None:
    assert story["rerun_code"] == 0, story["rerun_output"]
    assert "4 skipped (finished), 0 to run" in story["rerun_output"]
    assert "Ray instance" not in story["rerun_output"]  # Ray is not even started
    assert story["rerun_seconds"] < 30


@pytest.mark.ray
def test_hytl_plot_draws_the_sweep(story: dict[str, Any], tmp_path: Path) -> None:
    entries = sorted(glob.glob(str(story["out"] / "*")))  # hytl-plot SWEEP_DIR/*
    rows = plot.run([*entries, "--out", str(tmp_path / "figure.png")])
    assert {(row["method"], row["runs"]) for row in rows} == {("hytl", 2), ("maple", 2)}
