"""``hytl-sweep``: run a grid of ``hytl-train`` runs on Ray, resumably.

    hytl-sweep scripts/reproduce_paper.toml --out sweeps/paper --budget-fraction 0.01
    hytl-sweep grid.toml --out /shared/sweeps/grid --address auto --max-concurrent 24 --retries 3

The grid file (methods × tasks × seeds, with hytl-train options and preset overrides) is
described in :mod:`hytl_sb3.sweep.grid`. Each trial is one ``hytl-train`` run in its own
subprocess (with its own env processes), submitted as a Ray task that requests the trial's CPUs
(its ``n_envs`` unless ``cpus_per_trial`` says otherwise) and ``gpus_per_trial`` GPUs. Without
``--address`` a local Ray instance sized to this machine is started; with one, the sweep joins
that cluster (every node needs this package installed and ``SWEEP_DIR`` on a shared file system).

Run folders: ``SWEEP_DIR/TASK/METHOD/seed_S`` (standard hytl-train run folders; the figure is
``hytl-plot SWEEP_DIR/* --out figure.png``). Beside them: ``summary.csv`` and
``summary.md`` (per task and method), ``sweep.json`` (the grid and command), ``logs/`` (each
trial's hytl-train output) and ``trials/`` (each trial's hytl-train config file).

A trial whose hytl-train fails is retried from its last checkpoint up to ``--retries`` times
while the others keep running. Running the same command again skips finished trials and resumes
the others. Ctrl-C (or SIGTERM) stops the sweep: every running hytl-train receives SIGTERM and
writes a checkpoint before the sweep exits. Exit status: 0 when every trial has finished, 1 when
some failed, 128 + signal when interrupted, 2 for a usage error (or Ray missing).
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from hytl_sb3.checkpoints import write_json_atomic
from hytl_sb3.cli.common import UsageError, fail
from hytl_sb3.sweep.grid import Trial, as_json, expand, load_sweep_config
from hytl_sb3.sweep.summary import summarise_sweep, write_summary
from hytl_sb3.sweep.trial import FAIL_ONCE_VARIABLE, TrialFailed, run_trial, trial_state

INSTALL_HINT = 'hytl-sweep needs Ray, an optional extra: pip install "hytl[sweep]"'


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytl-sweep",
        description="Run a grid of hytl-train runs (methods × tasks × seeds) on Ray, resumably.",
        epilog="Run folders: SWEEP_DIR/TASK/METHOD/seed_S; figure: hytl-plot SWEEP_DIR/* --out fig.png",
    )
    parser.add_argument("config", type=Path, metavar="CONFIG", help="sweep file (.toml, .yaml)")
    parser.add_argument("--out", type=Path, required=True, metavar="SWEEP_DIR", help="sweep folder")
    parser.add_argument(
        "--address",
        help="Ray cluster to join (auto, HOST:PORT or ray://HOST:10001); default: a local Ray instance",
    )
    parser.add_argument(
        "--num-cpus", type=int, help="CPUs of the local Ray instance (default: the machine's)"
    )
    parser.add_argument(
        "--max-concurrent", type=int, help="trials running at once (default: as many as the CPUs allow)"
    )
    parser.add_argument("--retries", type=int, default=2, help="retries of a crashed trial (default 2)")
    parser.add_argument(
        "--budget-fraction",
        type=float,
        default=1.0,
        metavar="F",
        help="scale step budgets (and intervals, at most 10 per run) by F; 0.01: the 1%% pipeline check",
    )
    return parser


def _import_ray() -> Any:
    if importlib.util.find_spec("ray") is None:
        raise UsageError(INSTALL_HINT)
    import ray

    return ray


def _trial_spec(trial: Trial, sweep_dir: Path, fail_once: set[str]) -> dict[str, Any]:
    config_path = sweep_dir / "trials" / f"{trial.slug}.yaml"
    config_path.parent.mkdir(parents=True, exist_ok=True)
    config_path.write_text(yaml.safe_dump(trial.options, sort_keys=True))
    return {
        "name": trial.name,
        "task": trial.task,
        "method": trial.method,
        "seed": trial.seed,
        "steps": trial.steps,
        "run_dir": str(trial.run_dir(sweep_dir)),
        "config": str(config_path),
        "log": str(sweep_dir / "logs" / f"{trial.slug}.log"),
        "threads": max(1, int(trial.cpus)),
        "fail_once": trial.name in fail_once,
        "marker": str(sweep_dir / "trials" / f"{trial.slug}.injected_crash"),
    }


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _run_on_ray(
    ray: Any,
    specs: list[dict[str, Any]],
    args: argparse.Namespace,
    resources: dict[str, Any],
    statuses: dict[str, str],
) -> None:
    """Run the trials as Ray tasks, recording ``statuses[name]``; Ctrl-C cancels (= checkpoints) them."""
    remote = ray.remote(run_trial)
    waiting = list(specs)
    running: dict[Any, str] = {}
    limit = args.max_concurrent or len(specs)
    done = 0

    def collect(reference: Any) -> None:
        nonlocal done
        name = running.pop(reference)
        try:
            result = ray.get(reference)
            statuses[name] = result["status"]
            detail = f"{result['status']} at {result['low_level_steps']} low-level steps"
        except ray.exceptions.TaskCancelledError:
            statuses[name], detail = "interrupted", "interrupted before it started"
        except (ray.exceptions.RayError, TrialFailed) as error:
            statuses[name] = "failed"
            detail = f"FAILED after {args.retries} retries: {str(error).strip().splitlines()[-1]}"
        done += 1
        print(f"hytl-sweep: [{done}/{len(specs)}] {name} {detail}", flush=True)

    try:
        while waiting or running:
            while waiting and len(running) < limit:
                spec = waiting.pop(0)
                options = remote.options(
                    num_cpus=resources[spec["name"]][0],
                    num_gpus=resources[spec["name"]][1],
                    max_retries=args.retries,
                    retry_exceptions=[TrialFailed],
                    name=spec["name"],
                )
                running[options.remote(spec)] = spec["name"]
            ready, _ = ray.wait(list(running), num_returns=1)
            for reference in ready:
                collect(reference)
    except KeyboardInterrupt:
        print(
            f"\nhytl-sweep: stopping; the running ones of {len(running)} submitted trial(s) write a checkpoint "
            "(Ctrl-C again to abandon them)",
            file=sys.stderr,
            flush=True,
        )
        for reference in running:
            ray.cancel(reference)  # a KeyboardInterrupt in run_trial: SIGTERM to its hytl-train
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            for reference in ready:
                collect(reference)
        for spec in waiting:
            statuses[spec["name"]] = "not started"
        raise


def run(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run ``hytl-sweep``; returns ``{"statuses": {trial: status}, "skipped": n, "rows": summary}``.

    :raises UsageError: for bad arguments, a bad sweep file, or Ray not installed.
    """
    args = build_parser().parse_args(argv)
    ray = _import_ray()
    config = load_sweep_config(args.config)
    trials = expand(config, args.budget_fraction, where=str(args.config))
    if args.max_concurrent is not None and args.max_concurrent < 1:
        raise UsageError(f"--max-concurrent must be at least 1, got {args.max_concurrent}")
    if args.retries < 0:
        raise UsageError(f"--retries must be at least 0, got {args.retries}")
    sweep_dir: Path = args.out
    sweep_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        sweep_dir / "sweep.json",
        {
            "grid": as_json(config),
            "budget_fraction": args.budget_fraction,
            "command": sys.argv if argv is None else ["hytl-sweep", *argv],
            "time": datetime.datetime.now().isoformat(timespec="seconds"),
        },
    )
    fail_once = {name.strip() for name in os.environ.get(FAIL_ONCE_VARIABLE, "").split(",") if name.strip()}
    statuses: dict[str, str] = {}
    to_run = []
    for trial in trials:
        if (
            trial_state(trial.run_dir(sweep_dir), trial.task, trial.method, trial.seed, trial.steps)
            == "finished"
        ):
            statuses[trial.name] = "skipped"
        else:
            to_run.append(trial)
    skipped = len(trials) - len(to_run)
    print(f"hytl-sweep: {len(trials)} trials; {skipped} skipped (finished), {len(to_run)} to run", flush=True)

    interrupted: int | None = None
    if to_run:
        specs = [_trial_spec(trial, sweep_dir, fail_once) for trial in to_run]
        resources = {trial.name: (trial.cpus, trial.gpus) for trial in to_run}
        previous_sigterm = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
        try:
            if args.address:
                ray.init(address=args.address, include_dashboard=False)
            else:
                ray.init(num_cpus=args.num_cpus, include_dashboard=False)
            try:
                _run_on_ray(ray, specs, args, resources, statuses)
            except KeyboardInterrupt:
                interrupted = signal.SIGINT
        finally:
            signal.signal(signal.SIGTERM, previous_sigterm)
            if ray.is_initialized():
                ray.shutdown()

    rows = summarise_sweep(trials, sweep_dir)
    csv_path, markdown_path = write_summary(rows, sweep_dir)
    print(markdown_path.read_text(), end="")
    print(f"wrote {csv_path} and {markdown_path}; figure: hytl-plot {sweep_dir}/* --out figure.png")
    counts = {status: list(statuses.values()).count(status) for status in sorted(set(statuses.values()))}
    print(f"hytl-sweep: {', '.join(f'{count} {status}' for status, count in counts.items())}", flush=True)
    result = {"statuses": statuses, "skipped": skipped, "rows": rows}
    if interrupted is not None:
        print("hytl-sweep: interrupted; run the same command again to resume", file=sys.stderr)
        raise SystemExit(128 + interrupted)
    return result


def main(argv: Sequence[str] | None = None) -> None:
    """Console entry point."""
    try:
        result = run(argv)
    except UsageError as error:
        fail(str(error))
    if any(status in ("failed", "interrupted", "not started") for status in result["statuses"].values()):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
