"""Wrappers around the HyTL envs (Gymnasium's wrapper API)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from hytl_envs.primitives import NUM_PRIMITIVES, PARAM_DIM, PRIMITIVE_NAMES
from hytl_envs.validation import real_array


class FlattenHybridAction(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
    """Flatten the hybrid action into ``Box(-1, 1, (K + P,) = (13,), float32)`` for SB3 & co.

    The first K = 5 values are primitive scores, the argmax picks the primitive (random
    samples of the box pick primitives uniformly); the remaining P = 8 values are its
    parameters. NaN or infinite values raise ``ValueError``, as do a wrong shape and values
    that are not real numbers (strings, complex numbers, ``None``...).

    Args:
        env: an env whose action space is ``Tuple(Discrete(5), Box(-1, 1, (8,)))``.
        primitives: the primitives the argmax may pick, by name (default: all). The SAC
            baseline uses ``("atomic",)``: the scores are then ignored and every action is an
            atomic step. The box keeps its 13 dimensions either way.
    """

    def __init__(self, env: gymnasium.Env, primitives: Sequence[str] | None = None) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self, primitives=primitives)
        gymnasium.ActionWrapper.__init__(self, env)
        expected = spaces.Tuple(
            (spaces.Discrete(NUM_PRIMITIVES), spaces.Box(-1.0, 1.0, (PARAM_DIM,), np.float32))
        )
        if env.action_space != expected:
            raise ValueError(f"FlattenHybridAction needs an action space {expected}, got {env.action_space}")
        names = PRIMITIVE_NAMES if primitives is None else tuple(primitives)
        unknown = [name for name in names if name not in PRIMITIVE_NAMES]
        if unknown or not names:
            raise ValueError(f"primitives must be a non-empty subset of {PRIMITIVE_NAMES}, got {names}")
        #: Indices of the primitives the argmax may pick, in one-hot order.
        self.allowed = np.array(sorted({PRIMITIVE_NAMES.index(name) for name in names}))
        self.action_space = spaces.Box(-1.0, 1.0, (NUM_PRIMITIVES + PARAM_DIM,), np.float32)

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        flat = real_array(action)
        if flat is None:
            raise ValueError(
                f"action values are not real numbers: expected an action in {self.action_space}, got {action!r}"
            )
        if flat.shape != self.action_space.shape:
            raise ValueError(f"bad action shape {flat.shape}; expected an action in {self.action_space}")
        if not np.all(np.isfinite(flat)):
            raise ValueError(f"actions must be finite, got {flat}")
        scores = flat[:NUM_PRIMITIVES]
        primitive = int(self.allowed[np.argmax(scores[self.allowed])])
        return primitive, flat[NUM_PRIMITIVES:].astype(np.float32)

    def flatten(self, hybrid_action: tuple[int, np.ndarray]) -> np.ndarray:
        """The flat action (one-hot scores and parameters) for a hybrid one, e.g. from
        ``env.unwrapped.encode_action``."""
        primitive, params = hybrid_action
        flat = np.zeros(self.action_space.shape, dtype=np.float32)
        flat[:NUM_PRIMITIVES] = -1.0
        flat[int(primitive)] = 1.0
        flat[NUM_PRIMITIVES:] = params
        return flat
