"""The sweep's table: per task and method, the finished runs' final results.

Columns: ``runs_finished`` of ``runs``; the final normalized reward (mean ± std over the finished
runs; the last evaluation of each, as ``hytl-plot``); the low-level steps at which the smoothed
mean curve first reaches 90 % of its final value (``hytl-plot``'s definition); and the
compositionality score of the last evaluation row of each finished run (mean ± std, ignoring
runs whose score is undefined: fewer than two evaluation episodes).
"""

from __future__ import annotations

import collections
import csv
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hytl_envs.registration import MAX_TASK_REWARD
from hytl_sb3.cli.common import read_evaluations
from hytl_sb3.cli.plot import summarise
from hytl_sb3.sweep.grid import Trial
from hytl_sb3.sweep.trial import trial_state

FIELDS = (
    "task",
    "method",
    "runs_finished",
    "runs",
    "final_mean",
    "final_std",
    "steps_to_90pct",
    "compositionality_mean",
    "compositionality_std",
)


def _mean_and_std(values: list[float]) -> tuple[float, float]:
    values = [value for value in values if np.isfinite(value)]
    return (float(np.mean(values)), float(np.std(values))) if values else (float("nan"), float("nan"))


def summarise_sweep(trials: Sequence[Trial], sweep_dir: str | Path, window: int = 5) -> list[dict[str, Any]]:
    """One row per task and method of the grid (also for those with no finished run yet)."""
    groups: dict[tuple[str, str], list[Trial]] = collections.defaultdict(list)
    for trial in trials:
        groups[(trial.task, trial.method)].append(trial)
    rows = []
    for (task, method), members in sorted(groups.items()):
        curves, compositionality = [], []
        for trial in members:
            run_dir = trial.run_dir(sweep_dir)
            if trial_state(run_dir, trial.task, trial.method, trial.seed, trial.steps) != "finished":
                continue
            evaluations = read_evaluations(run_dir)
            if not evaluations:
                continue
            scale = MAX_TASK_REWARD.get(task, 1.0)
            curves.append((evaluations["low_level_steps"], evaluations["mean_step_reward"] / scale))
            compositionality.append(float(evaluations["compositionality"][-1]))
        row: dict[str, Any] = {
            "task": task,
            "method": method,
            "runs_finished": len(curves),
            "runs": len(members),
        }
        if curves:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-nan smoothing windows
                (table,) = summarise({task: {method: curves}}, window)
            row.update({key: table[key] for key in ("final_mean", "final_std", "steps_to_90pct")})
        else:
            row.update(
                {"final_mean": float("nan"), "final_std": float("nan"), "steps_to_90pct": float("nan")}
            )
        row["compositionality_mean"], row["compositionality_std"] = _mean_and_std(compositionality)
        rows.append(row)
    return rows


def _format(mean: float, std: float) -> str:
    return "–" if not np.isfinite(mean) else f"{mean:.3f} ± {std:.3f}"


def write_summary(rows: list[dict[str, Any]], sweep_dir: str | Path) -> tuple[Path, Path]:
    """Write ``SWEEP_DIR/summary.csv`` and ``SWEEP_DIR/summary.md``."""
    csv_path, markdown_path = Path(sweep_dir) / "summary.csv", Path(sweep_dir) / "summary.md"
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "| task | method | runs finished | final normalized reward | low-level steps to 90 % of final "
        "| compositionality |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        steps = "–" if not np.isfinite(row["steps_to_90pct"]) else f"{row['steps_to_90pct']:.0f}"
        lines.append(
            f"| {row['task']} | {row['method']} | {row['runs_finished']}/{row['runs']} "
            f"| {_format(row['final_mean'], row['final_std'])} | {steps} "
            f"| {_format(row['compositionality_mean'], row['compositionality_std'])} |"
        )
    markdown_path.write_text("\n".join(lines) + "\n")
    return csv_path, markdown_path
