"""Bacchus–Kabanza progression of sc-LTL formulas, with the simplification that keeps them small.

``progress(φ, σ)`` rewrites φ into the obligation the rest of the trace must satisfy once the
label set σ has been seen: σ₀σ₁… ⊨ φ iff σ₁σ₂… ⊨ progress(φ, σ₀). The result is simplified
bottom-up (constant folding, flattening, canonical operand order, idempotence, ``F``- and
``U``-absorption), so a sequence formula such as ``F(a & F(b & F c))`` only ever progresses to
its own suffixes: without absorption, progress(``F(a & F b)``, {a}) would be the equivalent but
larger ``F b | F(a & F b)``, and formulas would grow with every step.

Every rewrite is an equivalence under both the infinite-trace and the strong finite-trace
semantics, so a formula progresses to ``true`` exactly when the trace seen so far satisfies it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import lru_cache

from hytl_envs.ltl.formula import (
    AND,
    EVENTUALLY,
    FALSE,
    FALSE_OP,
    NEXT,
    NOT,
    OR,
    PROP_OP,
    TRUE,
    TRUE_OP,
    UNTIL,
    Formula,
    canonical_key,
    check_co_safe,
)


# -- simplifying constructors ---------------------------------------------------------------------
def make_not(operand: Formula) -> Formula:
    """``!operand`` with ``!true = false`` and ``!false = true`` (operand: a constant or proposition)."""
    if operand.op == TRUE_OP:
        return FALSE
    if operand.op == FALSE_OP:
        return TRUE
    return Formula(NOT, (operand,))


def make_next(operand: Formula) -> Formula:
    """``X operand`` with ``X true = true``, ``X false = false``."""
    return operand if operand.is_constant else Formula(NEXT, (operand,))


def make_eventually(operand: Formula) -> Formula:
    """``F operand`` with ``F true = true``, ``F false = false``, ``F F x = F x``."""
    if operand.is_constant or operand.op == EVENTUALLY:
        return operand
    return Formula(EVENTUALLY, (operand,))


def make_until(left: Formula, right: Formula) -> Formula:
    """``left U right`` with ``x U true = true``, ``x U false = false``, ``true U x = F x``,
    ``false U x = x`` and ``x U x = x``."""
    if right.is_constant:
        return right
    if left.op == TRUE_OP:
        return make_eventually(right)
    if left.op == FALSE_OP or left == right:
        return right
    return Formula(UNTIL, (left, right))


def _flatten(op: str, operands: Iterable[Formula]) -> list[Formula]:
    flat: list[Formula] = []
    for operand in operands:
        flat.extend(operand.args if operand.op == op else (operand,))
    return flat


def _is_complementary(operands: set[Formula]) -> bool:
    return any(operand.op == NOT and operand.args[0] in operands for operand in operands)


def make_and(operands: Iterable[Formula]) -> Formula:
    """The simplified conjunction of ``operands``.

    ``true`` operands drop out, ``false`` or ``p & !p`` make it ``false``, duplicates merge, and
    an operand implied by another one is absorbed (``F b & F(a & F b) = F(a & F b)``).
    """
    unique = set(_flatten(AND, operands))
    if FALSE in unique or _is_complementary(unique):
        return FALSE
    return _combine(AND, unique, TRUE, lambda operand, other: implies(other, operand))


def make_or(operands: Iterable[Formula]) -> Formula:
    """The simplified disjunction of ``operands``.

    ``false`` operands drop out, ``true`` makes it ``true``, duplicates merge, and an operand
    that implies another one is absorbed: ``x | F x = F x``, ``F(a & F y) | F y = F y``,
    ``y | x U y = x U y``.
    """
    unique = set(_flatten(OR, operands))
    if TRUE in unique:
        return TRUE
    return _combine(OR, unique, FALSE, implies)


def _combine(
    op: str, unique: set[Formula], identity: Formula, redundant: Callable[[Formula, Formula], bool]
) -> Formula:
    """The ``op`` node (``&`` or ``|``) of the operands in ``unique``, less its ``identity``
    element and less each operand for which ``redundant(operand, other)`` holds for another
    operand still kept.

    ``redundant`` is :func:`implies` (either way round), which can only hold between two
    constant-free formulas that share a proposition (see :func:`_constant_free_propositions`);
    so each operand is tested against the operands that share one of its propositions (and
    against those with a constant inside), not against all of them. On a conjunction of n
    independent subtasks that is n tests instead of n², with the same result.
    """
    unique.discard(identity)
    kept = sorted(unique, key=canonical_key)
    propositions = [_constant_free_propositions(operand) for operand in kept]
    sharing: dict[str, list[int]] = {}
    unindexed: list[int] = []  # operands with a constant inside: tested against every operand
    for index, names in enumerate(propositions):
        if names is None:
            unindexed.append(index)
        else:
            for name in names:
                sharing.setdefault(name, []).append(index)
    alive = [True] * len(kept)
    # Drop one operand at a time, in canonical order, so that of two equivalent operands one
    # always survives.
    for index, operand in enumerate(kept):
        names = propositions[index]
        if names is None:
            others: Iterable[int] = range(len(kept))
        else:
            others = {other for name in names for other in sharing[name]}.union(unindexed)
        if any(other != index and alive[other] and redundant(operand, kept[other]) for other in others):
            alive[index] = False
    kept = [operand for operand, keep in zip(kept, alive, strict=True) if keep]
    if not kept:
        return identity
    return kept[0] if len(kept) == 1 else Formula(op, tuple(kept))


@lru_cache(maxsize=65536)
def _constant_free_propositions(formula: Formula) -> frozenset[str] | None:
    """The propositions of ``formula``, or ``None`` when ``true`` or ``false`` occurs in it.

    :func:`implies` holds between two constant-free formulas only if they share a proposition:
    each of its rules either compares equal formulas or recurses into an operand of one side,
    and an operand of a constant-free formula is itself constant-free, never a constant.
    """
    if formula.op in (TRUE_OP, FALSE_OP):
        return None
    if formula.op == PROP_OP:
        return frozenset((formula.name,))  # type: ignore[arg-type]
    names: set[str] = set()
    for arg in formula.args:
        found = _constant_free_propositions(arg)
        if found is None:
            return None
        names |= found
    return frozenset(names)


@lru_cache(maxsize=65536)
def implies(premise: Formula, conclusion: Formula) -> bool:
    """A sound, syntactic test that ``premise`` implies ``conclusion`` (``False`` means "not shown").

    Valid on infinite traces and under the strong finite-trace semantics alike.
    """
    if premise == conclusion or conclusion.op == TRUE_OP or premise.op == FALSE_OP:
        return True
    if premise.op == AND and any(implies(arg, conclusion) for arg in premise.args):
        return True
    if premise.op == OR and all(implies(arg, conclusion) for arg in premise.args):
        return True
    if conclusion.op == AND and all(implies(premise, arg) for arg in conclusion.args):
        return True
    if conclusion.op == OR and any(implies(premise, arg) for arg in conclusion.args):
        return True
    if conclusion.op == EVENTUALLY:
        # x ⊨ F y when x ⊨ y; F x, X x and (z U x) all bring x about later, and F y then holds now.
        if implies(premise, conclusion.args[0]):
            return True
        if premise.op in (EVENTUALLY, NEXT) and implies(premise.args[0], conclusion):
            return True
        if premise.op == UNTIL and implies(premise.args[1], conclusion):
            return True
    if conclusion.op == UNTIL:
        left, right = conclusion.args
        if implies(premise, right):
            return True
        if premise.op == UNTIL and implies(premise.args[0], left) and implies(premise.args[1], right):
            return True
    return False


# -- simplification and progression -----------------------------------------------------------------
@lru_cache(maxsize=65536)
def simplify(formula: Formula) -> Formula:
    """Apply the simplification rules bottom-up; the result is equivalent to ``formula``."""
    op = formula.op
    if op in (TRUE_OP, FALSE_OP, PROP_OP):
        return formula
    args = [simplify(arg) for arg in formula.args]
    if op == NOT:
        return make_not(args[0]) if args[0].op in (TRUE_OP, FALSE_OP, PROP_OP) else Formula(NOT, (args[0],))
    if op == NEXT:
        return make_next(args[0])
    if op == EVENTUALLY:
        return make_eventually(args[0])
    if op == UNTIL:
        return make_until(args[0], args[1])
    if op == AND:
        return make_and(args)
    if op == OR:
        return make_or(args)
    return Formula(op, tuple(args))  # G is kept as is (it is refused by check_co_safe anyway)


def progress(formula: Formula, labels: Iterable[str]) -> Formula:
    """Progress a co-safe ``formula`` through one state whose true propositions are ``labels``.

    Membership is exact: the label ``reach_grasp`` does not make ``grasp`` true.

    :param formula: a co-safe formula (it is simplified first, so any co-safe input is fine).
    :param labels: the names of the propositions true in the new state.
    :return: the simplified progressed formula; ``TRUE`` once satisfied, ``FALSE`` once violated.
    :raises ValueError: if ``formula`` is not co-safe, or ``labels`` is a bare string.
    """
    if isinstance(labels, str):
        raise ValueError(f"labels must be a set of proposition names, got the string {labels!r}")
    return _progress_cached(formula, frozenset(labels))


@lru_cache(maxsize=65536)
def _progress_cached(formula: Formula, labels: frozenset[str]) -> Formula:
    check_co_safe(formula)
    return _progress(simplify(formula), labels)


def _progress(formula: Formula, labels: frozenset[str]) -> Formula:
    op = formula.op
    if op in (TRUE_OP, FALSE_OP):
        return formula
    if op == PROP_OP:
        return TRUE if formula.name in labels else FALSE
    if op == NOT:
        return FALSE if formula.args[0].name in labels else TRUE
    if op == AND:
        return make_and(_progress(arg, labels) for arg in formula.args)
    if op == OR:
        return make_or(_progress(arg, labels) for arg in formula.args)
    if op == NEXT:
        return formula.args[0]  # X φ progresses to φ itself, not to prog(φ)
    if op == EVENTUALLY:
        return make_or((_progress(formula.args[0], labels), formula))
    if op == UNTIL:
        left, right = formula.args
        return make_or((_progress(right, labels), make_and((_progress(left, labels), formula))))
    raise AssertionError(f"unreachable: {op!r} in a co-safe formula")
