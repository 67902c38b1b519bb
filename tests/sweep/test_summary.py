"""The sweep summary's table from run folders (no training: the trials are marked finished)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from hytl_sb3.analysis.summaries import format_compositionality
from hytl_sb3.sweep import summary
from hytl_sb3.sweep.grid import Trial

FIELDS = ("low_level_steps", "primitive_calls", "success_rate", "mean_step_reward", "compositionality")


def _run(sweep_dir: Path, trial: Trial, rewards: list[float], sketches: list[list[str]] | None) -> None:
    run = trial.run_folder(sweep_dir)
    run.path.mkdir(parents=True)
    run.config_file.write_text(json.dumps({"env_id": trial.task, "algo": trial.method, "seed": trial.seed}))
    for index, reward in enumerate(rewards, start=1):
        row = {"low_level_steps": 100 * index + trial.seed, "primitive_calls": 10 * index}
        run.append_evaluation(
            {**row, "success_rate": 0.5, "mean_step_reward": reward, "compositionality": 1}, FIELDS
        )
    if sketches is not None:
        run.write_evaluation_sketches(100 * len(rewards) + trial.seed, sketches)


def test_compositionality_across_seeds_uses_each_seeds_first_successful_final_sketch(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(summary, "trial_state", lambda *_: "finished")
    trials = [Trial("HyTL-Lift-v0", "hytl", seed, {"steps": 300}, 1, 0) for seed in range(4)]
    _run(tmp_path, trials[0], [0.0, 0.5, 1.0], [["reach", "grasp", "reach"], ["atomic"]])
    _run(tmp_path, trials[1], [0.0, 0.5, 1.0], [["reach", "push", "reach"]])
    _run(tmp_path, trials[2], [0.0, 0.5, 1.0], [])  # its final evaluation had no success
    _run(tmp_path, trials[3], [1.0, 1.0, 1.0], None)  # a run without the record; a flat curve
    (row,) = summary.summarise_sweep(trials, tmp_path, window=1)
    assert row["compositionality"] == pytest.approx(2 / 3) and row["compositionality_seeds"] == 2
    assert row["steps_to_90pct"] == 300  # an evaluation step of seed 0, the seed that ends first
    assert row["success_mean"] == 0.5
    # every evaluation is at 0.5: each seed reaches it at its first evaluation (100 + seed), none 0.9
    assert (row["seeds_to_success_50"], row["steps_to_success_50"], row["seeds_to_success_90"]) == (4, 102, 0)
    summary.write_summary([row], tmp_path)
    (written,) = csv.DictReader((tmp_path / "summary.csv").open())
    assert written["compositionality_seeds"] == "2"
    assert written["steps_to_success_50"] == "102" and written["steps_to_success_90"] == ""
    assert "| 102 (4/4) | – (0/4) | 0.667 (2 seeds) |" in (tmp_path / "summary.md").read_text()
    (single,) = summary.summarise_sweep(trials[:1], tmp_path, window=1)
    assert math.isnan(single["compositionality"]) and format_compositionality(single) == "– (1 seed)"
