"""The one depth limit: every formula that can be built works; one level more is refused."""

from __future__ import annotations

import itertools
import pickle
import sys
from collections.abc import Callable

import pytest

from hytl_envs import ltl
from hytl_envs.ltl import MAX_DEPTH, Prop

A, B, C, D = (Prop(name) for name in "abcd")
LABEL_SETS = [frozenset(s) for r in range(5) for s in itertools.combinations("abcd", r)]

#: One level of each nesting pattern: wraps a formula in one (or, for the two-level patterns, two)
#: levels. Together they cover every operator and each way the printer parenthesises.
LEVELS: dict[str, Callable[[ltl.Formula, int], ltl.Formula]] = {
    "eventually": lambda inner, i: ltl.Eventually(inner),
    "next": lambda inner, i: ltl.Next(inner),
    "until right": lambda inner, i: ltl.Until((A, B)[i % 2], inner),
    "until left": lambda inner, i: ltl.Until(inner, (C, D)[i % 2]),
    "sequence": lambda inner, i: (
        ltl.Eventually(ltl.And((A, B, C)[i % 3], inner)) if i % 2 else ltl.And(D, inner)
    ),
    "until and": lambda inner, i: ltl.Until(A, inner) if i % 2 else ltl.And(ltl.Not(B), inner),
    "or and": lambda inner, i: ltl.Or(ltl.Not(A), inner) if i % 2 else ltl.And(B, ltl.Eventually(C), inner),
    "negated": lambda inner, i: ltl.Not(ltl.And(A, inner)) if i % 2 else ltl.Not(ltl.Or(ltl.Not(B), inner)),
}


def nested(pattern: str, depth: int) -> ltl.Formula:
    """``pattern`` repeated down to a literal, exactly ``depth`` levels deep."""
    for leaf in (A, ltl.Not(B), ltl.Eventually(ltl.Next(C))):  # a two-level step overshoots from some leaves
        formula, level = leaf, 0
        try:
            while formula.depth < depth:
                formula, level = LEVELS[pattern](formula, level), level + 1
        except ValueError:
            continue
        if formula.depth == depth:
            return formula
    raise AssertionError(f"no {pattern} formula of depth {depth}")


@pytest.mark.slow
@pytest.mark.parametrize("pattern", LEVELS)
def test_every_formula_at_the_limit_prints_compares_pickles_and_progresses(pattern: str) -> None:
    formula = nested(pattern, MAX_DEPTH)
    assert formula.depth == MAX_DEPTH
    # A margin for callers: all of it still works with a fifth of the default recursion limit used up.
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(limit - 200)
    try:
        text = str(formula)
        rebuilt = ltl.parse(text, co_safe=False)
        assert rebuilt == formula and rebuilt is not formula and str(rebuilt) == text
        assert pickle.loads(pickle.dumps(formula)) == formula
        assert ltl.Formula.from_tuple(formula.to_tuple(), co_safe=False) == formula
        nnf = ltl.to_nnf(formula)
        assert nnf.depth <= MAX_DEPTH
        assert pickle.loads(pickle.dumps(nnf)) == nnf
        if pattern == "negated":
            return  # not co-safe: progression refuses it
        refused = 0
        for trace in itertools.product(LABEL_SETS, repeat=2):
            state = formula
            for labels in trace:
                try:
                    state = ltl.progress(state, labels)
                except ValueError as error:  # progression grew past the limit: said so
                    assert f"deeper than {MAX_DEPTH} levels" in str(error)
                    refused += 1
                    break
                assert state.depth <= MAX_DEPTH
                assert pickle.loads(pickle.dumps(state)) == state
                assert ltl.parse(str(state)) == state
        if pattern in ("eventually", "next", "sequence"):
            assert refused == 0  # these never grow
    finally:
        sys.setrecursionlimit(limit)


@pytest.mark.parametrize("pattern", LEVELS)
def test_one_level_more_is_refused_by_every_constructor(pattern: str) -> None:
    at_limit = nested(pattern, MAX_DEPTH)
    for op, build in (
        ("eventually", ltl.Eventually),
        ("next", ltl.Next),
        ("not", ltl.Not),
        ("until", lambda f: ltl.Until(A, f)),
        ("and", lambda f: ltl.And(A, f)),
        ("or", lambda f: ltl.Or(A, f)),
    ):
        if op in ("and", "or") and at_limit.op == op:  # flattened into its own kind: no new level
            continue
        with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH} levels"):
            build(at_limit)


def test_deep_input_is_refused_by_parse_from_tuple_and_decode() -> None:
    with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH} levels"):
        ltl.parse("F " * (MAX_DEPTH + 1) + "a")
    assert ltl.parse("F " * MAX_DEPTH + "a").depth == MAX_DEPTH
    assert ltl.parse("(" * 70 + "a" + ")" * 70) == A  # parentheses are not levels
    for text in ["(" * 5000 + "a" + ")" * 5000, "X " * 5000 + "a"]:
        with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH} levels"):
            ltl.parse(text)
    deep: object = "a"
    for _ in range(MAX_DEPTH + 1):
        deep = ("next", deep)
    with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH} levels"):
        ltl.Formula.from_tuple(deep)
    vocab = ltl.Vocabulary(["a"])
    assert vocab.decode([2] * MAX_DEPTH + [9]).depth == MAX_DEPTH
    with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH} levels.*at position 0"):
        vocab.decode([2] * (MAX_DEPTH + 1) + [9])


def test_wide_conjunctions_are_one_level() -> None:
    names = [f"p{index}" for index in range(300)]
    wide = ltl.And(*(Prop(name) for name in names))
    assert wide.depth == 1
    assert ltl.Formula.from_tuple(wide.to_tuple()) == wide  # 299 nested pairs, one level
    assert pickle.loads(pickle.dumps(wide)) == wide
    vocab = ltl.Vocabulary(names)
    assert vocab.decode(vocab.encode(wide, 600)) == wide  # 299 "and" tokens, one level
    assert ltl.progress(ltl.Eventually(wide), set(names)) == ltl.TRUE
    assert ltl.progress(wide, set(names[1:])) == ltl.FALSE
