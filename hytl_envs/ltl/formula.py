"""Immutable sc-LTL formulas: the syntax tree, its printed and tuple forms, the co-safety check.

A :class:`Formula` is a node with an operator (``op``), operands (``args``) and, for a
proposition, a ``name``. No formula nests deeper than :data:`MAX_DEPTH` operator levels: every
node is checked as it is built, so whatever can be built can also be printed, compared,
progressed, converted to NNF and pickled without reaching Python's recursion limit. ``&`` and ``|`` are n-ary: nested conjunctions (disjunctions) are
flattened when built and their operands kept in a canonical order, so ``a & b`` and ``b & a``
are the same formula and print the same. Nothing else is rewritten on construction; the
simplifications of progression live in :mod:`hytl_envs.ltl.progression`.
"""

from __future__ import annotations

import re
import reprlib
from collections.abc import Iterable, Iterator
from typing import Any

#: Regular expression a proposition name must match.
PROPOSITION_PATTERN = re.compile(r"[a-z][a-z0-9_]*")

#: Names that are constants in the infix syntax, so cannot be propositions.
RESERVED_NAMES = frozenset({"true", "false"})

#: The deepest a formula may nest (:attr:`Formula.depth`): building a deeper node raises
#: ``ValueError``. The recursive walks (printing, ``==``, NNF, progression, pickling, parsing
#: the printed text) take at most a few Python frames per level, so at this depth they stay
#: well inside Python's default recursion limit of 1000.
MAX_DEPTH = 64

# Operator names, as used in the prefix-tuple form of LTL2Action and HyTL.
TRUE_OP, FALSE_OP, PROP_OP = "True", "False", "prop"
NOT, NEXT, EVENTUALLY, ALWAYS = "not", "next", "eventually", "always"
AND, OR, UNTIL = "and", "or", "until"

UNARY_OPS = (NOT, NEXT, EVENTUALLY, ALWAYS)
BINARY_OPS = (UNTIL, AND, OR)

#: Infix symbol of every operator.
SYMBOLS = {NOT: "!", NEXT: "X", EVENTUALLY: "F", ALWAYS: "G", UNTIL: "U", AND: "&", OR: "|"}

# Binding strength used by the printer: tighter binds higher.
_PRECEDENCE = {OR: 1, AND: 2, UNTIL: 3, NOT: 4, NEXT: 4, EVENTUALLY: 4, ALWAYS: 4}
_ATOM_PRECEDENCE = 5


class Formula:
    """An immutable, hashable sc-LTL formula.

    Build formulas with :func:`hytl_envs.ltl.parse`, :meth:`from_tuple` or the factories
    (:func:`Prop`, :func:`Not`, :func:`Next`, :func:`Eventually`, :func:`Until`, :func:`And`,
    :func:`Or`). Two formulas are ``==`` when their trees are equal (conjunctions and
    disjunctions compare as ordered canonically).

    :ivar op: ``"True"``, ``"False"``, ``"prop"`` or one of the operator names
        ``not next eventually always until and or``.
    :ivar args: the operands (empty for constants and propositions).
    :ivar name: the proposition's name (``None`` for every other node).
    :raises ValueError: when the node would nest deeper than :data:`MAX_DEPTH`.
    """

    __slots__ = ("_depth", "_hash", "_size", "_str", "args", "name", "op")

    op: str
    args: tuple[Formula, ...]
    name: str | None

    def __init__(self, op: str, args: tuple[Formula, ...] = (), name: str | None = None) -> None:
        depth = 1 + max(arg._depth for arg in args) if args else 0
        if depth > MAX_DEPTH:
            raise ValueError(f"formula nests deeper than {MAX_DEPTH} levels (hytl_envs.ltl.MAX_DEPTH)")
        object.__setattr__(self, "_depth", depth)
        object.__setattr__(self, "op", op)
        object.__setattr__(self, "args", args)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "_hash", hash((op, name, args)))
        object.__setattr__(self, "_str", None)
        object.__setattr__(self, "_size", None)

    # -- value semantics -------------------------------------------------------------------
    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("Formula is immutable")

    def __delattr__(self, key: str) -> None:
        raise AttributeError("Formula is immutable")

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if not isinstance(other, Formula) or self._hash != other._hash:
            return False
        return self.op == other.op and self.name == other.name and self.args == other.args

    def __reduce__(self) -> tuple[Any, ...]:
        # Node by node: the tuple form nests an n-ary & or | n - 1 levels deep.
        return (Formula, (self.op, self.args, self.name))

    def __repr__(self) -> str:
        return f"Formula({str(self)!r})"

    def __str__(self) -> str:
        if self._str is None:
            object.__setattr__(self, "_str", _to_infix(self))
        return self._str

    # -- structure --------------------------------------------------------------------------
    @property
    def propositions(self) -> frozenset[str]:
        """The names of every proposition that occurs in the formula."""
        return frozenset(node.name for node in self.walk() if node.op == PROP_OP)  # type: ignore[misc]

    @property
    def size(self) -> int:
        """Number of tokens of the formula in prefix order (n-ary ``&``/``|`` count n − 1 times)."""
        if self._size is None:
            extra = sum(len(node.args) - 2 for node in self.walk() if node.op in (AND, OR))
            object.__setattr__(self, "_size", sum(1 for _ in self.walk()) + extra)
        return self._size

    @property
    def depth(self) -> int:
        """Operator levels of the tree: 0 for a proposition or constant, ``1 + max(operand
        depths)`` otherwise (an n-ary ``&``/``|`` is one level); at most :data:`MAX_DEPTH`."""
        return self._depth

    @property
    def is_constant(self) -> bool:
        """Whether the formula is ``true`` or ``false``."""
        return self.op in (TRUE_OP, FALSE_OP)

    def walk(self) -> Iterator[Formula]:
        """Yield every node of the tree in prefix (pre-order) order."""
        stack = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.args))

    # -- tuple form ---------------------------------------------------------------------------
    def to_tuple(self) -> str | tuple[Any, ...]:
        """The prefix-tuple form of LTL2Action and HyTL.

        Propositions are strings, constants ``'True'``/``'False'``, operators tuples such as
        ``('eventually', ('and', 'a', ('eventually', 'b')))``. n-ary ``and``/``or`` become
        right-nested binary tuples.
        """
        if self.op in (TRUE_OP, FALSE_OP):
            return self.op
        if self.op == PROP_OP:
            return self.name  # type: ignore[return-value]
        if self.op in (AND, OR):
            folded: Any = self.args[-1].to_tuple()
            for operand in reversed(self.args[:-1]):
                folded = (self.op, operand.to_tuple(), folded)
            return folded
        return (self.op, *(arg.to_tuple() for arg in self.args))

    @classmethod
    def from_tuple(cls, value: Any, co_safe: bool = True) -> Formula:
        """Build a formula from its prefix-tuple form (see :meth:`to_tuple`).

        :param value: a proposition name, ``'True'``/``'False'``, or a tuple
            ``(operator, operand, ...)``.
        :param co_safe: refuse formulas outside the co-safe fragment (see :func:`check_co_safe`).
        :raises ValueError: on an unknown operator, a wrong number of operands, an invalid
            proposition name, a non-co-safe formula, or tuples nesting deeper than
            ``MAX_DEPTH`` (a right-nested chain of ``&`` or ``|`` pairs, as :meth:`to_tuple`
            writes an n-ary one, counts as one level).
        """
        formula = _from_tuple(value, depth=0)
        if co_safe:
            check_co_safe(formula)
        return formula


def _from_tuple(value: Any, depth: int) -> Formula:
    if depth > MAX_DEPTH:
        raise ValueError(f"formula nests deeper than {MAX_DEPTH} levels (hytl_envs.ltl.MAX_DEPTH)")
    if isinstance(value, str):
        if value in ("True", "true"):
            return TRUE
        if value in ("False", "false"):
            return FALSE
        return Prop(value)
    if not isinstance(value, tuple | list) or not value:
        raise ValueError(
            f"expected a proposition name or an (operator, operand, ...) tuple, got {reprlib.repr(value)}"
        )
    op, *operands = value
    if op in UNARY_OPS:
        arity = 1
    elif op in BINARY_OPS:
        arity = 2
    else:
        known = ", ".join(UNARY_OPS + BINARY_OPS)
        raise ValueError(
            f"unknown operator {reprlib.repr(op)} in {reprlib.repr(value)}; known operators: {known}"
        )
    if len(operands) != arity and not (op in (AND, OR) and len(operands) >= 2):
        raise ValueError(
            f"operator {op!r} takes {arity} operand(s), got {len(operands)} in {reprlib.repr(value)}"
        )
    if op in (AND, OR):
        # to_tuple folds an n-ary & (|) into right-nested pairs: one level, unfolded in a loop.
        *operands, rest = operands
        while isinstance(rest, tuple | list) and len(rest) == 3 and rest[0] == op:
            operands.append(rest[1])
            rest = rest[2]
        operands.append(rest)
    args = [_from_tuple(operand, depth + 1) for operand in operands]
    return _FACTORIES[op](*args)


# -- factories ---------------------------------------------------------------------------------
def Prop(name: str) -> Formula:
    """The atomic proposition ``name`` (``[a-z][a-z0-9_]*``, not ``true``/``false``)."""
    if not isinstance(name, str) or not PROPOSITION_PATTERN.fullmatch(name) or name in RESERVED_NAMES:
        raise ValueError(
            f"invalid proposition name {name!r}: propositions match [a-z][a-z0-9_]* and are not 'true'/'false'"
        )
    return Formula(PROP_OP, (), name)


def Not(operand: Formula) -> Formula:
    """``!operand``."""
    return Formula(NOT, (operand,))


def Next(operand: Formula) -> Formula:
    """``X operand``."""
    return Formula(NEXT, (operand,))


def Eventually(operand: Formula) -> Formula:
    """``F operand``."""
    return Formula(EVENTUALLY, (operand,))


def Always(operand: Formula) -> Formula:
    """``G operand`` (representable so it can be named in errors; never co-safe)."""
    return Formula(ALWAYS, (operand,))


def Until(left: Formula, right: Formula) -> Formula:
    """``left U right``."""
    return Formula(UNTIL, (left, right))


def _nary(op: str, operands: Iterable[Formula]) -> Formula:
    flat: list[Formula] = []
    for operand in operands:
        if operand.op == op:
            flat.extend(operand.args)
        else:
            flat.append(operand)
    if len(flat) < 2:
        raise ValueError(f"'{op}' needs at least two operands")
    return Formula(op, tuple(sorted(flat, key=canonical_key)))


_KIND_RANK = {TRUE_OP: 0, FALSE_OP: 0, PROP_OP: 1, NOT: 1, NEXT: 2, EVENTUALLY: 2, ALWAYS: 2, UNTIL: 3}


def canonical_key(formula: Formula) -> tuple[int, int, str]:
    """Sort key of ``&``/``|`` operands: literals first, then temporal formulas, smaller first.

    ``F(a & F b)`` rather than ``F(F b & a)``: the order reads like the instruction.
    """
    return (_KIND_RANK.get(formula.op, 4), formula.size, str(formula))


def And(*operands: Formula) -> Formula:
    """The conjunction of two or more formulas (flattened, operands in canonical order)."""
    return _nary(AND, operands)


def Or(*operands: Formula) -> Formula:
    """The disjunction of two or more formulas (flattened, operands in canonical order)."""
    return _nary(OR, operands)


_FACTORIES = {NOT: Not, NEXT: Next, EVENTUALLY: Eventually, ALWAYS: Always, UNTIL: Until, AND: And, OR: Or}


def build(op: str, *operands: Formula) -> Formula:
    """The node ``op(operands...)`` for an operator name such as ``"until"`` (structural, no simplification)."""
    if op not in _FACTORIES:
        raise ValueError(f"unknown operator {op!r}; known operators: {', '.join(_FACTORIES)}")
    return _FACTORIES[op](*operands)


#: The constant ``true``.
TRUE = Formula(TRUE_OP)
#: The constant ``false``.
FALSE = Formula(FALSE_OP)


# -- co-safety ----------------------------------------------------------------------------------
def check_co_safe(formula: Formula) -> Formula:
    """Return ``formula`` if it lies in the co-safe fragment, else raise ``ValueError``.

    The fragment is negation normal form without ``G``: ``!`` may only stand on a
    proposition. Use :func:`to_nnf` first to push negations inward where that is possible.

    :raises ValueError: naming the offending subformula.
    """
    for node in formula.walk():
        if node.op == ALWAYS:
            raise ValueError(
                f"'{node}' is not co-safe: G (always) cannot be satisfied by a finite trace; "
                f"in formula '{formula}'"
            )
        if node.op == NOT and node.args[0].op != PROP_OP:
            raise ValueError(
                f"'{node}' is not co-safe: '!' may only negate a proposition; in formula '{formula}'"
            )
    return formula


def to_nnf(formula: Formula) -> Formula:
    """Push negations down to the propositions where the result stays co-safe.

    ``!true = false``, ``!!x = x``, ``!(x & y) = !x | !y``, ``!(x | y) = !x & !y``,
    ``!X x = X !x``. A negated ``F``, ``G`` or ``U`` has no co-safe equivalent and is left
    in place for :func:`check_co_safe` to name.
    """
    return _nnf(formula, negate=False)


def _nnf(node: Formula, negate: bool) -> Formula:
    op = node.op
    if op == NOT:
        return _nnf(node.args[0], not negate)
    if op == TRUE_OP:
        return FALSE if negate else TRUE
    if op == FALSE_OP:
        return TRUE if negate else FALSE
    if op == PROP_OP:
        return Not(node) if negate else node
    if op in (AND, OR):
        flipped = {AND: OR, OR: AND}[op] if negate else op
        return _nary(flipped, (_nnf(arg, negate) for arg in node.args))
    if op == NEXT:
        return Next(_nnf(node.args[0], negate))
    rebuilt = _FACTORIES[op](*(_nnf(arg, False) for arg in node.args))
    return Not(rebuilt) if negate else rebuilt


# -- printing -----------------------------------------------------------------------------------
def _precedence(node: Formula) -> int:
    return _PRECEDENCE.get(node.op, _ATOM_PRECEDENCE)


def _wrap(node: Formula, parenthesise: bool) -> str:
    text = str(node)
    return f"({text})" if parenthesise else text


def _to_infix(node: Formula) -> str:
    op = node.op
    if op == TRUE_OP:
        return "true"
    if op == FALSE_OP:
        return "false"
    if op == PROP_OP:
        return node.name  # type: ignore[return-value]
    if op in UNARY_OPS:
        (operand,) = node.args
        if _precedence(operand) < _PRECEDENCE[op]:
            return f"{SYMBOLS[op]}({operand})"
        separator = "" if op == NOT else " "
        return f"{SYMBOLS[op]}{separator}{operand}"
    if op == UNTIL:
        left, right = node.args
        # U is right-associative: only a nested U on the left needs parentheses.
        return (
            f"{_wrap(left, _precedence(left) <= _PRECEDENCE[UNTIL])} U "
            f"{_wrap(right, _precedence(right) < _PRECEDENCE[UNTIL])}"
        )
    # & and |: parenthesise weaker operands and, for readability, an operand that is a U.
    return f" {SYMBOLS[op]} ".join(
        _wrap(arg, _precedence(arg) <= _PRECEDENCE[op] or arg.op == UNTIL) for arg in node.args
    )
