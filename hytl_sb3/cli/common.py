"""What the command-line tools share: the run folder, env construction and model loading.

A run folder (``RUN_DIR``) written by ``hytl-train`` holds::

    config.json          the resolved configuration, package versions, seed and command line
    logs/session_K/      SB3's progress.csv and TensorBoard events of each (resumed) session
    evaluations.csv      the periodic deterministic evaluations (low-level steps on the x-axis)
    checkpoints/         atomic checkpoints (see hytl_sb3.checkpoints)
    final_model.zip      the model at the end of training
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import platform
import signal
import sys
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import hytl_envs
from hytl_envs.registration import ENV_IDS
from hytl_sb3.presets import PRESETS, MethodPreset, flatten_env

CONFIG_FILE = "config.json"
FINAL_MODEL = "final_model.zip"
EVALUATIONS = "evaluations.csv"
#: Packages whose versions are saved with every run.
VERSIONED_PACKAGES = (
    "hytl",
    "stable-baselines3",
    "sb3-contrib",
    "gymnasium",
    "robosuite",
    "mujoco",
    "torch",
    "numpy",
)


class UsageError(ValueError):
    """A command-line mistake: printed as one line, exit status 2."""


def check_env_id(env_id: str) -> str:
    """The env id, or a :class:`UsageError` listing the valid ones."""
    if env_id not in ENV_IDS:
        raise UsageError(f"unknown env id {env_id!r}; valid ids: {', '.join(ENV_IDS)}")
    return env_id


def check_preset(name: str) -> MethodPreset:
    """The preset of that name, or a :class:`UsageError` listing the valid ones."""
    if name not in PRESETS:
        raise UsageError(f"unknown --algo {name!r}; valid presets: {', '.join(PRESETS)}")
    return PRESETS[name]


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a run depends on, and Python's."""
    versions = {"python": platform.python_version()}
    for package in VERSIONED_PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def _make_flat_env(
    env_id: str, primitives: tuple[str, ...] | None, env_kwargs: dict[str, Any], ignore_sigint: bool
) -> gymnasium.Env:
    if ignore_sigint:
        # Worker processes leave Ctrl-C to the trainer, which checkpoints and closes them.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    hytl_envs.register_envs()
    return Monitor(
        flatten_env(gymnasium.make(env_id, **env_kwargs), primitives), info_keywords=("is_success",)
    )


def make_vec_env(
    env_id: str,
    preset: MethodPreset,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    vec_env: str = "auto",
) -> VecEnv:
    """``n_envs`` flattened, monitored copies of a task, in one process or in subprocesses.

    :param vec_env: ``"dummy"``, ``"subproc"`` or ``"auto"`` (subprocesses when ``n_envs > 1``)
    """
    if vec_env not in ("auto", "dummy", "subproc"):
        raise UsageError(f"unknown --vec-env {vec_env!r}; valid: auto, dummy, subproc")
    use_subprocesses = vec_env == "subproc" or (vec_env == "auto" and n_envs > 1)
    factory: Callable[[], gymnasium.Env] = functools.partial(
        _make_flat_env, env_id, preset.primitives, dict(env_kwargs or {}), use_subprocesses
    )
    env: VecEnv = SubprocVecEnv([factory] * n_envs) if use_subprocesses else DummyVecEnv([factory] * n_envs)
    if seed is not None:
        env.seed(seed)
    return env


def preset_to_json(preset: MethodPreset) -> dict[str, Any]:
    """A preset as JSON-friendly values (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(preset)))


def preset_from_json(values: dict[str, Any]) -> MethodPreset:
    """The inverse of :func:`preset_to_json` (lists become the tuples the fields declare)."""
    from hytl_sb3.config import coerce, field_types

    types = field_types(MethodPreset)
    unknown = sorted(set(values) - set(types))
    if unknown:
        raise ValueError(f"run configuration has unknown preset field(s) {unknown}")
    return MethodPreset(**{name: coerce(value, types[name], name) for name, value in values.items()})


def write_run_config(run_dir: Path, config: dict[str, Any]) -> None:
    from hytl_sb3.checkpoints import write_json_atomic

    write_json_atomic(run_dir / CONFIG_FILE, config)


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """The ``config.json`` of a run folder, or a :class:`UsageError` saying what is wrong."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise UsageError(f"{str(run_dir)!r} is not a run folder of hytl-train (no {CONFIG_FILE})")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise UsageError(f"{path} is corrupt: {error}") from error


def read_evaluations(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The columns of a run's ``evaluations.csv`` as float arrays (empty when there is none)."""
    path = Path(run_dir) / EVALUATIONS
    if not path.is_file():
        return {}
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {}
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


def model_path(run_dir: str | Path, checkpoint: str | None = None) -> Path:
    """The model file of a run: the final model, else the latest checkpoint, or ``checkpoint``.

    :param checkpoint: a checkpoint folder or model file, or a step count of a checkpoint
    """
    from hytl_sb3.checkpoints import CheckpointError, latest_checkpoint, validate_checkpoint

    run_dir = Path(run_dir)
    if checkpoint is not None:
        candidate = Path(checkpoint)
        if checkpoint.isdigit():
            candidate = run_dir / "checkpoints" / f"step_{int(checkpoint):09d}"
        if candidate.is_file():
            return candidate
        try:
            return validate_checkpoint(candidate) / "model.zip"
        except CheckpointError as error:
            available = sorted(path.name for path in (run_dir / "checkpoints").glob("step_*"))
            raise UsageError(f"{error}; checkpoints of this run: {', '.join(available) or 'none'}") from error
    if (run_dir / FINAL_MODEL).is_file():
        return run_dir / FINAL_MODEL
    try:
        return latest_checkpoint(run_dir) / "model.zip"
    except CheckpointError as error:
        raise UsageError(f"{run_dir} has neither {FINAL_MODEL} nor a checkpoint: {error}") from error


def console_entry(run: Callable[[Sequence[str] | None], Any]) -> Callable[[Sequence[str] | None], None]:
    """The console-script ``main`` of a tool: ``run(argv)``, a :class:`UsageError` as exit status 2."""

    def main(argv: Sequence[str] | None = None) -> None:
        try:
            run(argv)
        except UsageError as error:
            fail(str(error))

    main.__doc__ = f"Console entry point of {run.__module__}."
    return main


def fail(message: str) -> None:
    """Print a one-line error to stderr and exit with status 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)
