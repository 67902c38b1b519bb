"""Running a sweep's trials on Ray, and the sweep folder's summary.

:func:`run_sweep` is ``hytl-sweep`` without its command line (see :mod:`hytl_sb3.cli.sweep` for
the sweep folder's layout and the exit statuses).
"""

from __future__ import annotations

import datetime
import importlib.util
import os
import signal
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hytl_sb3.runs import Interrupted, RunError
from hytl_sb3.runs.folder import write_json_atomic
from hytl_sb3.sweep.grid import Trial, as_json, expand, load_sweep_config, select
from hytl_sb3.sweep.summary import summarise_sweep, summarise_trials, write_summary, write_trials
from hytl_sb3.sweep.trial import FAIL_ONCE_VARIABLE, TrialFailed, run_trial, trial_log, trial_state

INSTALL_HINT = 'hytl-sweep needs Ray, an optional extra: pip install "hytl[sweep]"'


@dataclass(frozen=True)
class SweepSettings:
    """How a sweep runs (not what it runs: that is the grid file)."""

    address: str | None = field(
        default=None,
        metadata={
            "help": "Ray cluster to join (auto, HOST:PORT or ray://HOST:10001); default: a new local Ray instance, "
            "even where RAY_ADDRESS is set or `ray start` left a cluster running"
        },
    )
    num_cpus: int | None = field(
        default=None, metadata={"help": "CPUs of the local Ray instance (default: the machine's)"}
    )
    max_concurrent: int | None = field(
        default=None, metadata={"help": "trials running at once (default: as many as the CPUs allow)"}
    )
    retries: int = field(default=2, metadata={"help": "retries of a crashed trial (default 2)"})
    budget_fraction: float = field(
        default=1.0,
        metadata={
            "help": "scale step budgets (and intervals, at most 10 per run) by F; 0.01: the 1%% pipeline check",
            "metavar": "F",
        },
    )

    methods: str | None = field(
        default=None,
        metadata={
            "help": "run only these methods of the grid (comma-separated); the tables still cover all of it",
            "metavar": "M,M",
        },
    )
    tasks: str | None = field(
        default=None,
        metadata={"help": "run only these tasks of the grid (comma-separated)", "metavar": "TASK,TASK"},
    )
    seeds: str | None = field(
        default=None,
        metadata={"help": "run only these seeds of the grid (comma-separated)", "metavar": "S,S"},
    )

    def check(self) -> None:
        """:raises RunError: for a setting out of range."""
        if self.max_concurrent is not None and self.max_concurrent < 1:
            raise RunError(f"--max-concurrent must be at least 1, got {self.max_concurrent}")
        if self.retries < 0:
            raise RunError(f"--retries must be at least 0, got {self.retries}")


def import_ray() -> Any:
    """Ray, or a :class:`RunError` with the install command when it is missing."""
    if importlib.util.find_spec("ray") is None:
        raise RunError(INSTALL_HINT)
    import ray

    return ray


def trial_spec(trial: Trial, sweep_dir: Path, fail_once: set[str]) -> dict[str, Any]:
    """What :func:`~hytl_sb3.sweep.trial.run_trial` needs to run one trial."""
    options, overrides = trial.run_options()
    return {
        "name": trial.name,
        "task": trial.task,
        "method": trial.method,
        "seed": trial.seed,
        "steps": trial.steps,
        "run_dir": str(trial.run_folder(sweep_dir).path),
        "options": options.as_dict(),
        "preset_overrides": overrides,
        "spec_file": str(sweep_dir / "trials" / f"{trial.slug}.json"),
        "log": str(trial_log(trial, sweep_dir)),
        "threads": max(1, int(trial.cpus)),
        "fail_once": trial.name in fail_once,
        "marker": str(sweep_dir / "trials" / f"{trial.slug}.injected_crash"),
    }


class _StopOnSigterm:
    """SIGTERM handler that stops the sweep the way Ctrl-C does, remembering that it was SIGTERM
    (the sweep then exits with 128 + 15, as ``hytl-train`` does)."""

    def __init__(self) -> None:
        self.received = False

    def __call__(self, signum: int, frame: Any) -> None:
        self.received = True
        raise KeyboardInterrupt


def describe_error(ray: Any, error: BaseException) -> str:
    """A failed trial's error as one line: its own exception's message, or Ray's reason.

    An exception raised by the trial (a :class:`TrialFailed`, which ends with the last line of its
    training output) reaches the driver wrapped in a ``RayTaskError``, whose text is the remote
    traceback: its ``cause`` holds the message. A trial lost with its worker or node once its
    retries are spent has only Ray's reason, named by its class (``NodeDiedError: Task failed
    because the node it was running on is dead ...``, ``WorkerCrashedError: ...``).
    """
    if isinstance(error, ray.exceptions.RayTaskError) and error.cause is not None:
        error = error.cause
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if isinstance(error, TrialFailed):
        return lines[0]
    return f"{type(error).__name__}: {lines[0]}" if lines else type(error).__name__


def run_on_ray(
    ray: Any,
    specs: list[dict[str, Any]],
    settings: SweepSettings,
    resources: dict[str, Any],
    statuses: dict[str, str],
    errors: dict[str, str],
) -> None:
    """Run the trials as Ray tasks, recording ``statuses[name]`` and ``errors[name]`` (the failed
    ones'); Ctrl-C cancels (= checkpoints) them.

    A trial is retried ``settings.retries`` times when it raises :class:`TrialFailed` and when its
    worker process or node dies (Ray resubmits a task lost with its node by itself, within the
    same ``max_retries``); each retry resumes from the run's newest checkpoint.
    """
    remote = ray.remote(run_trial)
    waiting = list(specs)
    running: dict[Any, str] = {}
    limit = settings.max_concurrent or len(specs)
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
            errors[name] = describe_error(ray, error).removeprefix(f"{name}: ")
            retries = f"{settings.retries} {'retry' if settings.retries == 1 else 'retries'}"
            detail = f"FAILED after {retries}: {errors[name]}"
        done += 1
        print(f"hytl-sweep: [{done}/{len(specs)}] {name} {detail}", flush=True)

    try:
        while waiting or running:
            while waiting and len(running) < limit:
                spec = waiting.pop(0)
                options = remote.options(
                    num_cpus=resources[spec["name"]][0],
                    num_gpus=resources[spec["name"]][1],
                    max_retries=settings.retries,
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
            ray.cancel(reference)  # a KeyboardInterrupt in run_trial: SIGTERM to its training process
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            for reference in ready:
                collect(reference)
        for spec in waiting:
            statuses[spec["name"]] = "not started"
        raise


def run_sweep(
    config_path: str | Path,
    sweep_dir: str | Path,
    settings: SweepSettings,
    command: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Run (or continue) every unfinished trial of a grid file, then write the summary.

    :return: ``{"statuses": {trial: status}, "skipped": n, "rows": summary rows, "trials": trials rows}``
    :raises RunError: for a bad grid file or setting, or Ray not installed
    :raises Interrupted: when SIGINT/SIGTERM stopped the sweep (the trials checkpointed)
    """
    settings.check()
    ray = import_ray()
    config = load_sweep_config(config_path)
    trials = expand(config, settings.budget_fraction, where=str(config_path))
    chosen = {trial.name for trial in select(trials, settings.methods, settings.tasks, settings.seeds)}
    sweep_dir = Path(sweep_dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        sweep_dir / "sweep.json",
        {
            "grid": as_json(config),
            "budget_fraction": settings.budget_fraction,
            "command": list(command if command is not None else sys.argv),
            "time": datetime.datetime.now().isoformat(timespec="seconds"),
        },
    )
    fail_once = {name.strip() for name in os.environ.get(FAIL_ONCE_VARIABLE, "").split(",") if name.strip()}
    statuses: dict[str, str] = {}
    errors: dict[str, str] = {}
    to_run = []
    for trial in trials:
        if (
            trial_state(trial.run_folder(sweep_dir), trial.task, trial.method, trial.seed, trial.steps)
            == "finished"
        ):
            statuses[trial.name] = "skipped"
        elif trial.name not in chosen:
            statuses[trial.name] = "not selected"
        else:
            to_run.append(trial)
    skipped = list(statuses.values()).count("skipped")
    unselected = len(trials) - skipped - len(to_run)
    print(
        f"hytl-sweep: {len(trials)} trials; {skipped} skipped (finished), "
        + (f"{unselected} not selected, " if unselected else "")
        + f"{len(to_run)} to run",
        flush=True,
    )

    interrupted: int | None = None
    if to_run:
        specs = [trial_spec(trial, sweep_dir, fail_once) for trial in to_run]
        resources = {trial.name: (trial.cpus, trial.gpus) for trial in to_run}
        previous_sigterm = signal.getsignal(signal.SIGTERM)
        try:
            if settings.address:
                ray.init(address=settings.address, include_dashboard=False)
            else:
                # "local": a new instance even where `ray start` left a cluster running or
                # RAY_ADDRESS is set (Ray's default, address=None, would join that cluster).
                ray.init(address="local", num_cpus=settings.num_cpus, include_dashboard=False)
            # After ray.init, which installs its own SIGTERM handler (a stack dump, then exit):
            # SIGTERM, like Ctrl-C, must stop the trials with a checkpoint.
            on_sigterm = _StopOnSigterm()
            signal.signal(signal.SIGTERM, on_sigterm)
            try:
                run_on_ray(ray, specs, settings, resources, statuses, errors)
            except KeyboardInterrupt:
                interrupted = signal.SIGTERM if on_sigterm.received else signal.SIGINT
        finally:
            signal.signal(signal.SIGTERM, previous_sigterm or signal.SIG_DFL)
            if ray.is_initialized():
                ray.shutdown()

    rows = summarise_sweep(trials, sweep_dir)
    csv_path, markdown_path = write_summary(rows, sweep_dir)
    trial_rows = summarise_trials(trials, sweep_dir, statuses, errors)
    trials_csv, _ = write_trials(trial_rows, sweep_dir)
    print(markdown_path.read_text(), end="")
    for row in trial_rows:
        if row["status"] == "failed":
            print(f"hytl-sweep: {row['trial']} FAILED: {row['error']} (log: {sweep_dir / row['log']})")
    print(
        f"wrote {csv_path}, {markdown_path} and {trials_csv}; figure: hytl-plot {sweep_dir}/* --out {sweep_dir / 'figure.png'}"
    )
    counts = {status: list(statuses.values()).count(status) for status in sorted(set(statuses.values()))}
    print(f"hytl-sweep: {', '.join(f'{count} {status}' for status, count in counts.items())}", flush=True)
    if interrupted is not None:
        print("hytl-sweep: interrupted; run the same command again to resume", file=sys.stderr)
        raise Interrupted(128 + interrupted)
    return {"statuses": statuses, "skipped": skipped, "rows": rows, "trials": trial_rows}
