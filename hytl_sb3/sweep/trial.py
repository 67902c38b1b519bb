"""One trial of a sweep: bring its run folder to its budget, resumably.

:func:`run_trial` is the body of a Ray task (:mod:`hytl_sb3.sweep.runner` submits it), but it
needs no Ray: it trains the run with :mod:`hytl_sb3.runs` (``python -m hytl_sb3.runs SPEC.json``)
in a child process of its own session, so that the trial's env processes, its signal handling and
a crash of the simulator stay its own, fresh or resumed from the run's last checkpoint, and
waits. A ``KeyboardInterrupt`` in the waiting thread (Ray's ``ray.cancel``, or Ctrl-C) becomes one
SIGTERM to the child, which checkpoints and exits 143. A failed child raises
:class:`TrialFailed`, which Ray retries (``max_retries``); the retry resumes from the
checkpoint the crash left. Its message is the last line the failed attempt wrote to the trial's
log (a Python exception's own line, or ``error: ...``), which the sweep reports as the trial's
error.
"""

from __future__ import annotations

import contextlib
import ctypes
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Literal

from hytl_sb3.runs import RunError, RunFolder
from hytl_sb3.runs.checkpoints import newest_intact
from hytl_sb3.runs.folder import write_json_atomic
from hytl_sb3.sweep.grid import Trial

#: Injects a crash for tests: comma-separated trial names (``TASK/METHOD/seed_S``), each of which
#: is killed (SIGKILL, no final checkpoint) once, after the first checkpoint of an attempt.
FAIL_ONCE_VARIABLE = "HYTL_SWEEP_FAIL_ONCE"
#: Exit statuses of a training process stopped by SIGINT/SIGTERM after checkpointing.
INTERRUPTED_CODES = (128 + signal.SIGINT, 128 + signal.SIGTERM)

#: How long an attempt waits for the run folder's lock before it starts training anyway.
LOCK_WAIT_SECONDS = 60.0

TrialState = Literal["finished", "resumable", "new"]


class TrialFailed(RuntimeError):
    """The trial's training process exited with an error (retried by Ray up to ``--retries`` times)."""


def checkpoint_steps(run: RunFolder) -> int | None:
    """The low-level steps of the run's newest checkpoint (``None``: no readable checkpoint)."""
    try:
        return int(newest_intact(run)[1]["low_level_steps"])
    except (RunError, KeyError, ValueError):
        return None


def trial_log(trial: Trial, sweep_dir: str | Path) -> Path:
    """The trial's training output, ``SWEEP_DIR/logs/SLUG.log`` (appended to by every attempt)."""
    return Path(sweep_dir) / "logs" / f"{trial.slug}.log"


def trial_state(run: RunFolder, task: str, method: str, seed: int, steps: int) -> TrialState:
    """``"finished"`` (final model and budget reached), ``"resumable"`` (a checkpoint) or ``"new"``.

    :raises RunError: if the folder holds a run of another task, method or seed.
    """
    if not run.is_run():
        return "new"
    config = run.read_config()
    found = (config.get("env_id"), config.get("algo"), config.get("seed"))
    if found != (task, method, seed):
        raise RunError(f"{run} holds a run of {found}, not of ({task!r}, {method!r}, {seed})")
    reached = checkpoint_steps(run)
    if reached is None:
        return "new"
    if run.final_model.is_file() and reached >= steps:
        return "finished"
    return "resumable"


def _stop_with_parent() -> None:
    """In the child: receive SIGTERM (and checkpoint) if the Ray worker that started it dies."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG (Linux)


def train_command(spec: dict[str, Any], state: TrialState) -> list[str]:
    """The command that continues (or starts) the trial: ``python -m hytl_sb3.runs SPEC.json``.

    It writes the trial's spec file (:mod:`hytl_sb3.runs.__main__`) first.
    """
    spec_file = Path(spec["spec_file"])
    spec_file.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        spec_file,
        {
            "run_dir": spec["run_dir"],
            "resume": state == "resumable",
            "options": spec["options"],
            "preset_overrides": spec["preset_overrides"],
            "threads": spec["threads"],
        },
    )
    return [sys.executable, "-m", "hytl_sb3.runs", str(spec_file)]


def wait_for_run_lock(run: RunFolder, timeout: float = LOCK_WAIT_SECONDS) -> None:
    """Wait until no process holds the run folder's lock, for at most ``timeout`` seconds.

    A retry can start while the previous attempt's training process, whose Ray worker died, is
    still writing its SIGTERM checkpoint: the retry then resumes from that checkpoint instead of
    failing on the lock. Returns at once for a folder without a lock file, and where locking
    itself fails (a file system without ``flock``): the training process reports that.
    """
    if not run.lock_file.exists():
        return
    with contextlib.suppress(RunError), run.lock(wait=timeout):
        pass


def last_output_line(log_path: Path, offset: int) -> str:
    """The last non-empty line written to the log after ``offset`` (``"no output"`` if none)."""
    with log_path.open("rb") as log:
        log.seek(offset)
        lines = log.read().decode(errors="replace").splitlines()
    return next((line.strip() for line in reversed(lines) if line.strip()), "no output")


def exit_description(returncode: int) -> str:
    """``exited with status N`` or, for a process killed by a signal, ``killed by SIGNAME``."""
    if returncode < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-returncode).name}"
    return f"exited with status {returncode}"


def run_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """Bring one trial to its budget; returns ``{"name", "status", "low_level_steps"}``.

    :param spec: ``name``, ``task``, ``method``, ``seed``, ``steps``, ``run_dir``, ``options`` (the
        trial's :class:`~hytl_sb3.runs.RunOptions` as a table), ``preset_overrides``,
        ``spec_file`` (written for the child), ``log`` (appended to), ``threads``, ``fail_once``
        and ``marker`` (the file that records an injected crash)
    :return: status ``"finished"`` or ``"interrupted"`` (stopped by a signal, checkpoint intact)
    :raises TrialFailed: if training fails
    """
    run = RunFolder(spec["run_dir"])
    wait_for_run_lock(run)
    state = trial_state(run, spec["task"], spec["method"], spec["seed"], spec["steps"])
    if state == "finished":
        return {"name": spec["name"], "status": "finished", "low_level_steps": checkpoint_steps(run)}
    if state == "new" and run.path.exists():
        if run.checkpoints():
            raise TrialFailed(
                f"{run} holds checkpoints that cannot be resumed; inspect or remove it (nothing was deleted)"
            )
        shutil.rmtree(run.path)  # a start that crashed before its first checkpoint: nothing to keep
    command = train_command(spec, state)
    log_path = Path(spec["log"])
    log_path.parent.mkdir(parents=True, exist_ok=True)
    inject = spec.get("fail_once") and not Path(spec["marker"]).exists()
    start_pointer = run.latest_name()
    with log_path.open("a") as log:
        log.write(f"\n=== hytl-sweep {time.strftime('%Y-%m-%d %H:%M:%S')} ({state}): {' '.join(command)}\n")
        log.flush()
        output_start = log.tell()
        process = subprocess.Popen(
            command,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=_stop_with_parent,
        )
        try:
            # Poll rather than wait(): Ray delivers ray.cancel as an exception in this thread, which
            # only fires between Python bytecodes, never inside a blocking waitpid.
            while process.poll() is None:
                time.sleep(0.2)
                if inject and run.latest_name() not in (None, start_pointer):
                    process.kill()
                    process.wait()
                    Path(spec["marker"]).write_text("crashed once\n")
                    log.write("=== hytl-sweep: injected crash (SIGKILL)\n")
                    raise TrialFailed(f"{spec['name']}: injected crash after its first checkpoint")
        except KeyboardInterrupt:
            process.send_signal(signal.SIGTERM)
            process.wait()
        finally:
            if process.poll() is None:  # an exception other than the above: never leave it running
                process.send_signal(signal.SIGTERM)
                process.wait()
    steps = checkpoint_steps(run)
    if process.returncode in INTERRUPTED_CODES:
        return {"name": spec["name"], "status": "interrupted", "low_level_steps": steps}
    if process.returncode != 0:
        raise TrialFailed(
            f"{spec['name']}: training {exit_description(process.returncode)}: "
            f"{last_output_line(log_path, output_start)}"
        )
    return {"name": spec["name"], "status": "finished", "low_level_steps": steps}
