"""Wrappers around the HyTL envs (Gymnasium's wrapper API)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

from hytl_envs.actions import flat_action_space, flatten_action, hybrid_action_space, unflatten_action
from hytl_envs.primitives import PRIMITIVE_NAMES


class FlattenHybridAction(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
    """Flatten the hybrid action into ``Box(-1, 1, (K + P,) = (13,), float32)`` for SB3 & co.

    The first K = 5 values are primitive scores, the argmax picks the primitive (random
    samples of the box pick primitives uniformly); the remaining P = 8 values are its
    parameters (:mod:`hytl_envs.actions`). NaN or infinite values raise ``ValueError``, as do a
    wrong shape and values that are not real numbers (strings, complex numbers, ``None``...).

    The ``HyTL-<Task>-Flat-v0`` ids need no wrapper: their env takes this flat action itself
    (``action_space="flat"``), so that ``env.unwrapped.action_space`` is the ``Box`` too. This
    wrapper is for a hybrid env at hand, and for restricting the primitives.

    Args:
        env: an env whose action space is ``Tuple(Discrete(5), Box(-1, 1, (8,)))``.
        primitives: the primitives the argmax may pick, by name (default: all). The SAC
            baseline uses ``("atomic",)``: the scores are then ignored and every action is an
            atomic step. The box keeps its 13 dimensions either way.
    """

    def __init__(self, env: gymnasium.Env, primitives: Sequence[str] | None = None) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self, primitives=primitives)
        gymnasium.ActionWrapper.__init__(self, env)
        expected = hybrid_action_space()
        if env.action_space != expected:
            raise ValueError(f"FlattenHybridAction needs an action space {expected}, got {env.action_space}")
        names = PRIMITIVE_NAMES if primitives is None else tuple(primitives)
        unknown = [name for name in names if name not in PRIMITIVE_NAMES]
        if unknown or not names:
            raise ValueError(f"primitives must be a non-empty subset of {PRIMITIVE_NAMES}, got {names}")
        #: Indices of the primitives the argmax may pick, in one-hot order.
        self.allowed = np.array(sorted({PRIMITIVE_NAMES.index(name) for name in names}))
        self.action_space = flat_action_space()

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        return unflatten_action(action, self.allowed)

    def flatten(self, hybrid_action: tuple[int, np.ndarray]) -> np.ndarray:
        """The flat action (one-hot scores and parameters) for a hybrid one, e.g. from
        ``env.unwrapped.encode_action`` (:func:`hytl_envs.actions.flatten_action`)."""
        return flatten_action(hybrid_action)
