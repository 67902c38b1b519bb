"""Fixtures of the command-line tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def tiny() -> list[str]:
    """hytl-train options for small networks and budgets: the tests check the plumbing, not learning."""
    return [
        "--learning-starts", "10",
        "--batch-size", "32",
        "--buffer-size", "5000",
        "--net-arch", "32,32",
        "--transformer-kwargs", "{d_model: 16, n_heads: 2, n_layers: 1, dim_feedforward: 32}",
        "--eval-episodes", "1",
        "--no-progress",
    ]  # fmt: skip
