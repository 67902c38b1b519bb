"""Fixtures of the env tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest


@pytest.fixture(scope="session")
def make_robosuite_env() -> Callable[..., Any]:
    """The factory of stock robosuite tasks under the HyTL controller, reset
    (:func:`hytl_envs.simulation.fast_control.stock_robosuite_env`)."""
    pytest.importorskip("robosuite")
    from hytl_envs.simulation.fast_control import stock_robosuite_env

    return stock_robosuite_env
