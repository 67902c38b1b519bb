"""The vector envs of a run: flattened, monitored copies of a HyTL task."""

from __future__ import annotations

import functools
import signal
import typing
from collections.abc import Callable
from typing import Any

import gymnasium
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import hytl_envs
from hytl_envs.logs import quiet_robosuite, robosuite_is_quiet
from hytl_envs.registration import check_env_kwargs
from hytl_sb3.presets import MethodPreset, flatten_env
from hytl_sb3.runs.folder import RunError
from hytl_sb3.runs.options import VecEnvKind, check_env_id

VEC_ENV_KINDS = typing.get_args(VecEnvKind)


def _make_flat_env(
    env_id: str,
    primitives: tuple[str, ...] | None,
    env_kwargs: dict[str, Any],
    ignore_sigint: bool,
    quiet: bool,
) -> gymnasium.Env:
    if ignore_sigint:
        # Worker processes leave Ctrl-C to the trainer, which checkpoints and closes them.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    quiet_robosuite(verbose=not quiet)
    hytl_envs.register_envs()
    return Monitor(
        flatten_env(gymnasium.make(env_id, **env_kwargs), primitives), info_keywords=("is_success",)
    )


def _probe(env_id: str, env_kwargs: dict[str, Any]) -> None:
    """Build the env once in this process, so that its error is raised here."""
    try:
        gymnasium.make(env_id, **env_kwargs).close()
    except ValueError as error:
        raise RunError(f"cannot make {env_id} with env kwargs {env_kwargs}: {error}") from error


def make_vec_env(
    env_id: str,
    preset: MethodPreset,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    vec_env: str = "auto",
) -> VecEnv:
    """``n_envs`` flattened, monitored copies of a task, in one process or in subprocesses.

    :param env_id: a registered HyTL id (anything else is refused before Gymnasium sees it)
    :param vec_env: ``"dummy"``, ``"subproc"`` or ``"auto"`` (subprocesses when ``n_envs > 1``)
    :raises RunError: for an unknown env id or vector env kind, an env kwarg the task does not
        take (checked by name, before robosuite builds anything) or that a run sets itself
        (``action_space``: a run flattens the hybrid action), or one whose value it refuses (its
        ``ValueError``)
    """
    check_env_id(env_id)
    try:
        check_env_kwargs(env_id, env_kwargs or {})  # by name, before robosuite builds anything
    except ValueError as error:
        raise RunError(f"--env-kwarg: {error}") from error
    if "action_space" in (env_kwargs or {}):
        raise RunError(
            "--env-kwarg: a run sets action_space itself (it flattens the hybrid action, restricted "
            "to the preset's primitives); drop it"
        )
    if vec_env not in VEC_ENV_KINDS:
        raise RunError(f"unknown --vec-env {vec_env!r}; valid: {', '.join(VEC_ENV_KINDS)}")
    env_kwargs = dict(env_kwargs or {})
    use_subprocesses = vec_env == "subproc" or (vec_env == "auto" and n_envs > 1)
    factory: Callable[[], gymnasium.Env] = functools.partial(
        _make_flat_env,
        env_id,
        preset.primitives,
        env_kwargs,
        use_subprocesses,
        robosuite_is_quiet(),
    )
    try:
        env: VecEnv = (
            SubprocVecEnv([factory] * n_envs) if use_subprocesses else DummyVecEnv([factory] * n_envs)
        )
    except (EOFError, ConnectionError):
        # A worker died while building its env and the pipe broke: build one here, so that its
        # error is raised in this process (a refused value as a RunError, a bug as itself).
        if use_subprocesses:
            _probe(env_id, env_kwargs)
        raise
    except ValueError as error:  # a value the env refuses (hytl_envs.validation names it)
        raise RunError(f"cannot make {env_id} with env kwargs {env_kwargs}: {error}") from error
    if seed is not None:
        env.seed(seed)
    return env
