"""Evaluation metrics of the paper: task-sketch compositionality and learning-curve summaries.

The compositionality score follows MAPLE's idea (how reusable the learned primitive sequence
is across episodes). Its exact definition is not published; this package reconstructs it
as follows:

* the **task sketch** of an evaluation episode is the sequence of primitive names it called,
  cut after the call at which the episode first succeeded;
* two sketches ``a`` and ``b`` have similarity ``1 − Lev(a, b) / max(|a|, |b|)``, where
  ``Lev`` is the Levenshtein (edit) distance with unit costs and an ``atomic`` call never
  matches anything (not even another ``atomic``: atomic moves carry no reusable structure);
  two empty sketches have similarity 1;
* the score is the mean similarity over all unordered pairs of different episodes.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

#: Primitives whose calls never match in a sketch comparison.
UNMATCHABLE = frozenset({"atomic"})


def levenshtein(a: Sequence[str], b: Sequence[str], unmatchable: frozenset[str] = UNMATCHABLE) -> int:
    """Edit distance between two sketches, with unit insert/delete/substitute costs.

    Two equal names cost 0 to align unless the name is in ``unmatchable``.
    """
    previous = list(range(len(b) + 1))
    for i, left in enumerate(a, start=1):
        current = [i]
        for j, right in enumerate(b, start=1):
            same = left == right and left not in unmatchable
            current.append(min(previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (0 if same else 1)))
        previous = current
    return previous[-1]


def sketch_similarity(a: Sequence[str], b: Sequence[str]) -> float:
    """``1 − Lev(a, b) / max(|a|, |b|)`` in [0, 1]; 1 for two empty sketches."""
    longest = max(len(a), len(b))
    return 1.0 if longest == 0 else 1.0 - levenshtein(a, b) / longest


def compositionality_score(sketches: Sequence[Sequence[str]]) -> float:
    """Mean pairwise :func:`sketch_similarity` of the sketches of different episodes.

    :return: the score in [0, 1], or ``nan`` with fewer than two sketches.
    """
    pairs = list(itertools.combinations(sketches, 2))
    if not pairs:
        return float("nan")
    return float(np.mean([sketch_similarity(a, b) for a, b in pairs]))


def cut_at_success(primitives: Sequence[str], successes: Sequence[bool]) -> list[str]:
    """The task sketch: the primitive names up to and including the first successful call."""
    for index, success in enumerate(successes):
        if success:
            return list(primitives[: index + 1])
    return list(primitives)


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what exists so far)."""
    values = np.asarray(values, dtype=float)
    if window <= 1 or values.size == 0:
        return values
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    counts = np.minimum(np.arange(1, values.size + 1), window)
    return (cumulative[1:] - cumulative[np.maximum(np.arange(1, values.size + 1) - window, 0)]) / counts


def steps_to_fraction_of_final(
    steps: np.ndarray, values: np.ndarray, fraction: float = 0.9, window: int = 5
) -> float:
    """First x at which the smoothed curve reaches ``fraction`` of its final (smoothed) value.

    The final value is the last point of the smoothed curve. ``nan`` for an empty curve.
    """
    steps = np.asarray(steps, dtype=float)
    smoothed = smooth(values, window)
    if smoothed.size == 0:
        return float("nan")
    final = smoothed[-1]
    threshold = fraction * final if final >= 0 else final / fraction
    reached = np.nonzero(smoothed >= threshold)[0]
    return float(steps[reached[0]]) if reached.size else float("nan")
