"""Checks of the values handed to the HyTL envs: constructor settings and actions.

A NaN reward weight or a string where a number belongs would otherwise flow on silently (NaN
rewards in a replay buffer, ``"maybe"`` read as true) or fail deep inside robosuite or numpy
with a message that names neither the argument nor what it should be. These checks are cheap and
run first.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Integral, Real
from types import MappingProxyType
from typing import Any

import numpy as np

#: The default of :func:`check_settings`' groups: no settings.
_NONE: Mapping[str, Any] = MappingProxyType({})


def check_settings(
    *,
    finite: Mapping[str, Any] = _NONE,
    positive: Mapping[str, Any] = _NONE,
    counts: Mapping[str, Any] = _NONE,
    flags: Mapping[str, Any] = _NONE,
    texts: Mapping[str, Any] = _NONE,
    seeds: Mapping[str, Any] = _NONE,
    choices: Mapping[str, tuple[Any, Sequence[Any]]] = _NONE,
) -> None:
    """Check constructor settings by type, given by name.

    Args:
        finite: settings that must be finite real numbers (``bool`` is not one).
        positive: settings that must be finite real numbers above 0.
        counts: settings that must be positive integers (``bool`` is not one).
        flags: settings that must be ``True`` or ``False`` (a numpy bool too; not ``1`` or
            ``"yes"``, which would otherwise read as true).
        texts: settings that must be text (``str``).
        seeds: settings that must be ``None`` or a non-negative integer.
        choices: settings that must be one of a few values: ``name -> (value, the valid values)``.

    Raises:
        ValueError: one line naming the first setting that is not what it must be, what it must
            be, and its value.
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
    for name, value in flags.items():
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {value!r}")
    for name, value in texts.items():
        if not isinstance(value, str):
            raise ValueError(f"{name} must be text (a str), got {value!r}")
    for name, value in seeds.items():
        if value is not None and (isinstance(value, bool) or not isinstance(value, Integral) or value < 0):
            raise ValueError(f"{name} must be None or a non-negative integer, got {value!r}")
    for name, (value, valid) in choices.items():
        # By type first: numpy's == compares element-wise, and 0 == False.
        if not any(isinstance(value, type(option)) and value == option for option in valid):
            raise ValueError(f"{name} must be one of {', '.join(map(repr, valid))}, got {value!r}")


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
