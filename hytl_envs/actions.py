"""The two forms of a HyTL action: the hybrid ``Tuple`` and the flat ``Box``, and the conversions.

- hybrid: ``Tuple(Discrete(K), Box(-1, 1, (P,), float32))`` = ``Tuple(Discrete(5), Box(-1, 1, (8,)))``,
  the primitive index and its padded parameters (:mod:`hytl_envs.primitives`);
- flat: ``Box(-1, 1, (K + P,), float32)`` = ``Box(-1, 1, (13,))``, the first K values are primitive
  scores whose argmax picks the primitive (a random sample of the box picks primitives uniformly),
  the remaining P values are its parameters. SB3's algorithms and most RL libraries take only
  this form.

An env built with ``action_space="flat"`` (the ``HyTL-<Task>-Flat-v0`` ids) takes the flat form
itself; :class:`hytl_envs.wrappers.FlattenHybridAction` turns a hybrid env into one that does
(and may restrict the primitives the argmax picks from). Both convert with :func:`unflatten_action`.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from gymnasium import spaces

from hytl_envs.primitives import NUM_PRIMITIVES, PARAM_DIM
from hytl_envs.validation import real_array

#: The forms an env's action can take (``HyTLEnv(action_space=...)``).
ActionForm = Literal["hybrid", "flat"]
#: Every primitive index, in one-hot order: the argmax of a flat action picks from all of them.
ALL_PRIMITIVES = np.arange(NUM_PRIMITIVES)


def hybrid_action_space() -> spaces.Tuple:
    """A new ``Tuple(Discrete(5), Box(-1, 1, (8,), float32))`` (spaces carry their own random generator)."""
    return spaces.Tuple((spaces.Discrete(NUM_PRIMITIVES), spaces.Box(-1.0, 1.0, (PARAM_DIM,), np.float32)))


def flat_action_space() -> spaces.Box:
    """A new ``Box(-1, 1, (13,), float32)``."""
    return spaces.Box(-1.0, 1.0, (NUM_PRIMITIVES + PARAM_DIM,), np.float32)


def unflatten_action(action: Any, allowed: np.ndarray = ALL_PRIMITIVES) -> tuple[int, np.ndarray]:
    """The hybrid action of a flat one: the allowed primitive of highest score, and the parameters.

    Args:
        action: 13 real numbers, the primitive scores then the parameters (outside [-1, 1] is
            the hybrid action's to clip).
        allowed: the primitive indices the argmax may pick, sorted (default: all).

    Raises:
        ValueError: for values that are not real numbers (strings, complex numbers, ``None``...),
            a shape other than ``(13,)`` or NaN/infinite values, naming the flat action space.
    """
    flat = real_array(action)
    if flat is None:
        raise ValueError(
            f"action values are not real numbers: expected an action in {flat_action_space()}, got {action!r}"
        )
    if flat.shape != (NUM_PRIMITIVES + PARAM_DIM,):
        raise ValueError(f"bad action shape {flat.shape}; expected an action in {flat_action_space()}")
    if not np.all(np.isfinite(flat)):
        raise ValueError(f"actions must be finite, got {flat}")
    scores = flat[:NUM_PRIMITIVES]
    primitive = int(allowed[np.argmax(scores[allowed])])
    return primitive, flat[NUM_PRIMITIVES:].astype(np.float32)


def flatten_action(hybrid_action: tuple[int, np.ndarray]) -> np.ndarray:
    """The flat action of a hybrid one (``+1`` at the primitive's score, ``-1`` at the others),
    e.g. of ``env.unwrapped.encode_action(...)`` or a scripted policy's action, for a flat env."""
    primitive, params = hybrid_action
    flat = np.full(NUM_PRIMITIVES + PARAM_DIM, -1.0, dtype=np.float32)
    flat[NUM_PRIMITIVES:] = params
    flat[int(primitive)] = 1.0
    return flat
