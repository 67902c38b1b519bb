"""Checks of the values handed to the HyTL envs: constructor settings and actions.

A NaN reward weight or a string where a number belongs would otherwise flow on silently (NaN
rewards in a replay buffer) or fail deep inside robosuite or numpy with a message that names
neither the argument nor what it should be. These checks are cheap and run first.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from numbers import Integral, Real
from typing import Any

import numpy as np


def check_settings(
    *, finite: Mapping[str, Any], positive: Mapping[str, Any], counts: Mapping[str, Any]
) -> None:
    """Check constructor settings, given by name.

    Args:
        finite: settings that must be finite real numbers.
        positive: settings that must be finite real numbers above 0.
        counts: settings that must be positive integers (``bool`` is not one).

    Raises:
        ValueError: naming the first setting that is not what it must be, and its value.
    """
    for name, value in {**finite, **positive}.items():
        if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
            raise ValueError(f"{name} must be a finite real number, got {value!r}")
    for name, value in positive.items():
        if value <= 0:
            raise ValueError(f"{name} must be above 0, got {value!r}")
    for name, value in counts.items():
        if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")


def real_array(value: Any) -> np.ndarray | None:
    """``value`` as a float64 array, or ``None`` where it is not an array of real numbers.

    Strings, complex numbers, booleans, mappings, ``None`` and ragged nestings are not; the
    shape is the caller's to check.
    """
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # a ragged nesting
        return None
    if array.dtype.kind not in "iuf":
        return None
    return array.astype(np.float64)
