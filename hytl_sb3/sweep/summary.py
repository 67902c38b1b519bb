"""The sweep's tables: per task and method, the finished runs' final results; per trial, its status.

``summary.csv`` / ``summary.md`` columns: ``runs_finished`` of ``runs``; the final normalized
reward and the final success rate (mean ± std over the finished runs; the last evaluation of
each, as ``hytl-plot``); the low-level steps to 90 % of the final reward (``hytl-plot``'s
definition: an evaluation's step, blank where the curve never rises); per success level of
:data:`~hytl_sb3.analysis.summaries.SUCCESS_LEVELS`, the seeds that reached it and their mean
first step at it (``steps_to_success_50``, ``seeds_to_success_50``); and the paper's
compositionality across seeds, with ``compositionality_seeds``, the number of seeds it compares.

Compositionality across seeds (the paper's protocol, :mod:`hytl_sb3.metrics`): each finished
run contributes the task sketch of one successful episode, the first, of its last periodic
evaluation (the run folder's record of that evaluation's successful sketches,
:meth:`~hytl_sb3.runs.folder.RunFolder.read_evaluation_sketches`); the score is the mean
pairwise similarity of those sketches. A run whose last evaluation had no success, or that
has no record of it (a run of an earlier version), contributes none; with fewer than two
sketches the score is undefined (``nan``, shown as ``–``).

``trials.csv`` / ``trials.md``: one row per trial of the grid, with its ``status`` after the sweep
(``finished``, ``failed``: its retries spent, ``interrupted``: stopped with a checkpoint, or
``not started``), the ``low_level_steps`` of its newest checkpoint (where a rerun resumes; empty
when it has none) of its budget ``steps``, the ``error`` of a failed trial (the last line of its
last attempt's training output, or Ray's reason when its worker or node died) and its ``log``
(relative to the sweep folder).
"""

from __future__ import annotations

import collections
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hytl_sb3.analysis.summaries import (
    COMPOSITIONALITY_COLUMN,
    CURVE_COLUMNS,
    SUCCESS_LEVELS,
    compositionality_fields,
    final_sketch,
    level_name,
    normalized_curve,
    success_curve,
    success_milestones,
    summarise,
    write_tables,
)
from hytl_sb3.sweep.grid import Trial
from hytl_sb3.sweep.trial import checkpoint_steps, trial_log, trial_state

FIELDS = (
    "task",
    "method",
    "runs_finished",
    "runs",
    "final_mean",
    "final_std",
    "success_mean",
    "success_std",
    "steps_to_90pct",
    "success_runs",
    *(
        f"{field}_{level_name(level)}"
        for level in SUCCESS_LEVELS
        for field in ("seeds_to_success", "steps_to_success")
    ),
    "compositionality",
    "compositionality_seeds",
)
#: The Markdown table's columns.
COLUMNS = (
    ("task", lambda row: row["task"]),
    ("method", lambda row: row["method"]),
    ("runs finished", lambda row: f"{row['runs_finished']}/{row['runs']}"),
    *CURVE_COLUMNS,
    COMPOSITIONALITY_COLUMN,
)


#: The fields of a row that :func:`hytl_sb3.analysis.summaries.summarise` computes.
SUMMARY_FIELDS = tuple(field for field in FIELDS[4:] if not field.startswith("compositionality"))


def summarise_sweep(trials: Sequence[Trial], sweep_dir: str | Path, window: int = 5) -> list[dict[str, Any]]:
    """One row per task and method of the grid (also for those with no finished run yet)."""
    groups: dict[tuple[str, str], list[Trial]] = collections.defaultdict(list)
    for trial in trials:
        groups[(trial.task, trial.method)].append(trial)
    rows = []
    for (task, method), members in sorted(groups.items()):
        curves, successes, sketches = [], [], []
        for trial in members:
            run = trial.run_folder(sweep_dir)
            if trial_state(run, trial.task, trial.method, trial.seed, trial.steps) != "finished":
                continue
            evaluations = run.read_evaluations()
            if not evaluations:
                continue
            curves.append(normalized_curve(task, evaluations))
            successes.append(success_curve(task, evaluations))
            sketch = final_sketch(run, evaluations)
            if sketch is not None:
                sketches.append(sketch)
        row: dict[str, Any] = {
            "task": task,
            "method": method,
            "runs_finished": len(curves),
            "runs": len(members),
        }
        if curves:
            (table,) = summarise({task: {method: curves}}, window, {task: {method: successes}})
            row.update({key: table[key] for key in SUMMARY_FIELDS})
        else:
            row.update({key: float("nan") for key in SUMMARY_FIELDS} | success_milestones([]))
            row["steps_to_90pct"] = None
        row.update(compositionality_fields(sketches))
        rows.append(row)
    return rows


def write_summary(rows: list[dict[str, Any]], sweep_dir: str | Path) -> tuple[Path, Path]:
    """Write ``SWEEP_DIR/summary.csv`` and ``SWEEP_DIR/summary.md``."""
    sweep_dir = Path(sweep_dir)
    return write_tables(rows, sweep_dir / "summary.csv", sweep_dir / "summary.md", COLUMNS, FIELDS)


TRIAL_FIELDS = ("trial", "task", "method", "seed", "status", "low_level_steps", "steps", "error", "log")
#: The Markdown table of trials: every CSV field but those the trial's name holds.
TRIAL_COLUMNS = (
    ("trial", lambda row: row["trial"]),
    ("status", lambda row: row["status"]),
    (
        "low-level steps",
        lambda row: f"{row['low_level_steps'] if row['low_level_steps'] != '' else '–'} of {row['steps']}",
    ),
    ("last error", lambda row: row["error"].replace("|", "\\|") or "–"),
)


def summarise_trials(
    trials: Sequence[Trial], sweep_dir: str | Path, statuses: dict[str, str], errors: dict[str, str]
) -> list[dict[str, Any]]:
    """One row per trial of the grid: its status after this sweep, how far it got, its last error.

    :param statuses: the sweep's status of each trial (``"skipped"``: finished before this sweep)
    :param errors: the last error of each trial that failed
    """
    sweep_dir = Path(sweep_dir)
    rows = []
    for trial in trials:
        status = statuses.get(trial.name, "not started")
        reached = checkpoint_steps(trial.run_folder(sweep_dir))
        rows.append(
            {
                "trial": trial.name,
                "task": trial.task,
                "method": trial.method,
                "seed": trial.seed,
                "status": "finished" if status == "skipped" else status,
                "low_level_steps": "" if reached is None else reached,
                "steps": trial.steps,
                "error": errors.get(trial.name, ""),
                "log": str(trial_log(trial, sweep_dir).relative_to(sweep_dir)),
            }
        )
    return rows


def write_trials(rows: list[dict[str, Any]], sweep_dir: str | Path) -> tuple[Path, Path]:
    """Write ``SWEEP_DIR/trials.csv`` and ``SWEEP_DIR/trials.md``."""
    sweep_dir = Path(sweep_dir)
    return write_tables(rows, sweep_dir / "trials.csv", sweep_dir / "trials.md", TRIAL_COLUMNS, TRIAL_FIELDS)
