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
* the score is the mean similarity over all unordered pairs of different sketches;
* only **successful** episodes have a task sketch: a failing episode's primitive sequence
  solves nothing, and scoring it would rate an untrained policy that repeats one primitive as
  highly compositional. With fewer than two successful episodes the score is undefined
  (``nan``; the tables show it as ``–``).

Two protocols use it. ``hytl-eval`` and the periodic evaluations (``evaluations.csv``) compare
the successful episodes of one evaluation of one model. The paper's protocol, which
``hytl-sweep``'s summary follows, compares *seeds*: each seed contributes the sketch of one
successful episode (the first) of its final evaluation, and the score is taken over those
sketches (see :mod:`hytl_sb3.sweep.summary`).

``hytl-plot`` and the sweep summary also report how fast a learning curve rises:
:func:`steps_to_fraction_of_final` (of the reward curve) and :func:`first_step_at_level` (of a
seed's success rate).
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
    """Mean pairwise :func:`sketch_similarity` of task sketches (of successful episodes only).

    :param sketches: one sketch per successful episode (or per seed); the caller leaves out
        failed episodes (see the module docstring)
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
) -> int | None:
    """The first evaluation step at which the smoothed curve reaches ``fraction`` of its final value.

    The curve is smoothed by :func:`smooth`; its final value is the last smoothed point. The
    answer is one of ``steps`` (the step of an evaluation, never an interpolated one): the first
    at which the curve is at least ``fraction · final``. A fraction of a final value that is
    zero or negative is no milestone (a curve at 0 reaches 90 % of 0 at once), so such a curve
    has none.

    :return: the step, or ``None`` for an empty curve, one that never rises (its smoothed final
        value is not above its first), one whose final value is not positive, or one that never
        reaches the threshold
    """
    steps = np.asarray(steps)
    smoothed = smooth(values, window)
    if smoothed.size == 0 or not smoothed[-1] > smoothed[0] or not smoothed[-1] > 0:
        return None
    reached = np.nonzero(smoothed >= fraction * smoothed[-1])[0]
    return int(steps[reached[0]]) if reached.size else None


def first_step_at_level(steps: np.ndarray, values: np.ndarray, level: float) -> int | None:
    """The step of the first evaluation whose value is at least ``level`` (unsmoothed), if any.

    Applied to one seed's success rate, this is its "steps to 0.5 success": one of ``steps``,
    never an interpolated step; ``None`` where no evaluation reached ``level``.
    """
    reached = np.flatnonzero(np.asarray(values, dtype=float) >= level)
    return int(np.asarray(steps)[reached[0]]) if reached.size else None
