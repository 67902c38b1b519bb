"""Learning-curve summaries of run folders, and their tables as CSV and Markdown.

The paper's y-axis is the periodic evaluation's mean per-primitive-call reward (rlkit's
``eval/Rewards Mean``) divided by the task's largest shaped reward
(:data:`hytl_envs.registration.MAX_TASK_REWARD`): :func:`normalized_curve`. A summary row gives,
per task and method, the final normalized reward (mean ± std over seeds, the last evaluation of
each run) and the low-level steps at which the smoothed mean curve first reaches 90 % of its
final value (:func:`hytl_sb3.metrics.steps_to_fraction_of_final`).
"""

from __future__ import annotations

import collections
import csv
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hytl_envs.registration import MAX_TASK_REWARD
from hytl_sb3.analysis.plots import mean_and_std_on_grid
from hytl_sb3.metrics import steps_to_fraction_of_final
from hytl_sb3.runs import RunFolder

#: ``{task: {method: [(low_level_steps, normalized reward), ...]}}``, one curve per run.
Curves = dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]]


def normalized_curve(task: str, evaluations: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(low_level_steps, mean per-call reward / the task's largest shaped reward)``."""
    scale = MAX_TASK_REWARD.get(task, 1.0)
    return evaluations["low_level_steps"], evaluations["mean_step_reward"] / scale


def collect_curves(runs: Iterable[RunFolder], on_skip: Callable[[RunFolder], None] | None = None) -> Curves:
    """The normalized curves of the runs that have evaluations, by task and method.

    :param on_skip: called with each run that has no evaluation yet
    """
    curves: Curves = collections.defaultdict(lambda: collections.defaultdict(list))
    for run in runs:
        config = run.read_config()
        evaluations = run.read_evaluations()
        if not evaluations:
            if on_skip is not None:
                on_skip(run)
            continue
        curves[config["env_id"]][config["algo"]].append(normalized_curve(config["env_id"], evaluations))
    return curves


def summarise(curves: Curves, window: int) -> list[dict[str, Any]]:
    """One row per task and method: ``runs``, ``final_mean``, ``final_std``, ``steps_to_90pct``."""
    rows = []
    for task in sorted(curves):
        for method in sorted(curves[task]):
            seeds = curves[task][method]
            finals = [float(values[-1]) for _, values in seeds]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-nan smoothing windows
                grid, mean, _ = mean_and_std_on_grid(seeds)
                steps = steps_to_fraction_of_final(grid, mean, 0.9, window)
            rows.append(
                {
                    "task": task,
                    "method": method,
                    "runs": len(seeds),
                    "final_mean": float(np.mean(finals)),
                    "final_std": float(np.std(finals)),
                    "steps_to_90pct": steps,
                }
            )
    return rows


def mean_and_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and std of the finite values (``nan`` for both when there is none)."""
    finite = [value for value in values if np.isfinite(value)]
    return (float(np.mean(finite)), float(np.std(finite))) if finite else (float("nan"), float("nan"))


def format_mean_std(mean: float, std: float) -> str:
    """``0.812 ± 0.031``, or ``–`` for an undefined value."""
    return "–" if not np.isfinite(mean) else f"{mean:.3f} ± {std:.3f}"


def format_steps(steps: float) -> str:
    """A step count as an integer, or ``–`` where the curve never got there."""
    return "–" if not np.isfinite(steps) else f"{steps:.0f}"


#: A Markdown column: its header and how a row's cell is written.
Column = tuple[str, Callable[[dict[str, Any]], str]]

#: The columns every summary table starts with.
CURVE_COLUMNS: tuple[Column, ...] = (
    ("final normalized reward", lambda row: format_mean_std(row["final_mean"], row["final_std"])),
    ("low-level steps to 90 % of final", lambda row: format_steps(row["steps_to_90pct"])),
)


def write_tables(
    rows: Sequence[dict[str, Any]],
    csv_path: Path,
    markdown_path: Path,
    columns: Sequence[Column],
    fields: Sequence[str] | None = None,
) -> tuple[Path, Path]:
    """Write ``rows`` as a CSV file (every field) and a Markdown table (``columns``).

    :param fields: the CSV columns in order (default: the first row's keys)
    """
    fields = list(fields or (rows[0] if rows else []))
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "| " + " | ".join(header for header, _ in columns) + " |",
        "|" + "---|" * len(columns),
        *("| " + " | ".join(cell(row) for _, cell in columns) + " |" for row in rows),
    ]
    markdown_path.write_text("\n".join(lines) + "\n")
    return csv_path, markdown_path
