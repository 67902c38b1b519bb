"""Atomic training checkpoints: model, replay buffer and counters, never half-written.

Where each file lies is :class:`~hytl_sb3.runs.folder.RunFolder`'s business. A checkpoint is written into a temporary folder that is renamed into place only when every
file is complete, and ``latest.json`` is replaced atomically afterwards, so an interruption at
any moment leaves the previous checkpoint intact and pointed to.
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from hytl_sb3.runs.folder import Checkpoint, RunError, RunFolder, write_json_atomic

#: Tag written into every checkpoint's state.json; anything else is a foreign checkpoint.
CHECKPOINT_FORMAT = "hytl-checkpoint/1"


class CheckpointError(RunError):
    """A checkpoint is missing, corrupt, or was not written by this tool."""


_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _map_buffer_arrays(buffer: ReplayBuffer, function: Any) -> ReplayBuffer:
    """A shallow copy of ``buffer`` with ``function`` applied to each of its storage arrays."""
    result = copy.copy(buffer)
    for name in _BUFFER_ARRAYS:
        value = getattr(buffer, name, None)
        if isinstance(value, dict):
            setattr(result, name, {key: function(array) for key, array in value.items()})
        elif isinstance(value, np.ndarray):
            setattr(result, name, function(value))
    return result


def save_replay_buffer(buffer: ReplayBuffer, path: str | Path) -> None:
    """Pickle only the filled part of a replay buffer.

    SB3's ``save_replay_buffer`` pickles the whole preallocated storage: 384 MB for an empty 1e6
    buffer of a HyTL task, at every checkpoint. This writes the first ``size()`` rows (all of
    them once the buffer has wrapped); :func:`load_replay_buffer` restores the full capacity.
    """
    filled = buffer.buffer_size if buffer.full else buffer.pos
    compact = _map_buffer_arrays(buffer, lambda array: array[:filled].copy())
    with open(path, "wb") as handle:
        pickle.dump(compact, handle, protocol=pickle.HIGHEST_PROTOCOL)


def load_replay_buffer(model: OffPolicyAlgorithm, path: str | Path) -> None:
    """Load a buffer written by :func:`save_replay_buffer` into ``model`` at its full capacity."""
    with open(path, "rb") as handle:
        compact = pickle.load(handle)
    if not isinstance(compact, ReplayBuffer):
        raise CheckpointError(f"{path} does not hold a replay buffer")

    def expand(array: np.ndarray) -> np.ndarray:
        full = np.zeros((compact.buffer_size, *array.shape[1:]), dtype=array.dtype)
        full[: len(array)] = array
        return full

    buffer = _map_buffer_arrays(compact, expand)
    buffer.device = model.device
    model.replay_buffer = buffer


def save_checkpoint(
    model: BaseAlgorithm,
    run: RunFolder | str | Path,
    low_level_steps: int,
    state: dict[str, Any],
    keep: int = 2,
) -> Checkpoint:
    """Write a complete checkpoint for ``low_level_steps`` and point ``latest.json`` at it.

    :param model: the algorithm (its replay buffer is saved too when it has one)
    :param run: the run folder
    :param low_level_steps: the step count the checkpoint is named after
    :param state: counters and schedules to restore on resume (JSON-serialisable)
    :param keep: how many of the newest checkpoints to keep (older ones are deleted)
    :return: the checkpoint
    """
    run = RunFolder(run) if not isinstance(run, RunFolder) else run
    run.checkpoints_dir.mkdir(parents=True, exist_ok=True)
    final = run.checkpoint(low_level_steps)
    if final.path.is_dir() and run.latest_name() == final.name:
        # No env step since this checkpoint (e.g. the periodic one at the budget, then the final
        # one): the model is the same, and deleting the folder latest.json points to is unsafe.
        return final
    staging = run.staging_checkpoint(low_level_steps)
    shutil.rmtree(staging.path, ignore_errors=True)
    staging.path.mkdir()
    model.save(staging.model)
    if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
        save_replay_buffer(model.replay_buffer, staging.replay_buffer)
    staging.state.write_text(
        json.dumps(
            {"format": CHECKPOINT_FORMAT, "low_level_steps": low_level_steps, **state}, indent=2, default=str
        )
    )
    shutil.rmtree(final.path, ignore_errors=True)
    os.replace(staging.path, final.path)
    write_json_atomic(run.latest_pointer, {"checkpoint": final.name})
    for old in run.checkpoints()[:-keep]:
        shutil.rmtree(old.path, ignore_errors=True)
    return final


def latest_checkpoint(run: RunFolder | str | Path) -> Checkpoint:
    """The newest complete checkpoint of a run.

    :raises CheckpointError: if the run has none, or ``latest.json`` is damaged.
    """
    run = RunFolder(run) if not isinstance(run, RunFolder) else run
    pointer = run.latest_pointer
    if not pointer.is_file():
        raise CheckpointError(f"{str(run.path)!r} has no checkpoint (no {pointer})")
    try:
        name = json.loads(pointer.read_text())["checkpoint"]
        return validate_checkpoint(run.checkpoints_dir / name)
    except (json.JSONDecodeError, KeyError, TypeError, CheckpointError) as error:
        # A damaged pointer or checkpoint: fall back to the newest complete one, if any.
        for candidate in reversed(run.checkpoints()):
            try:
                return validate_checkpoint(candidate.path)
            except CheckpointError:
                continue
        raise CheckpointError(f"{pointer} is corrupt and no complete checkpoint remains: {error}") from error


def validate_checkpoint(folder: str | Path) -> Checkpoint:
    """The checkpoint in ``folder``, checked to be complete and written by this tool.

    :raises CheckpointError: naming what is missing or wrong.
    """
    checkpoint = Checkpoint(Path(folder))
    folder, state_file, model_file = checkpoint.path, checkpoint.state, checkpoint.model
    if not folder.is_dir() or not state_file.is_file() or not model_file.is_file():
        raise CheckpointError(f"{folder} is not a checkpoint: it needs model.zip and state.json")
    try:
        state = json.loads(state_file.read_text())
    except json.JSONDecodeError as error:
        raise CheckpointError(f"{state_file} is corrupt: {error}") from error
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{folder} is a foreign checkpoint: state.json has format {state.get('format') if isinstance(state, dict) else None!r}, "
            f"expected {CHECKPOINT_FORMAT!r}"
        )
    try:
        with zipfile.ZipFile(model_file) as archive:
            if "data" not in archive.namelist():
                raise CheckpointError(f"{model_file} is not a Stable-Baselines3 model (no 'data' entry)")
            damaged = archive.testzip()
    except zipfile.BadZipFile as error:
        raise CheckpointError(f"{model_file} is corrupt: {error}") from error
    if damaged is not None:
        raise CheckpointError(f"{model_file} is corrupt: entry {damaged!r} fails its checksum")
    return checkpoint


def read_state(checkpoint: Checkpoint | str | Path) -> dict[str, Any]:
    """The counters and schedules saved with a checkpoint."""
    path = checkpoint.path if isinstance(checkpoint, Checkpoint) else checkpoint
    return json.loads(validate_checkpoint(path).state.read_text())


def model_file(run: RunFolder, checkpoint: str | None = None) -> Path:
    """The model file to load from a run: the final model, else the newest checkpoint's.

    :param checkpoint: instead, a checkpoint folder or model file, or a checkpoint's step count
    :raises RunError: naming the run's checkpoints when the one asked for is not there
    """
    if checkpoint is not None:
        candidate = run.checkpoint(int(checkpoint)).path if checkpoint.isdigit() else Path(checkpoint)
        if candidate.is_file():
            return candidate
        try:
            return validate_checkpoint(candidate).model
        except CheckpointError as error:
            available = [found.name for found in run.checkpoints()]
            raise RunError(f"{error}; checkpoints of this run: {', '.join(available) or 'none'}") from error
    if run.final_model.is_file():
        return run.final_model
    try:
        return latest_checkpoint(run).model
    except CheckpointError as error:
        raise RunError(f"{run} has neither {run.FINAL_MODEL} nor a checkpoint: {error}") from error
