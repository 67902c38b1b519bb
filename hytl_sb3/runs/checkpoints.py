"""Training checkpoints that are atomic, checked, and never run code when they are read.

A checkpoint (:class:`~hytl_sb3.runs.folder.Checkpoint`) holds

* ``weights.pth``: the networks', optimizers' and temperatures' tensors (``torch.save`` of plain
  tensors and numbers, read back with ``torch.load(..., weights_only=True)``);
* ``replay_buffer.npz``: the filled rows of the replay buffer (read with ``allow_pickle=False``);
* ``state.json``: the format tag, the run's id, the counters and schedules, the SHA-256 of each
  file above, and a checksum of its own content.

Reading a checkpoint rebuilds nothing from it: the model is made from the run's ``config.json``
first, then the tensors, buffer rows and counters are copied into it. A checkpoint is intact when
every checksum matches, it belongs to the run (its run id), its counters are sane and its buffer
holds finite numbers; the tools use the newest intact one and say which ones they skipped.

A checkpoint is written into a staging folder that is renamed into place only when every file
is complete, and ``latest.json`` is replaced atomically afterwards, so an interruption at any
moment leaves the previous checkpoint intact.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pickle
import shutil
import zipfile
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.save_util import recursive_getattr
from stable_baselines3.common.utils import get_device

from hytl_sb3.hybrid_sac.buffers import prior_rows
from hytl_sb3.runs.folder import Checkpoint, RunError, RunFolder, read_json_table, write_json_atomic

#: Tag written into every checkpoint's state.json.
CHECKPOINT_FORMAT = "hytl-checkpoint/2"
#: The model attributes a checkpoint restores (counters and schedules; everything else comes
#: from the run's configuration).
TRAINING_STATE = (
    "num_timesteps",
    "_n_updates",
    "_episode_num",
    "_current_progress_remaining",
    "num_low_level_steps",
    "_low_level_steps_to_train",
)
#: Largest counter a checkpoint may hold (a sanity bound: 10^12 low-level steps).
MAX_COUNT = 10**12
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")

#: Called with a checkpoint that was passed over and the reason.
OnSkip = Callable[[Checkpoint, "CheckpointError"], None]


class CheckpointError(RunError):
    """A checkpoint is missing, corrupt, foreign, or was not written by this tool."""


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _content_checksum(state: dict[str, Any]) -> str:
    body = {key: value for key, value in state.items() if key != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


# -- the replay buffer ---------------------------------------------------------------------------


def _buffer_arrays(buffer: ReplayBuffer) -> dict[str, np.ndarray]:
    """The buffer's storage arrays by name (``observations/state`` for a dict buffer's keys)."""
    arrays: dict[str, np.ndarray] = {}
    for name in _BUFFER_ARRAYS:
        value = getattr(buffer, name, None)
        if isinstance(value, dict):
            arrays.update({f"{name}/{key}": array for key, array in value.items()})
        elif isinstance(value, np.ndarray):
            arrays[name] = value
    return arrays


def save_replay_buffer(buffer: ReplayBuffer, path: str | Path) -> None:
    """Write the filled rows of a replay buffer as a ``.npz`` archive of plain arrays.

    SB3's ``save_replay_buffer`` pickles the whole preallocated storage (384 MB for an empty 1e6
    buffer of a HyTL task); this writes the first ``size()`` rows (all of them once the buffer
    has wrapped) and the write position, and nothing that needs unpickling to read.
    """
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {name: array[:filled] for name, array in _buffer_arrays(buffer).items()}
    meta = np.array([buffer.pos, int(buffer.full), buffer.buffer_size, prior_rows(buffer)], dtype=np.int64)
    with open(path, "wb") as handle:
        np.savez(handle, __meta__=meta, **arrays)


def load_replay_buffer(model: OffPolicyAlgorithm, path: str | Path) -> None:
    """Copy a buffer written by :func:`save_replay_buffer` into ``model``'s replay buffer.

    :raises CheckpointError: if the archive does not fit the model's buffer (other spaces, more
        rows than its capacity) or holds a non-finite number.
    """
    buffer = model.replay_buffer
    if buffer is None:
        raise CheckpointError("the model has no replay buffer to load into")
    try:
        with np.load(path, allow_pickle=False) as archive:
            stored = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise CheckpointError(f"{path} is not a replay buffer archive: {error}") from error
    meta = stored.pop("__meta__", None)
    targets = _buffer_arrays(buffer)
    # [pos, full, capacity, prior rows]; archives written before prior rows existed hold 3
    if meta is None or meta.shape not in ((3,), (4,)) or set(stored) != set(targets):
        raise CheckpointError(f"{path} holds {sorted(stored)}, not the arrays of this model's buffer")
    pos, full = int(meta[0]), bool(meta[1])
    rows = {len(array) for array in stored.values()}
    filled = buffer.buffer_size if full else pos
    if rows != {filled} or not 0 <= pos <= buffer.buffer_size:
        raise CheckpointError(
            f"{path}: {rows} rows at position {pos} do not fit a buffer of {buffer.buffer_size}"
        )
    for name, array in stored.items():
        target = targets[name]
        if array.shape[1:] != target.shape[1:] or array.dtype != target.dtype:
            raise CheckpointError(
                f"{path}: {name} is {array.dtype}{list(array.shape[1:])}, the model's buffer "
                f"{target.dtype}{list(target.shape[1:])}"
            )
        if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array).all():
            raise CheckpointError(f"{path}: {name} holds NaN or infinite values")
    for name, array in stored.items():
        targets[name][:filled] = array
    buffer.pos, buffer.full = pos, full
    kept = int(meta[3]) if len(meta) == 4 else 0
    if kept or prior_rows(buffer):
        buffer.prior_rows = kept  # type: ignore[attr-defined]


# -- the model's tensors and counters ------------------------------------------------------------


def _variables(model: BaseAlgorithm) -> dict[str, th.Tensor]:
    """The model's loose tensors that SB3 saves beside its state dicts (e.g. ``log_ent_coef``)."""
    _, names = model._get_torch_save_params()
    return {name: getattr(model, name) for name in names}


def save_weights(model: BaseAlgorithm, path: str | Path) -> None:
    """Write the state dicts of the model's modules and optimizers and its loose tensors."""
    variables = {name: tensor.detach().cpu() for name, tensor in _variables(model).items()}
    th.save({"parameters": model.get_parameters(), "variables": variables}, path)


#: What ``torch.load(..., weights_only=True)`` raises on bytes that are not a weights file
#: (measured on truncated, empty, flipped, foreign and crafted files): damage, not a bug.
_UNREADABLE_WEIGHTS = (pickle.UnpicklingError, RuntimeError, EOFError, KeyError, ValueError, OSError)


def load_weights(model: BaseAlgorithm, path: str | Path) -> None:
    """Copy weights written by :func:`save_weights` into ``model`` (nothing is unpickled).

    Only reading the file and checking that what it holds fits the model can fail as damage;
    copying checked tensors in is SB3's and torch's code, and what it raises propagates as is.

    :raises CheckpointError: if the file is not such a file or does not fit the model.
    """
    try:
        payload = th.load(path, map_location=get_device(model.device), weights_only=True)
    except _UNREADABLE_WEIGHTS as error:
        raise CheckpointError(f"{path} does not hold this model's weights: {_first_line(error)}") from error
    problem = _misfit(model, payload)
    if problem is not None:
        raise CheckpointError(f"{path} does not hold this model's weights: {problem}")
    model.set_parameters(payload["parameters"], exact_match=True, device=model.device)
    with th.no_grad():
        for name, tensor in _variables(model).items():
            tensor.copy_(payload["variables"][name])


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _misfit(model: BaseAlgorithm, payload: Any) -> str | None:
    """What in a loaded weights file does not fit ``model`` (``None``: it fits).

    The checks are those under which ``set_parameters`` and ``Tensor.copy_`` cannot refuse the
    file: the same modules and optimizers, each module's tensors by name and shape, each
    optimizer's parameter groups and state by size, the same loose tensors by shape.
    """
    if not isinstance(payload, dict) or set(payload) != {"parameters", "variables"}:
        return "not a table of parameters and variables"
    parameters, variables = payload["parameters"], payload["variables"]
    if not isinstance(parameters, dict) or not isinstance(variables, dict):
        return "its parameters and variables are not tables"
    expected = model.get_parameters()
    if set(parameters) != set(expected):
        return f"it holds {sorted(map(str, parameters))}, the model {sorted(expected)}"
    for name, own in expected.items():
        is_optimizer = isinstance(recursive_getattr(model, name), th.optim.Optimizer)
        problem = (_optimizer_misfit if is_optimizer else _module_misfit)(own, parameters[name])
        if problem is not None:
            return f"{name}: {problem}"
    own_variables = _variables(model)
    if set(variables) != set(own_variables):
        return f"its variables are {sorted(map(str, variables))}, the model's {sorted(own_variables)}"
    for name, tensor in own_variables.items():
        if not isinstance(variables[name], th.Tensor) or variables[name].shape != tensor.shape:
            return f"{name} is not a tensor of shape {list(tensor.shape)}"
    return None


def _module_misfit(own: dict[str, th.Tensor], stored: Any) -> str | None:
    if not isinstance(stored, dict) or set(stored) != set(own):
        return "other tensors than the model's"
    for key, tensor in own.items():
        if not isinstance(stored[key], th.Tensor) or stored[key].shape != tensor.shape:
            return f"{key} is not a tensor of shape {list(tensor.shape)}"
    return None


def _optimizer_misfit(own: dict[str, Any], stored: Any) -> str | None:
    if not isinstance(stored, dict) or set(stored) != {"state", "param_groups"}:
        return "not an optimizer's state"
    groups, state = stored["param_groups"], stored["state"]
    if not isinstance(groups, list) or not all(
        isinstance(group, dict) and isinstance(group.get("params"), list) for group in groups
    ):
        return "its parameter groups are not a list of tables with params"
    sizes = [len(group["params"]) for group in own["param_groups"]]
    if [len(group["params"]) for group in groups] != sizes:
        return f"parameter groups of {sizes} parameters expected"
    known = {index for group in groups for index in group["params"]}
    if not isinstance(state, dict) or not set(state) <= known:
        return "its state is not one table per parameter"
    if not all(isinstance(entry, dict) for entry in state.values()):
        return "its state is not one table per parameter"
    return None


def training_state(model: BaseAlgorithm) -> dict[str, Any]:
    """The counters and schedules of :data:`TRAINING_STATE`, SB3's episode statistics, and the
    waypoint planner's (its REINFORCE baseline's window)."""
    state = {name: getattr(model, name) for name in TRAINING_STATE if hasattr(model, name)}
    state["ep_info_buffer"] = [dict(info) for info in (model.ep_info_buffer or [])]
    state["ep_success_buffer"] = [bool(success) for success in (model.ep_success_buffer or [])]
    rollout = getattr(model, "_waypoint_rollout", None)
    if rollout is not None:
        state["waypoint_statistics"] = rollout.statistics()
    return json.loads(json.dumps(state, default=float))


def restore_training_state(model: BaseAlgorithm, state: dict[str, Any]) -> None:
    """Set the attributes :func:`training_state` recorded (only those, and only numbers)."""
    for name in TRAINING_STATE:
        if name in state and hasattr(model, name):
            setattr(model, name, type(getattr(model, name))(state[name]))
    window = model._stats_window_size
    model.ep_info_buffer = deque(state.get("ep_info_buffer", []), maxlen=window)
    model.ep_success_buffer = deque(state.get("ep_success_buffer", []), maxlen=window)
    rollout = getattr(model, "_waypoint_rollout", None)
    if rollout is not None:
        rollout.restore_statistics(state.get("waypoint_statistics", {}))


# -- writing, checking and choosing checkpoints --------------------------------------------------


def save_checkpoint(
    model: BaseAlgorithm,
    run: RunFolder | str | Path,
    low_level_steps: int,
    state: dict[str, Any],
    keep: int = 2,
    run_id: str | None = None,
    milestone: bool = False,
) -> Checkpoint:
    """Write a complete checkpoint for ``low_level_steps`` and point ``latest.json`` at it.

    :param model: the algorithm (its replay buffer is saved too when it has one)
    :param run: the run folder
    :param low_level_steps: the step count the checkpoint is named after
    :param state: counters to restore on resume (JSON-serialisable); the model's own counters
        (:func:`training_state`) are added
    :param keep: how many of the newest intact checkpoints to keep (older ones are deleted;
        milestones are never deleted)
    :param run_id: the run's identity (from its ``config.json``)
    :param milestone: keep this checkpoint whatever ``keep`` says
    :return: the checkpoint
    """
    if keep < 1:
        raise RunError(f"keep must be at least 1, got {keep}")
    run = run if isinstance(run, RunFolder) else RunFolder(run)
    run.checkpoints_dir.mkdir(parents=True, exist_ok=True)
    final = run.checkpoint(low_level_steps)
    if final.path.is_dir() and run.latest_name() == final.name:
        # No env step since this checkpoint (e.g. the periodic one at the budget, then the final
        # one): the model is the same, and deleting the folder latest.json points to is unsafe.
        return final
    staging = run.staging_checkpoint(low_level_steps)
    shutil.rmtree(staging.path, ignore_errors=True)
    staging.path.mkdir()
    save_weights(model, staging.weights)
    files = [staging.weights]
    if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
        save_replay_buffer(model.replay_buffer, staging.replay_buffer)
        files.append(staging.replay_buffer)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "run_id": run_id,
        "low_level_steps": low_level_steps,
        "milestone": milestone,
        "model": training_state(model),
        **state,
        "files": {path.name: sha256(path) for path in files},
    }
    payload["checksum"] = _content_checksum(payload)
    staging.state.write_text(json.dumps(payload, indent=2, default=str))
    shutil.rmtree(final.path, ignore_errors=True)
    os.replace(staging.path, final.path)
    write_json_atomic(run.latest_pointer, {"checkpoint": final.name})
    _rotate(run, keep, run_id, final)
    return final


def _rotate(run: RunFolder, keep: int, run_id: str | None, newest: Checkpoint) -> None:
    """Keep the newest ``keep`` intact checkpoints and every milestone; delete the rest.

    Only the checkpoints up to the ``keep``-th intact one are checked (``newest``, just written,
    counts as intact); older ones are deleted unless their state marks them a milestone, so a
    save hashes at most ``keep - 1`` older checkpoints whatever the number of milestones. An older
    milestone loses its replay buffer (:func:`_drop_replay_buffer`): it serves ``hytl-eval`` and
    ``hytl-explain``, which read only the weights, and a run resumes from its newest checkpoints.
    """
    intact = 0
    for checkpoint in reversed(run.checkpoints()):
        if intact >= keep:
            state = _milestone_state(checkpoint)
            if state is None:
                shutil.rmtree(checkpoint.path, ignore_errors=True)
            elif checkpoint.replay_buffer.exists():
                _drop_replay_buffer(checkpoint, state)
            continue
        if checkpoint != newest:
            try:
                validate_checkpoint(checkpoint.path, run_id)
            except CheckpointError:
                continue  # damaged: it does not count, and readers skip it
        intact += 1


def _milestone_state(checkpoint: Checkpoint) -> dict[str, Any] | None:
    """The state of a checkpoint that is a milestone (``None``: not one, or unreadable)."""
    try:
        state = read_json_table(checkpoint.state, CheckpointError)
    except (CheckpointError, OSError):
        return None
    return state if state.get("milestone") is True else None


def _drop_replay_buffer(checkpoint: Checkpoint, state: dict[str, Any]) -> None:
    """Delete a milestone's replay buffer; its ``state.json`` then lists only the weights.

    The new state is written before the buffer goes, so the checkpoint is intact at every moment
    (a buffer left by a kill is a file no checksum lists, deleted at the next rotation).
    """
    if state.get("checksum") != _content_checksum(state):
        return  # damaged: a new checksum would make it pass for intact
    files = state.get("files")
    if isinstance(files, dict) and checkpoint.replay_buffer.name in files:
        reduced = {key: value for key, value in state.items() if key != "checksum"}
        reduced["files"] = {
            name: digest for name, digest in files.items() if name != checkpoint.replay_buffer.name
        }
        reduced["checksum"] = _content_checksum(reduced)
        write_json_atomic(checkpoint.state, reduced)
    checkpoint.replay_buffer.unlink(missing_ok=True)


def validate_checkpoint(folder: str | Path, run_id: str | None = None) -> dict[str, Any]:
    """Check that ``folder`` is an intact checkpoint of this tool (of the run ``run_id``).

    :return: its state
    :raises CheckpointError: naming what is missing or wrong.
    """
    checkpoint = Checkpoint(Path(folder))
    if not checkpoint.path.is_dir() or not checkpoint.state.is_file():
        raise CheckpointError(f"{checkpoint.path} is not a checkpoint: it has no state.json")
    state = read_json_table(checkpoint.state, CheckpointError)
    found = state.get("format")
    if found != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{checkpoint.path} is a foreign checkpoint: format {found!r}, expected {CHECKPOINT_FORMAT!r}"
        )
    if state.get("checksum") != _content_checksum(state):
        raise CheckpointError(f"{checkpoint.state} is corrupt: its content does not match its checksum")
    if run_id is not None and state.get("run_id") != run_id:
        raise CheckpointError(f"{checkpoint.path} belongs to another run (run id {state.get('run_id')!r})")
    _check_counters(checkpoint, state)
    files = state.get("files")
    if not isinstance(files, dict) or checkpoint.weights.name not in files:
        raise CheckpointError(f"{checkpoint.state} lists no weights file")
    for name, digest in files.items():
        path = checkpoint.path / str(name)
        if Path(str(name)).name != name or not path.is_file():
            raise CheckpointError(f"{checkpoint.path} is missing {name}")
        if sha256(path) != digest:
            raise CheckpointError(f"{path} is corrupt or was replaced: its SHA-256 does not match state.json")
    return state


def _check_counters(checkpoint: Checkpoint, state: dict[str, Any]) -> None:
    def count(value: Any, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_COUNT:
            raise CheckpointError(f"{checkpoint.state}: {what} is {value!r}, not a count")
        return value

    steps = count(state.get("low_level_steps"), "low_level_steps")
    if checkpoint.name != f"step_{steps:09d}":
        raise CheckpointError(
            f"{checkpoint.state} records {steps} low-level steps, not those of {checkpoint.name}"
        )
    counters = state.get("counters", {})
    model = state.get("model", {})
    if not isinstance(counters, dict) or not isinstance(model, dict):
        raise CheckpointError(f"{checkpoint.state}: counters and model must be tables")
    for name in ("low_level_steps", "primitive_calls", "episodes"):
        if name in counters:
            count(counters[name], f"counters.{name}")
    if counters.get("low_level_steps", steps) != steps:
        raise CheckpointError(f"{checkpoint.state}: its counters disagree with its step count")
    for name in ("num_timesteps", "_n_updates", "_episode_num", "num_low_level_steps"):
        if name in model:
            count(model[name], f"model.{name}")
    if model.get("num_low_level_steps", steps) != steps:
        raise CheckpointError(
            f"{checkpoint.state}: its model's low-level step count disagrees with its step count"
        )
    for name in ("_current_progress_remaining", "_low_level_steps_to_train"):
        value = model.get(name, 0.0)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise CheckpointError(f"{checkpoint.state}: model.{name} is {value!r}, not a finite number")


def _candidates(run: RunFolder) -> list[Checkpoint]:
    """The run's checkpoints newest first, ``latest.json``'s first when it names one of them."""
    found = list(reversed(run.checkpoints()))
    name = run.latest_name()
    if name is not None:  # a name of none of them (e.g. outside the run) changes nothing
        pointed = [checkpoint for checkpoint in found if checkpoint.name == name]
        found = pointed + [checkpoint for checkpoint in found if checkpoint.name != name]
    return found


def newest_intact(
    run: RunFolder | str | Path,
    run_id: str | None = None,
    on_skip: OnSkip | None = None,
    load: Callable[[Checkpoint, dict[str, Any]], Any] | None = None,
) -> tuple[Checkpoint, dict[str, Any]]:
    """The newest intact checkpoint of a run and its state.

    ``latest.json`` names the newest one; when it is missing, damaged or points elsewhere, the
    run's own ``checkpoints/`` folder is scanned. A checkpoint that fails its checks (or whose
    ``load`` raises :class:`CheckpointError`) is passed over and reported to ``on_skip``.

    :raises CheckpointError: if none is intact, with each one's reason.
    """
    run = run if isinstance(run, RunFolder) else RunFolder(run)
    reasons = []
    for checkpoint in _candidates(run):
        try:
            state = validate_checkpoint(checkpoint.path, run_id)
            if load is not None:
                load(checkpoint, state)
            return checkpoint, state
        except CheckpointError as error:
            reasons.append(f"{checkpoint.name}: {error}")
            if on_skip is not None:
                on_skip(checkpoint, error)
    if not reasons:
        raise CheckpointError(f"{str(run.path)!r} has no checkpoint")
    raise CheckpointError(f"{run} has no intact checkpoint ({'; '.join(reasons)})")


def load_checkpoint(
    model: BaseAlgorithm, checkpoint: Checkpoint, state: dict[str, Any], replay_buffer: bool = True
) -> None:
    """Copy a validated checkpoint's weights and counters, and its buffer, into ``model``.

    :param replay_buffer: load the replay buffer too (training); ``False`` for evaluation
    :raises CheckpointError: if a file does not fit the model, or the buffer is missing or holds
        a non-finite number
    """
    load_weights(model, checkpoint.weights)
    # A checkpoint written before the model counted its low-level steps has them as its step count.
    restore_training_state(model, {"num_low_level_steps": state["low_level_steps"], **state.get("model", {})})
    if not replay_buffer or not isinstance(model, OffPolicyAlgorithm):
        return
    if checkpoint.replay_buffer.name not in state.get("files", {}):
        raise CheckpointError(f"{checkpoint.path} has no replay buffer")
    load_replay_buffer(model, checkpoint.replay_buffer)


def remove_staging(run: RunFolder) -> list[Path]:
    """Delete what a killed write left behind (staging checkpoints and temporary files)."""

    # the names of RunFolder.staging_checkpoint and RunFolder.temporary (and write_json_atomic)
    folders = [folder for folder in (run.checkpoints_dir, run.path) if folder.is_dir()]
    leftovers = [
        path for folder in folders for path in folder.iterdir() if path.name.startswith((".step_", ".tmp_"))
    ]
    for path in leftovers:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return leftovers


def checkpoint_for(run: RunFolder, checkpoint: str, interval: int | None = None) -> Checkpoint:
    """The checkpoint a user names: a checkpoint's name, a step count or a checkpoint folder.

    ``step_000045003`` (a name the run's ``checkpoints/`` lists) and ``45003`` name the same
    checkpoint. A step count that no checkpoint is named after, such as ``10000``, names the
    first checkpoint written once the run had reached it, if that came within ``interval``
    low-level steps (the run's checkpoint interval): step counts are never round, since a
    primitive overshoots the interval. Anything else is a path to a checkpoint folder.

    :raises RunError: listing the run's checkpoints when there is no such checkpoint
    """
    name = checkpoint.strip()
    digits = name.removeprefix(RunFolder.CHECKPOINT_PREFIX)
    if digits.isdigit():
        steps = int(digits)
        chosen = run.checkpoint(steps)
        if not chosen.path.is_dir() and name.isdigit() and interval is not None:
            later = [found for found in run.checkpoints() if (found.low_level_steps or -1) >= steps]
            if later and later[0].low_level_steps < steps + interval:
                chosen = later[0]
        folder = chosen.path
    else:
        folder = Path(name)
    if folder.is_dir():
        return Checkpoint(folder)
    available = [found.name for found in run.checkpoints()]
    raise RunError(
        f"no checkpoint {checkpoint!r} in {run}; its checkpoints: {', '.join(available) or 'none'} "
        "(give a name, its step count, or a checkpoint folder)"
    )
