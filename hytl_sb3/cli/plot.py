"""``hytl-plot``: the paper's learning-curve figure and its table, from any number of runs.

    hytl-plot runs/*/ --out figure.png
    hytl-plot sweeps/paper/* --out figure.png     # folders are searched for the runs they hold

Runs are grouped by task and method (from each run's ``config.json``). Each panel is one task:
the periodic evaluation's mean per-primitive-call reward (the paper's y-axis, rlkit's
``eval/Rewards Mean``) divided by the task's maximum shaped reward, mean ± std over seeds,
against low-level steps. Beside the figure it writes ``FILE.csv`` and ``FILE.md``: per task and
method, the number of runs, the final normalized reward (mean ± std over seeds) and the
low-level steps at which the smoothed mean curve first reaches 90 % of its final value.
"""

from __future__ import annotations

import argparse
import collections
import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hytl_envs.registration import MAX_TASK_REWARD
from hytl_sb3.cli.common import CONFIG_FILE, UsageError, console_entry, read_evaluations, read_run_config
from hytl_sb3.metrics import steps_to_fraction_of_final
from hytl_sb3.plots import mean_and_std_on_grid, plot_learning_curves


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hytl-plot", description="Learning curves of hytl-train runs.")
    parser.add_argument(
        "run_dirs", type=Path, nargs="+", metavar="RUN_DIR", help="run folders, or folders holding them"
    )
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    parser.add_argument("--smoothing", type=int, default=5, help="moving-average window for the 90%% steps")
    return parser


def find_runs(paths: Sequence[Path]) -> list[Path]:
    """The run folders among ``paths``: each path that is one, and every run folder below the others.

    Files and folders without runs (a sweep's ``summary.csv``, ``logs/``) are passed over, so
    ``hytl-plot SWEEP_DIR/*`` works however a sweep nests its runs.
    """
    runs: list[Path] = []
    for path in paths:
        if (path / CONFIG_FILE).is_file():
            runs.append(path)
        elif path.is_dir():
            runs += sorted(config.parent for config in path.rglob(CONFIG_FILE))
    return list(dict.fromkeys(runs))


def collect(run_dirs: Sequence[Path]) -> dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]]:
    """``{task: {method: [(low_level_steps, normalized reward), ...]}}`` of the runs with evaluations."""
    curves: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]] = collections.defaultdict(
        lambda: collections.defaultdict(list)
    )
    for run_dir in run_dirs:
        config = read_run_config(run_dir)
        evaluations = read_evaluations(run_dir)
        if not evaluations:
            print(f"hytl-plot: {run_dir} has no evaluations yet; skipped")
            continue
        task = config["env_id"]
        scale = MAX_TASK_REWARD.get(task, 1.0)
        curves[task][config["algo"]].append(
            (evaluations["low_level_steps"], evaluations["mean_step_reward"] / scale)
        )
    if not curves:
        raise UsageError("none of the runs has evaluations to plot")
    return curves


def summarise(
    curves: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]], window: int
) -> list[dict[str, Any]]:
    """One table row per task and method."""
    rows = []
    for task in sorted(curves):
        for method in sorted(curves[task]):
            seeds = curves[task][method]
            finals = [float(values[-1]) for _, values in seeds]
            grid, mean, _ = mean_and_std_on_grid(seeds)
            rows.append(
                {
                    "task": task,
                    "method": method,
                    "runs": len(seeds),
                    "final_mean": float(np.mean(finals)),
                    "final_std": float(np.std(finals)),
                    "steps_to_90pct": steps_to_fraction_of_final(grid, mean, 0.9, window),
                }
            )
    return rows


def write_tables(rows: list[dict[str, Any]], stem: Path) -> tuple[Path, Path]:
    """Write the summary as ``stem.csv`` and ``stem.md``."""
    csv_path, markdown_path = stem.with_suffix(".csv"), stem.with_suffix(".md")
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "| task | method | runs | final normalized reward | low-level steps to 90 % of final |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['task']} | {row['method']} | {row['runs']} | {row['final_mean']:.3f} ± {row['final_std']:.3f} "
            f"| {row['steps_to_90pct']:.0f} |"
        )
    markdown_path.write_text("\n".join(lines) + "\n")
    return csv_path, markdown_path


def run(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Run ``hytl-plot``; returns the summary rows."""
    args = build_parser().parse_args(argv)
    run_dirs = find_runs(args.run_dirs)
    if not run_dirs:
        raise UsageError(
            f"no hytl-train run folder (with {CONFIG_FILE}) in {', '.join(map(str, args.run_dirs))}"
        )
    curves = collect(run_dirs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot_learning_curves(curves, args.out, ylabel="normalized reward per primitive call")
    rows = summarise(curves, args.smoothing)
    csv_path, markdown_path = write_tables(rows, args.out)
    print(markdown_path.read_text(), end="")
    print(f"wrote {args.out}, {csv_path} and {markdown_path}")
    return rows


main = console_entry(run)


if __name__ == "__main__":
    main()
