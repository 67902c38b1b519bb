"""Settings of models small enough to learn in a test: tiny networks and a short warm-up.

``tests/`` is on ``sys.path`` (see :mod:`file_modules`), so a test module imports this as
``from small_models import small_model_settings``.
"""

from __future__ import annotations

from typing import Any

#: A Transformer of one block, 16 wide.
TINY_TRANSFORMER = {"d_model": 16, "n_heads": 2, "n_layers": 1, "dim_feedforward": 32}


def small_model_settings(**overrides: Any) -> dict[str, Any]:
    """``make_model`` overrides: batch 32, a 40-call warm-up, a 1000-row buffer, 32×32 networks and
    :data:`TINY_TRANSFORMER`, then ``overrides``."""
    return {
        "batch_size": 32,
        "learning_starts": 40,
        "buffer_size": 1_000,
        "net_arch": (32, 32),
        "transformer_kwargs": dict(TINY_TRANSFORMER),
        **overrides,
    }
