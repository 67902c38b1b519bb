"""The sweep's table: per task and method, the finished runs' final results.

Columns: ``runs_finished`` of ``runs``; the final normalized reward (mean ± std over the finished
runs; the last evaluation of each, as ``hytl-plot``); the low-level steps at which the smoothed
mean curve first reaches 90 % of its final value (``hytl-plot``'s definition); and the
compositionality score of the last evaluation row of each finished run (mean ± std, ignoring
runs whose score is undefined: fewer than two evaluation episodes).
"""

from __future__ import annotations

import collections
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hytl_sb3.analysis.summaries import (
    CURVE_COLUMNS,
    format_mean_std,
    mean_and_std,
    normalized_curve,
    summarise,
    write_tables,
)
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
#: The Markdown table's columns.
COLUMNS = (
    ("task", lambda row: row["task"]),
    ("method", lambda row: row["method"]),
    ("runs finished", lambda row: f"{row['runs_finished']}/{row['runs']}"),
    *CURVE_COLUMNS,
    (
        "compositionality",
        lambda row: format_mean_std(row["compositionality_mean"], row["compositionality_std"]),
    ),
)


def summarise_sweep(trials: Sequence[Trial], sweep_dir: str | Path, window: int = 5) -> list[dict[str, Any]]:
    """One row per task and method of the grid (also for those with no finished run yet)."""
    groups: dict[tuple[str, str], list[Trial]] = collections.defaultdict(list)
    for trial in trials:
        groups[(trial.task, trial.method)].append(trial)
    rows = []
    for (task, method), members in sorted(groups.items()):
        curves, compositionality = [], []
        for trial in members:
            run = trial.run_folder(sweep_dir)
            if trial_state(run, trial.task, trial.method, trial.seed, trial.steps) != "finished":
                continue
            evaluations = run.read_evaluations()
            if not evaluations:
                continue
            curves.append(normalized_curve(task, evaluations))
            compositionality.append(float(evaluations["compositionality"][-1]))
        row: dict[str, Any] = {
            "task": task,
            "method": method,
            "runs_finished": len(curves),
            "runs": len(members),
        }
        if curves:
            (table,) = summarise({task: {method: curves}}, window)
            row.update({key: table[key] for key in ("final_mean", "final_std", "steps_to_90pct")})
        else:
            row.update(
                {"final_mean": float("nan"), "final_std": float("nan"), "steps_to_90pct": float("nan")}
            )
        row["compositionality_mean"], row["compositionality_std"] = mean_and_std(compositionality)
        rows.append(row)
    return rows


def write_summary(rows: list[dict[str, Any]], sweep_dir: str | Path) -> tuple[Path, Path]:
    """Write ``SWEEP_DIR/summary.csv`` and ``SWEEP_DIR/summary.md``."""
    sweep_dir = Path(sweep_dir)
    return write_tables(rows, sweep_dir / "summary.csv", sweep_dir / "summary.md", COLUMNS, FIELDS)
