"""What the learning side reads from a HyTL env: one reader for every kind of env.

The HyTL envs declare their facts once (:class:`hytl_envs.env.HyTLEnv`: ``primitive_names``,
``vocabulary``, a task's ``discrete_entropy_factor``, the registered id in ``spec``);
:func:`env_facts` reads them from a plain env, any wrapper, a ``DummyVecEnv`` or a
``SubprocVecEnv`` alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from hytl_envs.ltl import Vocabulary


@dataclass(frozen=True)
class EnvFacts:
    """The facts of a HyTL env that the learning side reads.

    :param env_id: the registered id (``None`` for an env not made by ``gymnasium.make``)
    :param primitive_names: names of the primitives, in the order of the primitive scores
    :param vocabulary: the formula's token vocabulary (``None``: the env has no formula)
    :param discrete_entropy_factor: the task's second-phase factor of ``ln K`` in the discrete
        target entropy (MAPLE's, e.g. 0.375 for Peg Insertion); ``None``: the default
    :param time_feature: whether the state ends with the share of the time budget left (the
        env's ``time_feature``); ``None``: the env does not say
    """

    env_id: str | None
    primitive_names: tuple[str, ...]
    vocabulary: Vocabulary | None
    discrete_entropy_factor: float | None
    time_feature: bool | None = None

    @property
    def num_primitives(self) -> int:
        """``K``, the number of primitive scores at the start of a flattened hybrid action."""
        return len(self.primitive_names)

    @property
    def token_arities(self) -> list[int]:
        """Number of operands of every token id of the vocabulary (0 for pad and propositions)."""
        if self.vocabulary is None:
            raise ValueError("the env has no vocabulary: its observation holds no formula")
        return [int(arity) for arity in self.vocabulary.arities]


def env_facts(env: gymnasium.Env | VecEnv) -> EnvFacts:
    """The :class:`EnvFacts` of a (wrapped, vectorised) HyTL env; a VecEnv is read at env 0.

    :raises ValueError: for an env without ``primitive_names`` (not a HyTL env)
    """
    names = _read(env, "primitive_names")
    if names is None:
        raise ValueError(
            "the env has no primitive_names: make_model needs a HyTL env (hytl_envs), "
            "HybridSAC a HyTL env or an explicit num_primitives"
        )
    spec = _read(env, "spec")
    factor = _read(env, "discrete_entropy_factor")
    return EnvFacts(
        env_id=None if spec is None else spec.id,
        primitive_names=tuple(names),
        vocabulary=_read(env, "vocabulary"),
        discrete_entropy_factor=None if factor is None else float(factor),
        time_feature=_read(env, "time_feature"),
    )


#: MAPLE's discrete entropy scales ``(start, end)``: ``H̄_k = scale · ln K`` before/after the switch.
MAPLE_DISCRETE_ENTROPY_SCALES = (0.97, 0.5)


def task_discrete_entropy_scales(env: gymnasium.Env | VecEnv | None) -> tuple[float, float]:
    """MAPLE's scales, the second replaced by the env's ``discrete_entropy_factor`` if it has one.

    Any env (or none) is accepted: one that declares no factor gets MAPLE's scales.
    """
    start, end = MAPLE_DISCRETE_ENTROPY_SCALES
    factor = None if env is None else _read(env, "discrete_entropy_factor")
    return (start, end if factor is None else float(factor))


def allowed_primitive_names(
    env: gymnasium.Env | VecEnv | None, allowed_mask: np.ndarray
) -> list[tuple[int, str]]:
    """``(index, name)`` of each primitive ``allowed_mask`` allows (``primitive<k>`` where the env
    has no names)."""
    names = env_facts(env).primitive_names if env is not None else ()
    allowed = np.flatnonzero(allowed_mask)
    return [(int(k), names[k] if k < len(names) else f"primitive{k}") for k in allowed]


def _read(env: gymnasium.Env | VecEnv, name: str) -> Any:
    """An attribute of the env or of one of its wrappers, ``None`` where none has it.

    A VecEnv is asked with ``has_attr`` first: ``get_attr`` of a missing attribute kills a
    ``SubprocVecEnv`` worker. Both go through ``gymnasium.Env.get_wrapper_attr``, as here.
    """
    if isinstance(env, VecEnv):
        return env.get_attr(name, indices=[0])[0] if env.has_attr(name) else None
    try:
        return env.get_wrapper_attr(name)
    except AttributeError:
        return None
