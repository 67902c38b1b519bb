"""hytl-sweep: a trial that keeps crashing is reported failed with its last error; the others finish.

One grid on local Ray: ``maple`` trains, ``sac`` gets an env argument the env refuses (valid for
the grid, which does not build envs, but fatal at every start of the training process).
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from typing import Any

import pytest

from hytl_sb3.runs.checkpoints import newest_intact

pytestmark = pytest.mark.ray  # a real Ray: see pyproject.toml's markers

GRID = """
methods = ["maple", "sac"]
tasks = ["HyTL-Lift-v0"]
seeds = [0]

[train]
steps = 200
eval_every = 200
checkpoint_every = 100
eval_episodes = 1
learning_starts = 10
batch_size = 32
buffer_size = 5000
net_arch = [32, 32]

[method.sac]
env_kwargs = { horizon = 0 }
"""
GOOD, BAD = "HyTL-Lift-v0/maple/seed_0", "HyTL-Lift-v0/sac/seed_0"
#: What the env says, the end of the training process's last line (a traceback's or an ``error:``).
REASON = "horizon must be a positive integer, got 0"


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    pytest.importorskip("ray")
    tmp = tmp_path_factory.mktemp("failing")
    (tmp / "grid.toml").write_text(GRID)
    out = tmp / "sweep"
    command = [sys.executable, "-m", "hytl_sb3.cli.sweep", str(tmp / "grid.toml"), "--out", str(out)]
    result = subprocess.run(
        [*command, "--retries", "1", "--num-cpus", "2"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env={key: value for key, value in os.environ.items() if key != "RAY_ADDRESS"},
    )
    return {"out": out, "code": result.returncode, "output": result.stdout + result.stderr}


def test_sweep_exits_1_and_the_good_trial_finishes(sweep: dict[str, Any]) -> None:
    out = sweep["out"]
    assert sweep["code"] == 1, sweep["output"]
    assert (out / GOOD / "final_model.zip").is_file()
    assert newest_intact(out / GOOD)[1]["low_level_steps"] >= 200
    rows = {row["method"]: row for row in csv.DictReader((out / "summary.csv").open())}
    assert (rows["maple"]["runs_finished"], rows["sac"]["runs_finished"]) == ("1", "0")


def test_failed_trial_is_listed_with_its_last_error_after_its_retries(sweep: dict[str, Any]) -> None:
    out = sweep["out"]
    trials = {row["trial"]: row for row in csv.DictReader((out / "trials.csv").open())}
    assert set(trials) == {GOOD, BAD}
    good, bad = trials[GOOD], trials[BAD]
    assert (good["status"], good["error"], good["steps"]) == ("finished", "", "200")
    assert int(good["low_level_steps"]) >= 200
    assert (bad["status"], bad["low_level_steps"]) == ("failed", "")
    assert bad["log"] == "logs/HyTL-Lift-v0__sac__seed_0.log"
    log = (out / bad["log"]).read_text()
    assert log.count("=== hytl-sweep ") == 2  # the first attempt and its one retry
    last_line = log.strip().splitlines()[-1]
    assert last_line.endswith(REASON)
    error = bad["error"]
    assert error.startswith("training exited with status ") and error.endswith(f": {last_line}")

    assert f"| {BAD} | failed | – of 200 | {error} |" in (out / "trials.md").read_text()
    assert f"{BAD} FAILED after 1 retry: {error}" in sweep["output"]  # as it happens
    assert f"{BAD} FAILED: {error} (log: {out / bad['log']})" in sweep["output"]  # and at the end
    assert "1 failed, 1 finished" in sweep["output"]
