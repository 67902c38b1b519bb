"""One trial of a sweep: bring its run folder to its budget with ``hytl-train``, resumably.

:func:`run_trial` is the body of a Ray task (``hytl_sb3.cli.sweep`` submits it), but it needs no
Ray: it starts ``hytl-train`` in a subprocess of its own session (so its env processes and its
signal handling are its own), fresh or with ``--resume`` from the run's last checkpoint, and
waits. A ``KeyboardInterrupt`` in the waiting thread (Ray's ``ray.cancel``, or Ctrl-C) becomes one
SIGTERM to ``hytl-train``, which checkpoints and exits 143. A failed ``hytl-train`` raises
:class:`TrialFailed`, which Ray retries (``max_retries``); the retry resumes from the
checkpoint the crash left.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Literal

from hytl_sb3.checkpoints import CheckpointError, latest_checkpoint, read_state
from hytl_sb3.cli.common import CONFIG_FILE, FINAL_MODEL, UsageError, read_run_config

#: Injects a crash for tests: comma-separated trial names (``TASK/METHOD/seed_S``), each of which
#: is killed (SIGKILL, no final checkpoint) once, after the first checkpoint of an attempt.
FAIL_ONCE_VARIABLE = "HYTL_SWEEP_FAIL_ONCE"
#: Exit statuses of a hytl-train stopped by SIGINT/SIGTERM after checkpointing.
INTERRUPTED_CODES = (128 + signal.SIGINT, 128 + signal.SIGTERM)

TrialState = Literal["finished", "resumable", "new"]


class TrialFailed(RuntimeError):
    """hytl-train exited with an error (retried by Ray up to ``--retries`` times)."""


def _checkpoint_steps(run_dir: Path) -> int | None:
    try:
        return int(read_state(latest_checkpoint(run_dir))["low_level_steps"])
    except (CheckpointError, KeyError, ValueError):
        return None


def trial_state(run_dir: str | Path, task: str, method: str, seed: int, steps: int) -> TrialState:
    """``"finished"`` (final model and budget reached), ``"resumable"`` (a checkpoint) or ``"new"``.

    :raises UsageError: if the folder holds a run of another task, method or seed.
    """
    run_dir = Path(run_dir)
    if not (run_dir / CONFIG_FILE).is_file():
        return "new"
    config = read_run_config(run_dir)
    found = (config.get("env_id"), config.get("algo"), config.get("seed"))
    if found != (task, method, seed):
        raise UsageError(f"{run_dir} holds a run of {found}, not of ({task!r}, {method!r}, {seed})")
    reached = _checkpoint_steps(run_dir)
    if reached is None:
        return "new"
    if (run_dir / FINAL_MODEL).is_file() and reached >= steps:
        return "finished"
    return "resumable"


def _stop_with_parent() -> None:
    """In the child: receive SIGTERM (and checkpoint) if the Ray worker that started it dies."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG (Linux)


def train_command(spec: dict[str, Any], state: TrialState) -> list[str]:
    """The hytl-train command line that continues (or starts) the trial."""
    common = ["--threads", str(spec["threads"]), "--no-progress"]
    if state == "resumable":
        return [sys.executable, "-m", "hytl_sb3.cli.train", "--resume", spec["run_dir"], "--steps", str(spec["steps"]), *common]  # fmt: skip
    return [
        sys.executable, "-m", "hytl_sb3.cli.train", "--env", spec["task"], "--algo", spec["method"],
        "--seed", str(spec["seed"]), "--out", spec["run_dir"], "--config", spec["config"], *common,
    ]  # fmt: skip


def _latest_pointer(run_dir: Path) -> str | None:
    pointer = run_dir / "checkpoints" / "latest.json"
    try:
        return json.loads(pointer.read_text())["checkpoint"]
    except (OSError, ValueError, KeyError):
        return None


def run_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """Bring one trial to its budget; returns ``{"name", "status", "low_level_steps"}``.

    :param spec: ``name``, ``task``, ``method``, ``seed``, ``steps``, ``run_dir``, ``config`` (the
        trial's hytl-train config file), ``log`` (appended to), ``threads``, ``fail_once`` and
        ``marker`` (the file that records an injected crash)
    :return: status ``"finished"`` or ``"interrupted"`` (stopped by a signal, checkpoint intact)
    :raises TrialFailed: if hytl-train fails
    """
    run_dir = Path(spec["run_dir"])
    state = trial_state(run_dir, spec["task"], spec["method"], spec["seed"], spec["steps"])
    if state == "finished":
        return {"name": spec["name"], "status": "finished", "low_level_steps": _checkpoint_steps(run_dir)}
    if state == "new" and run_dir.exists():
        if any((run_dir / "checkpoints").glob("step_*")):
            raise TrialFailed(
                f"{run_dir} holds checkpoints that cannot be resumed; inspect or remove it (nothing was deleted)"
            )
        shutil.rmtree(run_dir)  # a start that crashed before its first checkpoint: nothing to keep
    command = train_command(spec, state)
    log_path = Path(spec["log"])
    log_path.parent.mkdir(parents=True, exist_ok=True)
    inject = spec.get("fail_once") and not Path(spec["marker"]).exists()
    start_pointer = _latest_pointer(run_dir)
    with log_path.open("a") as log:
        log.write(f"\n=== hytl-sweep {time.strftime('%Y-%m-%d %H:%M:%S')} ({state}): {' '.join(command)}\n")
        log.flush()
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
                if inject and _latest_pointer(run_dir) not in (None, start_pointer):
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
    steps = _checkpoint_steps(run_dir)
    if process.returncode in INTERRUPTED_CODES:
        return {"name": spec["name"], "status": "interrupted", "low_level_steps": steps}
    if process.returncode != 0:
        raise TrialFailed(
            f"{spec['name']}: hytl-train exited with status {process.returncode}; see {log_path}"
        )
    return {"name": spec["name"], "status": "finished", "low_level_steps": steps}
