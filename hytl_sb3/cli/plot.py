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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hytl_sb3.analysis.plots import plot_learning_curves
from hytl_sb3.analysis.summaries import CURVE_COLUMNS, collect_curves, summarise, write_tables
from hytl_sb3.cli.common import UsageError, console_entry
from hytl_sb3.runs import RunFolder, find_runs

#: The Markdown table's columns.
COLUMNS = (
    ("task", lambda row: row["task"]),
    ("method", lambda row: row["method"]),
    ("runs", lambda row: str(row["runs"])),
    *CURVE_COLUMNS,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hytl-plot", description="Learning curves of hytl-train runs.")
    parser.add_argument(
        "run_dirs", type=Path, nargs="+", metavar="RUN_DIR", help="run folders, or folders holding them"
    )
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    parser.add_argument("--smoothing", type=int, default=5, help="moving-average window for the 90%% steps")
    return parser


def run(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Run ``hytl-plot``; returns the summary rows."""
    args = build_parser().parse_args(argv)
    runs = find_runs(args.run_dirs)
    if not runs:
        raise UsageError(
            f"no hytl-train run folder (with {RunFolder.CONFIG}) in {', '.join(map(str, args.run_dirs))}"
        )
    curves = collect_curves(
        runs, on_skip=lambda run: print(f"hytl-plot: {run} has no evaluations yet; skipped")
    )
    if not curves:
        raise UsageError("none of the runs has evaluations to plot")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot_learning_curves(curves, args.out, ylabel="normalized reward per primitive call")
    rows = summarise(curves, args.smoothing)
    csv_path, markdown_path = write_tables(
        rows, args.out.with_suffix(".csv"), args.out.with_suffix(".md"), COLUMNS
    )
    print(markdown_path.read_text(), end="")
    print(f"wrote {args.out}, {csv_path} and {markdown_path}")
    return rows


main = console_entry(run)


if __name__ == "__main__":
    main()
