"""Learning-curve summaries of run folders, and their tables as CSV and Markdown.

The paper's y-axis is the periodic evaluation's mean per-primitive-call reward (rlkit's
``eval/Rewards Mean``) divided by the task's largest shaped reward
(:data:`hytl_envs.registration.MAX_TASK_REWARD`): :func:`normalized_curve`; ``raw`` leaves it
undivided (:func:`raw_curve`), and :func:`success_curve` reads the evaluations' success rate.
A summary row gives, per task and method, the final value of the curve and the final success
rate (mean ± std over seeds, the last evaluation of each run) and the low-level step of the
first evaluation at which the smoothed mean curve reaches 90 % of its final value
(:func:`hytl_sb3.metrics.steps_to_fraction_of_final`; ``None``, a blank cell, for a curve that
never rises or ends at or below 0, and for a task no evaluation solved). With success curves it
also gives, for each level of :data:`SUCCESS_LEVELS`, how many seeds had an evaluation at that
success rate or above and the mean low-level step of the first such evaluation over those seeds
(:func:`hytl_sb3.metrics.first_step_at_level`): ``55000 (2/3)`` reads "two of three seeds
reached it, at 55k low-level steps on average".

The paper's compositionality across seeds (:func:`compositionality_fields`): each run
contributes the task sketch of one successful episode, the first, of its last evaluation
(:func:`final_sketch`), and the score is the mean pairwise similarity of those sketches
(:func:`hytl_sb3.metrics.compositionality_score`). A run whose last evaluation had no success,
or that has no record of it, contributes none; with fewer than two sketches it is undefined.
"""

from __future__ import annotations

import collections
import csv
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from hytl_envs.registration import MAX_TASK_REWARD
from hytl_sb3.metrics import compositionality_score, first_step_at_level, steps_to_fraction_of_final
from hytl_sb3.runs import ExportedEvaluations, RunFolder

#: The success rates whose first evaluation each seed reaches, in the summary rows.
SUCCESS_LEVELS = (0.5, 0.9)

#: ``{task: {method: [(low_level_steps, values), ...]}}``, one curve per run.
Curves = dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]]


def normalized_curve(task: str, evaluations: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(low_level_steps, mean per-call reward / the task's largest shaped reward)``."""
    scale = MAX_TASK_REWARD.get(task, 1.0)
    return evaluations["low_level_steps"], evaluations["mean_step_reward"] / scale


def raw_curve(task: str, evaluations: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(low_level_steps, mean per-call reward)``, as rlkit logs it."""
    return evaluations["low_level_steps"], evaluations["mean_step_reward"]


def success_curve(task: str, evaluations: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(low_level_steps, success rate)`` of the evaluations."""
    return evaluations["low_level_steps"], evaluations["success_rate"]


class Metric(NamedTuple):
    """A curve read from each run's evaluations, and how figures and tables name it."""

    label: str
    read: Callable[[str, dict[str, np.ndarray]], tuple[np.ndarray, np.ndarray]]


#: The curves the tools draw, by name: ``normalized`` and ``raw`` are the two reward axes.
METRICS = {
    "normalized": Metric("normalized reward per primitive call", normalized_curve),
    "raw": Metric("mean reward per primitive call", raw_curve),
    "success_rate": Metric("success rate", success_curve),
}


def collect_curves(
    runs: Iterable[RunFolder | ExportedEvaluations],
    metrics: Sequence[str] = ("normalized",),
    on_skip: Callable[[RunFolder | ExportedEvaluations], None] | None = None,
) -> dict[str, Curves]:
    """The curves of the runs that have evaluations, per metric (of :data:`METRICS`), task and method.

    ``runs`` are run folders or exported ``<env id>-<method>-seed<N>.csv`` files.

    :param on_skip: called with each run that has no evaluation yet
    """
    curves: dict[str, Curves] = {
        name: collections.defaultdict(lambda: collections.defaultdict(list)) for name in metrics
    }
    for run in runs:
        config = run.read_config()
        evaluations = run.read_evaluations()
        if not evaluations:
            if on_skip is not None:
                on_skip(run)
            continue
        for name in metrics:
            curve = METRICS[name].read(config["env_id"], evaluations)
            curves[name][config["env_id"]][config["algo"]].append(curve)
    return curves


def final_sketch(
    run: RunFolder | ExportedEvaluations, evaluations: dict[str, np.ndarray]
) -> list[str] | None:
    """The task sketch of the first successful episode of the run's last evaluation, if any.

    ``None`` when that evaluation had no success, or when the run's record of sketches is not
    of its last evaluation (a run of an earlier version, or an export without its sketches).
    """
    record = run.read_evaluation_sketches()
    if record is None or not len(evaluations) or record[0] != int(evaluations["low_level_steps"][-1]):
        return None
    return record[1][0] if record[1] else None


def collect_final_sketches(
    runs: Iterable[RunFolder | ExportedEvaluations],
) -> dict[tuple[str, str], list[list[str]]]:
    """Per ``(task, method)``, the :func:`final_sketch` of each run that has one."""
    sketches: dict[tuple[str, str], list[list[str]]] = collections.defaultdict(list)
    for run in runs:
        sketch = final_sketch(run, run.read_evaluations())
        if sketch is not None:
            config = run.read_config()
            sketches[(config["env_id"], config["algo"])].append(sketch)
    return sketches


def compositionality_fields(sketches: Sequence[Sequence[str]]) -> dict[str, Any]:
    """``compositionality`` (across the seeds' final sketches) and ``compositionality_seeds``."""
    return {"compositionality": compositionality_score(sketches), "compositionality_seeds": len(sketches)}


def format_compositionality(row: dict[str, Any]) -> str:
    """``0.812 (3 seeds)``, or ``– (1 seed)`` where it is undefined."""
    seeds = row["compositionality_seeds"]
    value = "–" if not np.isfinite(row["compositionality"]) else f"{row['compositionality']:.3f}"
    return f"{value} ({seeds} seed{'' if seeds == 1 else 's'})"


#: The Markdown column of :func:`compositionality_fields`.
COMPOSITIONALITY_COLUMN = ("compositionality across seeds", format_compositionality)


def mean_on_evaluation_steps(seeds: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """The seeds' mean curve at the evaluation steps of the seed that ends first.

    Every seed is interpolated onto those steps (from the first step all seeds have reached), so
    each point of the mean is at a step at which an evaluation took place. Seeds evaluated on
    the same schedule differ only by the few low-level steps a primitive call overshoots it.
    """
    reference = np.asarray(min((x for x, _ in seeds), key=lambda x: x[-1]))
    start = max(float(x[0]) for x, _ in seeds)
    steps = reference[reference >= start]
    values = np.stack([np.interp(steps, x, y) for x, y in seeds]) if steps.size else np.zeros((1, 0))
    return steps, values.mean(axis=0)


def summarise(
    curves: Curves, window: int, successes: Curves | None = None, y: str = "normalized"
) -> list[dict[str, Any]]:
    """One row per task and method of ``curves``.

    Fields: ``task``, ``method``, ``runs``, ``y`` (the curves' metric), ``final_mean`` and
    ``final_std`` (the last evaluation of each run, over seeds), ``success_mean`` and
    ``success_std`` (likewise, of ``successes``; ``nan`` without them), ``steps_to_90pct``
    (an evaluation's low-level step; ``None`` where the smoothed mean never rises, ends at or
    below 0, or where ``successes`` are given and no evaluation of any seed succeeded), and per
    level of :data:`SUCCESS_LEVELS` (``50`` for 0.5) ``seeds_to_success_50`` (the seeds with an
    evaluation at that success rate or above, of the ``success_runs`` seeds with success curves)
    and ``steps_to_success_50`` (their mean step of the first such evaluation; ``None`` where no
    seed reached it).
    """
    rows = []
    for task in sorted(curves):
        for method in sorted(curves[task]):
            seeds = [curve for curve in curves[task][method] if len(curve[0])]
            steps, mean = mean_on_evaluation_steps(seeds) if seeds else (np.zeros(0), np.zeros(0))
            success_seeds = (successes or {}).get(task, {}).get(method, [])
            # A task no evaluation of any seed solved has no milestone: its reward rose by the
            # shaping terms alone (as the success panel shows, flat at 0).
            solved = not success_seeds or any(np.any(values > 0) for _, values in success_seeds)
            rows.append(
                {
                    "task": task,
                    "method": method,
                    "runs": len(seeds),
                    "y": y,
                    **_final("final", seeds),
                    **_final("success", success_seeds),
                    "steps_to_90pct": steps_to_fraction_of_final(steps, mean, 0.9, window)
                    if solved
                    else None,
                    **success_milestones(success_seeds),
                }
            )
    return rows


def success_milestones(seeds: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    """``success_runs`` and, per level of :data:`SUCCESS_LEVELS`, the seeds that reach it and when."""
    row: dict[str, Any] = {"success_runs": len(seeds)}
    for level in SUCCESS_LEVELS:
        name = level_name(level)
        reached = [step for x, y in seeds if (step := first_step_at_level(x, y, level)) is not None]
        row[f"seeds_to_success_{name}"] = len(reached)
        row[f"steps_to_success_{name}"] = round(float(np.mean(reached))) if reached else None
    return row


def level_name(level: float) -> str:
    """``50`` for the success level 0.5: the suffix of its summary fields."""
    return f"{round(level * 100):d}"


def format_milestone(row: dict[str, Any], level: float) -> str:
    """``55000 (2/3)``: the mean first step of the seeds that reached ``level``, and how many did."""
    name = level_name(level)
    if not row.get("success_runs"):
        return "–"
    return f"{format_steps(row[f'steps_to_success_{name}'])} ({row[f'seeds_to_success_{name}']}/{row['success_runs']})"


def _final(name: str, seeds: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """``{name_mean, name_std}`` of the seeds' last values."""
    mean, std = mean_and_std([float(values[-1]) for _, values in seeds if len(values)])
    return {f"{name}_mean": mean, f"{name}_std": std}


def mean_and_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and std of the finite values (``nan`` for both when there is none)."""
    finite = [value for value in values if np.isfinite(value)]
    return (float(np.mean(finite)), float(np.std(finite))) if finite else (float("nan"), float("nan"))


def format_mean_std(mean: float, std: float) -> str:
    """``0.812 ± 0.031``, or ``–`` for an undefined value."""
    return "–" if not np.isfinite(mean) else f"{mean:.3f} ± {std:.3f}"


def format_steps(steps: int | None) -> str:
    """A step count, or ``–`` where the curve never got there."""
    return "–" if steps is None else str(int(steps))


#: A Markdown column: its header and how a row's cell is written.
Column = tuple[str, Callable[[dict[str, Any]], str]]


def curve_columns(y: str = "normalized") -> tuple[Column, ...]:
    """The Markdown columns of :func:`summarise`'s fields, for curves of metric ``y``."""
    return (
        (f"final {METRICS[y].label}", lambda row: format_mean_std(row["final_mean"], row["final_std"])),
        ("final success rate", lambda row: format_mean_std(row["success_mean"], row["success_std"])),
        ("low-level steps to 90 % of final", lambda row: format_steps(row["steps_to_90pct"])),
        *(
            (
                f"low-level steps to success ≥ {level:g} (seeds)",
                lambda row, level=level: format_milestone(row, level),
            )
            for level in SUCCESS_LEVELS
        ),
    )


#: The curve columns of tables of normalized rewards.
CURVE_COLUMNS = curve_columns("normalized")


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
