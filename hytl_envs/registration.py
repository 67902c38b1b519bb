"""Gymnasium registration of the HyTL task ids, read from the task declarations.

Every entry comes from :data:`hytl_envs.tasks.TASKS`; entry points are strings, so registering
imports no robosuite. Each task has two ids:

- ``HyTL-<Task>-v0``: the hybrid action ``Tuple(Discrete(5), Box(-1, 1, (8,)))``;
- ``HyTL-<Task>-Flat-v0``: the same env class built with ``action_space="flat"``, which takes
  the flat ``Box(-1, 1, (13,))`` action itself (:mod:`hytl_envs.actions`), for tools that take
  an id and a ``Box`` action (SB3's algorithms and ``check_env``, RL Baselines3 Zoo, torchrl's
  ``GymEnv``, Tianshou, CleanRL-style loops). No wrapper is involved: ``env.unwrapped`` has the
  ``Box`` action space too, as libraries that read it (Tianshou) need.
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Mapping
from typing import Any

import gymnasium
from gymnasium.envs.registration import load_env_creator

from hytl_envs.tasks import TASKS

#: id -> entry point of every task in the suite (the hybrid-action ids).
ENV_IDS: dict[str, str] = {env_id: task.entry_point for env_id, task in TASKS.items()}

#: Largest shaped task reward ``r_env`` of each task, used to normalise learning curves.
MAX_TASK_REWARD: dict[str, float] = {env_id: task.max_task_reward for env_id, task in TASKS.items()}

#: The constructor arguments that make a flat id of a hybrid one, as ``env.spec.kwargs`` records them.
FLAT_ACTION_KWARGS: dict[str, Any] = {"action_space": "flat"}


def flat_id(env_id: str) -> str:
    """The flat-action id of a task id: ``HyTL-Lift-v0`` → ``HyTL-Lift-Flat-v0``."""
    name, version = env_id.rsplit("-", 1)
    return f"{name}-Flat-{version}"


#: flat-action id -> the task's hybrid-action id.
FLAT_ENV_IDS: dict[str, str] = {flat_id(env_id): env_id for env_id in TASKS}


def register_envs() -> None:
    """Register every HyTL id, hybrid and flat, with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
        if flat_id(env_id) not in gymnasium.registry:
            gymnasium.register(id=flat_id(env_id), entry_point=entry_point, kwargs=dict(FLAT_ACTION_KWARGS))


def env_kwarg_names(env_id: str) -> tuple[str, ...]:
    """The keyword arguments ``gymnasium.make(env_id, ...)`` takes for a HyTL id (hybrid or flat):
    the env class's constructor arguments, then ``gymnasium.make``'s own.

    Reads the class's signature (importing its module, hence robosuite) without building it.

    :raises ValueError: for an id that is not a HyTL id
    """
    parameters = inspect.signature(_env_class(env_id)).parameters.values()
    own = [p.name for p in parameters if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    made = [
        p.name
        for p in inspect.signature(gymnasium.make).parameters.values()
        if p.name not in ("id", "kwargs")
    ]
    return tuple(own + [name for name in made if name not in own])


def env_kwarg_types(env_id: str) -> dict[str, Any]:
    """The declared type of every keyword argument of :func:`env_kwarg_names` (the env class's
    annotations, then ``gymnasium.make``'s), e.g. ``bool`` for ``terminate_on_success``.

    For command lines and config readers that turn text into values by type; the env checks
    the values it is given itself. Reads the class without building it.

    :raises ValueError: for an id that is not a HyTL id
    """
    names = env_kwarg_names(env_id)
    hints = {
        **typing.get_type_hints(gymnasium.make),
        **typing.get_type_hints(_env_class(env_id).__init__),
    }
    return {name: hints.get(name, Any) for name in names}


def _env_class(env_id: str) -> Any:
    """The class a HyTL id (hybrid or flat) builds, imported but not built.

    :raises ValueError: for an id that is not a HyTL id
    """
    hybrid_id = FLAT_ENV_IDS.get(env_id, env_id)
    if hybrid_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; valid ids: {', '.join([*ENV_IDS, *FLAT_ENV_IDS])}")
    return load_env_creator(ENV_IDS[hybrid_id])


def check_env_kwargs(env_id: str, kwargs: Mapping[str, Any]) -> None:
    """Refuse keyword arguments the env of ``env_id`` does not take, before any env is built.

    A misspelt name (``ltll``) otherwise surfaces only once robosuite has been imported and the
    model built, as Gymnasium's wrapped ``TypeError``.

    :raises ValueError: naming the unknown arguments and listing the valid ones
    """
    names = env_kwarg_names(env_id)
    unknown = [name for name in kwargs if name not in names]
    if unknown:
        raise ValueError(
            f"{env_id} takes no argument {', '.join(map(repr, unknown))}; valid: {', '.join(names)}"
        )
