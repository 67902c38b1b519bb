"""``hytl-plot``: the paper's learning-curve figure and its table, from any number of runs.

    hytl-plot runs/*/ --out figure.png
    hytl-plot sweeps/paper/* --out figure.png     # folders are searched for the runs they hold
    hytl-plot runs/*/ --out raw.png --y raw       # the paper's raw axis: mean reward per call

Runs are grouped by task and method (from each run's ``config.json``). Each task gets two
panels side by side, two tasks to a row: the reward and the success rate of the periodic
evaluations, mean ± std over seeds, against low-level steps. The reward is the evaluation's
mean per-primitive-call reward (the paper's y-axis, rlkit's ``eval/Rewards Mean``), divided by
the task's maximum shaped reward (``--y normalized``, the default) or not (``--y raw``).

Beside the figure it writes ``FILE.csv`` and ``FILE.md``: per task and method, the number of
runs, the reward axis ``y``, the final reward and the final success rate (mean ± std over
seeds, each run's last evaluation) and the low-level steps to 90 % of the final reward: the
step of the first evaluation at which the smoothed mean curve (a ``--smoothing``-evaluation
moving average, the seeds interpolated onto the evaluation steps of the seed that ends first)
reaches 90 % of its final value. It is blank in the CSV file and ``–`` in the Markdown table
where there is no such milestone: the curve never rises (its smoothed final value is not above
its first) or ends at or below 0 (a fraction of it is no milestone), or no evaluation of any
seed succeeded (the reward then rose by its shaping terms alone; the success panel is flat at 0).
It also gives, for success 0.5 and 0.9, the seeds that had an evaluation at that rate or above
and their mean first step at it (``55000 (2/3)``), and the paper's compositionality across
seeds: the mean pairwise similarity of the seeds' final task sketches (the first successful
episode of each run's last evaluation; undefined, ``–``, with fewer than two).

``--csv-dir DIR`` copies each run's ``evaluations.csv`` to ``DIR/<env id>-<method>-seed<N>.csv``,
the names ``docs/learning`` uses, with each run's ``evaluation_sketches.json`` beside it as
``….sketches.json``, so a sweep's curves can be committed without its run folders::

    hytl-plot sweeps/lift/* --out docs/learning/lift.png --csv-dir docs/learning

Files of those names are inputs too (:mod:`hytl_sb3.runs.exported`), alone or beside run folders,
so a figure of ``docs/learning`` is redrawn from its committed CSV files::

    hytl-plot docs/learning/lift/HyTL-Lift-v0-hytl-cpu-seed*.csv --out runs/lift.png
"""

from __future__ import annotations

import argparse
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hytl_sb3.analysis.plots import check_figure_path, plot_curve_grid
from hytl_sb3.analysis.summaries import (
    COMPOSITIONALITY_COLUMN,
    METRICS,
    Column,
    collect_curves,
    collect_final_sketches,
    compositionality_fields,
    curve_columns,
    summarise,
    write_tables,
)
from hytl_sb3.cli.common import UsageError, console_entry
from hytl_sb3.runs import RunFolder
from hytl_sb3.runs.exported import ExportedEvaluations, exported_name, find_curve_sources, sketches_name

#: The reward axes of ``--y``.
Y_AXES = ("normalized", "raw")
#: Tasks per row of the figure (each with its reward and success-rate panels).
TASKS_PER_ROW = 2


def columns(y: str) -> tuple[Column, ...]:
    """The Markdown table's columns, for the reward axis ``y``."""
    return (
        ("task", lambda row: row["task"]),
        ("method", lambda row: row["method"]),
        ("runs", lambda row: str(row["runs"])),
        *curve_columns(y),
        COMPOSITIONALITY_COLUMN,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hytl-plot", description="Learning curves of hytl-train runs.")
    parser.add_argument(
        "run_dirs",
        type=Path,
        nargs="+",
        metavar="RUN_DIR",
        help="run folders, exported <env id>-<method>-seed<N>.csv files, or folders holding either",
    )
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    parser.add_argument(
        "--y",
        choices=Y_AXES,
        default="normalized",
        help="reward axis: per-call reward divided by the task's largest (normalized, default) or as is (raw)",
    )
    parser.add_argument(
        "--smoothing", type=int, default=5, help="moving-average window (evaluations) for the 90%% steps"
    )
    parser.add_argument(
        "--csv-dir",
        type=Path,
        metavar="DIR",
        help="also copy each run's evaluations.csv to DIR/<env id>-<method>-seed<N>.csv "
        "(and its evaluation_sketches.json to DIR/<env id>-<method>-seed<N>.sketches.json)",
    )
    return parser


def export_evaluations(runs: Sequence[RunFolder | ExportedEvaluations], directory: Path) -> list[Path]:
    """Copy each run's ``evaluations.csv`` (those that have one) to ``directory/<env>-<method>-seed<N>.csv``.

    Its ``evaluation_sketches.json``, where it has one, goes beside it as
    ``<env>-<method>-seed<N>.sketches.json``. An exported file that already is that file is
    left as it is. Returns the evaluations files.

    :raises UsageError: two runs of the same task, method and seed (one would overwrite the other)
    """
    sources: dict[str, RunFolder | ExportedEvaluations] = {}
    for run in runs:
        if not run.evaluations_file.is_file():
            continue
        name = exported_name(run.read_config())
        if name in sources:
            raise UsageError(f"{sources[name]} and {run} are both {name[:-4]}; pass only one of them")
        sources[name] = run
    directory.mkdir(parents=True, exist_ok=True)
    copied = []
    for name, run in sources.items():
        target = directory / name
        for source, destination in (
            (run.evaluations_file, target),
            (run.evaluation_sketches_file, directory / sketches_name(target)),
        ):
            if source.is_file() and not (destination.exists() and destination.samefile(source)):
                shutil.copyfile(source, destination)
        copied.append(target)
    return copied


def run(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Run ``hytl-plot``; returns the summary rows."""
    args = build_parser().parse_args(argv)
    try:
        check_figure_path(args.out)  # before the runs are read
    except ValueError as error:
        raise UsageError(f"--out: {error}") from None
    runs = find_curve_sources(args.run_dirs)
    if not runs:
        raise UsageError(
            f"no hytl-train run folder (with {RunFolder.CONFIG}) nor exported evaluations "
            f"(<env id>-<method>-seed<N>.csv) in {', '.join(map(str, args.run_dirs))}"
        )
    curves = collect_curves(
        runs,
        (args.y, "success_rate"),
        on_skip=lambda run: print(f"hytl-plot: {run} has no evaluations yet; skipped"),
    )
    rewards, successes = curves[args.y], curves["success_rate"]
    if not rewards:
        raise UsageError("none of the runs has evaluations to plot")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    success_label = METRICS["success_rate"].label
    plot_curve_grid(
        {METRICS[args.y].label: rewards, success_label: successes},
        args.out,
        ylims={success_label: (-0.03, 1.03)},
        tasks_per_row=TASKS_PER_ROW,
    )
    rows = summarise(rewards, args.smoothing, successes, y=args.y)
    sketches = collect_final_sketches(runs)
    for row in rows:
        row.update(compositionality_fields(sketches.get((row["task"], row["method"]), [])))
    csv_path, markdown_path = write_tables(
        rows, args.out.with_suffix(".csv"), args.out.with_suffix(".md"), columns(args.y)
    )
    print(markdown_path.read_text(), end="")
    print(f"wrote {args.out}, {csv_path} and {markdown_path}")
    if args.csv_dir is not None:
        copied = export_evaluations(runs, args.csv_dir)
        print(f"copied {len(copied)} evaluations.csv to {args.csv_dir}")
    return rows


main = console_entry(run)


if __name__ == "__main__":
    main()
