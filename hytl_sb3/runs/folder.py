"""The run folder: the one place that knows where a run keeps each of its files.

A run folder written by ``hytl-train`` (:func:`hytl_sb3.runs.train_run`) holds::

    config.json                     the run's id, resolved options and preset, versions, command line
    .lock                           held (flock) by the one process that trains the run
    logs/session_K/                 SB3's progress.csv and TensorBoard events of each (resumed) session
    evaluations.csv                 the periodic deterministic evaluations (low-level steps on the x-axis)
    evaluation_sketches.json        the task sketches of the last evaluation's successful episodes
    checkpoints/step_000012000/     a checked checkpoint (see hytl_sb3.runs.checkpoints):
                 .../weights.pth        the networks' and optimizers' tensors
                 .../replay_buffer.npz  the filled part of the replay buffer
                 .../state.json         counters, schedules, run id, checksums
    checkpoints/latest.json         the name of the newest checkpoint
    final_model.zip                 the model at the end of training, as an SB3 zip file, for
                                    ``HybridSAC.load`` (the tools read the last checkpoint instead)
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import json
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


class RunError(ValueError):
    """A run cannot go on as asked: bad options, a foreign or damaged folder, a missing model.

    The command-line tools print it as one line and exit with status 2.
    """


class RunLocked(RunError):
    """Another process holds the run folder's lock (it is training the run)."""


def read_json_table(path: Path, error: type[RunError] = RunError) -> dict[str, Any]:
    """The JSON object in ``path``.

    :raises error: (a :class:`RunError`) if the file is missing, is not JSON or holds something else
    """
    try:
        table = json.loads(path.read_text())
    except FileNotFoundError as cause:
        raise error(f"{path} is missing") from cause
    except (json.JSONDecodeError, UnicodeDecodeError) as cause:
        raise error(f"{path} is corrupt: {cause}") from cause
    if not isinstance(table, dict):
        raise error(f"{path} is corrupt: it holds no table of options")
    return table


def read_evaluations_csv(path: Path) -> dict[str, np.ndarray]:
    """The columns of an ``evaluations.csv`` as float arrays (empty when it has no row)."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


def read_evaluation_sketches_file(path: Path) -> tuple[int, list[list[str]]] | None:
    """``(low_level_steps, sketches)`` of an ``evaluation_sketches.json`` (``None`` if there is no file).

    :raises RunError: for a malformed file
    """
    if not path.is_file():
        return None
    table = read_json_table(path)
    steps, sketches = table.get("low_level_steps"), table.get("sketches")
    if (
        not isinstance(steps, int)
        or not isinstance(sketches, list)
        or not all(isinstance(sketch, list) for sketch in sketches)
    ):
        raise RunError(f"{path} is corrupt: no low_level_steps and sketches")
    return steps, [[str(name) for name in sketch] for sketch in sketches]


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write JSON next to ``path`` and rename it into place (atomic on POSIX)."""
    temporary = path.with_name(f".tmp_{path.name}")  # the prefix RunFolder.temporary uses
    temporary.write_text(json.dumps(payload, indent=2, sort_keys=True, default=str))
    os.replace(temporary, path)


def _child(name: str, doc: str) -> property:
    """A read-only property: the file ``name`` inside the object's ``path``."""
    return property(lambda self: self.path / name, doc=doc)


@dataclass(frozen=True)
class Checkpoint:
    """The files of one checkpoint folder (``RUN_DIR/checkpoints/step_…``)."""

    path: Path

    weights = _child("weights.pth", "The tensors of the model's networks, optimizers and temperatures.")
    replay_buffer = _child("replay_buffer.npz", "The filled part of the replay buffer.")
    state = _child("state.json", "Counters, schedules, the run id and the files' checksums.")

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def low_level_steps(self) -> int | None:
        """The low-level step count the folder is named after (``None`` for another name).

        A checked checkpoint's ``state.json`` records the same count (its check compares them).
        """
        digits = self.name.removeprefix(RunFolder.CHECKPOINT_PREFIX)
        return int(digits) if digits != self.name and digits.isdigit() else None


class RunFolder:
    """The paths of a run folder, and reading and writing its small files.

    :param path: the run folder (need not exist yet)
    """

    CONFIG = "config.json"
    EVALUATIONS = "evaluations.csv"
    EVALUATION_SKETCHES = "evaluation_sketches.json"
    FINAL_MODEL = "final_model.zip"
    CHECKPOINT_PREFIX = "step_"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    def __str__(self) -> str:
        return str(self.path)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RunFolder) and other.path == self.path

    def __hash__(self) -> int:
        return hash(self.path)

    # -- paths -------------------------------------------------------------------------------

    config_file = _child(CONFIG, "The resolved options and preset, versions and command line.")
    evaluations_file = _child(EVALUATIONS, "The periodic evaluations, one row each.")
    evaluation_sketches_file = _child(
        EVALUATION_SKETCHES, "The task sketches of the last evaluation's successful episodes."
    )
    final_model = _child(FINAL_MODEL, "The model at the end of training.")
    checkpoints_dir = _child("checkpoints", "The checkpoint folders and ``latest.json``.")
    latest_pointer = _child("checkpoints/latest.json", "The name of the newest complete checkpoint.")
    logs_dir = _child("logs", "SB3's logs, one ``session_K`` folder per session.")
    lock_file = _child(".lock", "The lock the training process holds, with its PID.")

    def checkpoint(self, low_level_steps: int) -> Checkpoint:
        """The checkpoint named after a low-level step count (it may not exist)."""
        return Checkpoint(self.checkpoints_dir / f"{self.CHECKPOINT_PREFIX}{low_level_steps:09d}")

    def staging_checkpoint(self, low_level_steps: int) -> Checkpoint:
        """Where a checkpoint is written before it is renamed into place."""
        final = self.checkpoint(low_level_steps)
        return Checkpoint(final.path.with_name(f".{final.name}.partial"))

    def checkpoints(self) -> list[Checkpoint]:
        """Every checkpoint folder, oldest first (complete or not)."""
        if not self.checkpoints_dir.is_dir():
            return []
        folders = sorted(self.checkpoints_dir.glob(f"{self.CHECKPOINT_PREFIX}*"))
        return [Checkpoint(folder) for folder in folders if folder.is_dir()]

    def latest_name(self) -> str | None:
        """The checkpoint name ``latest.json`` points to (``None``: none or unreadable)."""
        try:
            name = json.loads(self.latest_pointer.read_text())["checkpoint"]
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return name if isinstance(name, str) else None

    def session_dirs(self) -> list[Path]:
        """The log folders of the sessions so far (``logs/session_K``, each with SB3's progress.csv)."""
        if not self.logs_dir.is_dir():
            return []
        return sorted(self.logs_dir.glob("session_*"), key=lambda path: int(path.name.split("_")[-1]))

    def next_session(self) -> tuple[int, Path]:
        """The number ``K`` of the next session (the sessions before it) and its log folder."""
        number = len(self.session_dirs())
        return number, self.logs_dir / f"session_{number}"

    def temporary(self, path: Path) -> Path:
        """A sibling of ``path`` to write before an atomic rename onto it."""
        return path.with_name(f".tmp_{path.name}")

    # -- the run's small files ------------------------------------------------------------------

    def is_run(self) -> bool:
        """Whether the folder holds a run (a ``config.json``)."""
        return self.config_file.is_file()

    def read_config(self) -> dict[str, Any]:
        """The ``config.json`` of the run, or a :class:`RunError` saying what is wrong."""
        if not self.is_run():
            raise RunError(f"{str(self.path)!r} is not a run folder of hytl-train (no {self.CONFIG})")
        return read_json_table(self.config_file)

    def write_config(self, config: dict[str, Any]) -> None:
        write_json_atomic(self.config_file, config)

    def create_config(self, config: dict[str, Any]) -> None:
        """Write ``config.json`` only if there is none (atomically: ``link`` refuses to overwrite).

        :raises RunError: if the folder already holds a run
        """
        staging = self.temporary(self.config_file)
        staging.write_text(json.dumps(config, indent=2, sort_keys=True, default=str))
        try:
            os.link(staging, self.config_file)
        except FileExistsError:
            raise RunError(f"{self} already holds a run; continue it with --resume {self}") from None
        finally:
            staging.unlink(missing_ok=True)

    @contextlib.contextmanager
    def lock(self, wait: float = 0.0) -> Iterator[None]:
        """Hold the run folder's exclusive lock (``flock`` on ``.lock``) for the ``with`` block.

        The operating system releases it when the process ends, however it ends.

        :param wait: seconds to wait for another holder to let go (0: fail at once)
        :raises RunLocked: naming the holder's PID, if another process holds it
        :raises RunError: if the file system refuses the lock itself
        """
        self.path.mkdir(parents=True, exist_ok=True)
        handle = open(self.lock_file, "a+")  # noqa: SIM115 (held for the whole block)
        deadline = time.monotonic() + wait
        try:
            while True:
                try:
                    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except OSError as error:
                    if error.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                        raise RunError(f"cannot lock {self.lock_file}: {error}") from error
                if time.monotonic() >= deadline:
                    handle.seek(0)
                    holder = handle.read().strip() or "unknown"
                    raise RunLocked(
                        f"{self} is being trained by another process (PID {holder}); "
                        "wait for it to finish or stop it first"
                    )
                time.sleep(0.2)
            handle.seek(0)
            handle.truncate()
            handle.write(f"{os.getpid()}\n")
            handle.flush()
            yield
        finally:
            handle.close()

    def read_evaluations(self) -> dict[str, np.ndarray]:
        """The columns of ``evaluations.csv`` as float arrays (empty when there is none)."""
        if not self.evaluations_file.is_file():
            return {}
        return read_evaluations_csv(self.evaluations_file)

    def append_evaluation(self, row: dict[str, Any], fields: Sequence[str]) -> None:
        """Append one row to ``evaluations.csv`` (writing the header first if it is new)."""
        new_file = not self.evaluations_file.exists()
        with self.evaluations_file.open("a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(fields))
            if new_file:
                writer.writeheader()
            writer.writerow(row)

    def write_evaluation_sketches(self, low_level_steps: int, sketches: Sequence[Sequence[str]]) -> None:
        """Record the task sketches of an evaluation's successful episodes (replacing the last).

        :param low_level_steps: the step of the evaluation (its row in ``evaluations.csv``)
        :param sketches: one primitive-name sequence per successful episode, in episode order
        """
        payload = {"low_level_steps": int(low_level_steps), "sketches": [list(map(str, s)) for s in sketches]}
        write_json_atomic(self.evaluation_sketches_file, payload)

    def read_evaluation_sketches(self) -> tuple[int, list[list[str]]] | None:
        """The step and the successful episodes' task sketches of the last evaluation that recorded them.

        :return: ``None`` when the run has none (a run of an earlier version, or not evaluated yet)
        :raises RunError: for a malformed file
        """
        return read_evaluation_sketches_file(self.evaluation_sketches_file)

    def truncate_evaluations(self, low_level_steps: int) -> None:
        """Drop the rows of ``evaluations.csv`` made after ``low_level_steps`` (atomically)."""
        path = self.evaluations_file
        if not path.is_file():
            return
        with path.open() as handle:
            rows = list(csv.DictReader(handle))
            fields = list(rows[0]) if rows else []
        kept = [row for row in rows if int(float(row["low_level_steps"])) <= low_level_steps]
        if len(kept) == len(rows):
            return
        staging = self.temporary(path)
        with staging.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=fields)
            writer.writeheader()
            writer.writerows(kept)
        os.replace(staging, path)

    def save_final_model(self, model: Any) -> Path:
        """Save ``model`` as ``final_model.zip`` (written beside it, then renamed into place)."""
        staging = self.temporary(self.final_model)
        model.save(staging)
        os.replace(staging, self.final_model)
        return self.final_model


def find_runs(paths: Iterable[str | Path]) -> list[RunFolder]:
    """The run folders among ``paths``: each path that is one, and every run folder below the others.

    Files and folders without runs (a sweep's ``summary.csv``, ``logs/``) are passed over, so
    ``hytl-plot SWEEP_DIR/*`` works however a sweep nests its runs.
    """
    runs: list[RunFolder] = []
    for path in map(Path, paths):
        if RunFolder(path).is_run():
            runs.append(RunFolder(path))
        elif path.is_dir():
            runs += [RunFolder(config.parent) for config in sorted(path.rglob(RunFolder.CONFIG))]
    return list(dict.fromkeys(runs))
