"""``hytl-sweep``: run a grid of ``hytl-train`` runs on Ray, resumably.

    hytl-sweep scripts/reproduce_paper.toml --out sweeps/paper --budget-fraction 0.01
    hytl-sweep grid.toml --out /shared/sweeps/grid --address auto --max-concurrent 24 --retries 3
    hytl-sweep grid.toml --out sweeps/grid --methods hytl,maple --seeds 1,2   # part of the grid now

The grid file (methods × tasks × seeds, with hytl-train options and preset overrides) is
described in :mod:`hytl_sb3.sweep.grid`. Each trial is one training run
(:func:`hytl_sb3.runs.train_run`) in its own subprocess (with its own env processes), submitted as a Ray task that requests the trial's CPUs
(its ``n_envs`` unless ``cpus_per_trial`` says otherwise) and ``gpus_per_trial`` GPUs. Without
``--address`` a new local Ray instance sized to this machine is started (even where ``RAY_ADDRESS``
is set or ``ray start`` left a cluster running); with one, the sweep joins
that cluster (every node needs this package installed and ``SWEEP_DIR`` on a shared file system).

Run folders: ``SWEEP_DIR/TASK/METHOD/seed_S`` (standard hytl-train run folders; the figure is
``hytl-plot SWEEP_DIR/* --out SWEEP_DIR/figure.png``). Beside them: ``summary.csv`` and
``summary.md`` (per task and method: runs finished, final results), ``trials.csv`` and
``trials.md`` (per trial: status ``finished``, ``failed``, ``interrupted`` or ``not started``,
the low-level steps of its newest checkpoint, and a failed trial's last error: the last line of
its training output, or Ray's reason such as ``NodeDiedError: ...``; see
:mod:`hytl_sb3.sweep.summary`), ``sweep.json`` (the grid and command), ``logs/`` (each trial's
training output, every attempt appended) and ``trials/`` (each trial's run options, as a JSON
spec). The tables are written at the end of every sweep, interrupted or not.

A trial whose training fails, or whose Ray worker or node dies, is retried from its last
checkpoint up to ``--retries`` times while the others keep running; one that still fails is
listed, with its error, at the end of the sweep's output and in ``trials.csv``. Running the same command again skips finished trials and resumes
the others. Ctrl-C (or SIGTERM) stops the sweep: every running trial receives SIGTERM and
writes a checkpoint before the sweep exits. Exit status: 0 when every trial has finished, 1 when
some failed, 128 + signal when interrupted, 2 for a usage error (or Ray missing).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hytl_sb3.cli.common import add_options, fail, given_fields
from hytl_sb3.runs import RunError
from hytl_sb3.sweep.runner import SweepSettings, run_sweep


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytl-sweep",
        description="Run a grid of hytl-train runs (methods × tasks × seeds) on Ray, resumably.",
        epilog="Run folders: SWEEP_DIR/TASK/METHOD/seed_S; figure: hytl-plot SWEEP_DIR/* --out SWEEP_DIR/figure.png",
    )
    parser.add_argument("config", type=Path, metavar="CONFIG", help="sweep file (.toml, .yaml)")
    parser.add_argument("--out", type=Path, required=True, metavar="SWEEP_DIR", help="sweep folder")
    add_options(parser, SweepSettings)
    return parser


def run(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run ``hytl-sweep``; returns ``{"statuses": {trial: status}, "skipped": n, "rows": summary}``.

    :raises RunError: for bad arguments, a bad sweep file, or Ray not installed.
    """
    args = build_parser().parse_args(argv)
    settings = SweepSettings(**given_fields(args, SweepSettings))
    command = None if argv is None else ["hytl-sweep", *argv]
    return run_sweep(args.config, args.out, settings, command)


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point."""
    try:
        result = run(argv)
    except RunError as error:
        fail(str(error))
    if any(status in ("failed", "interrupted", "not started") for status in result["statuses"].values()):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
