"""Fixed token vocabularies: formulas as padded arrays of integer ids, in prefix order."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hytl_envs.ltl.formula import (
    AND,
    EVENTUALLY,
    FALSE,
    FALSE_OP,
    MAX_DEPTH,
    NEXT,
    NOT,
    OR,
    PROP_OP,
    TRUE,
    TRUE_OP,
    UNTIL,
    Formula,
    Prop,
    build,
)

#: Token id of padding: token rows end in pads, and encoders mask them.
PAD = 0

#: Operator tokens of the co-safe fragment, in id order (ids 1…6), then the constants (7, 8).
OPERATOR_TOKENS: tuple[str, ...] = (NOT, NEXT, EVENTUALLY, UNTIL, AND, OR)
CONSTANT_TOKENS: tuple[str, ...] = (TRUE_OP, FALSE_OP)
#: Number of operands of every operator token (constants and propositions have none).
OPERATOR_ARITY: dict[str, int] = {NOT: 1, NEXT: 1, EVENTUALLY: 1, UNTIL: 2, AND: 2, OR: 2}


class Vocabulary:
    """A fixed mapping between formula tokens and integer ids.

    Ids are stable across runs and saved models: ``0`` is padding, ``1…6`` the operators
    ``not next eventually until and or``, ``7``/``8`` the constants ``True``/``False``, then the
    propositions in the order given. A proposition is one token however long its name
    (``reach_grasp`` is never split).

    :param propositions: the task's proposition names, in a fixed order.
    :raises ValueError: on an invalid or repeated name.
    """

    def __init__(self, propositions: Sequence[str]) -> None:
        if isinstance(propositions, str):
            raise ValueError(f"propositions must be a sequence of names, got the string {propositions!r}")
        names = tuple(propositions)
        for name in names:
            Prop(name)  # validates the name
        if len(set(names)) != len(names):
            repeated = sorted({name for name in names if names.count(name) > 1})
            raise ValueError(f"repeated proposition(s) {repeated} in the vocabulary")
        self.propositions: tuple[str, ...] = names
        #: Token text of every id (``"<pad>"`` for 0), e.g. for heatmap labels.
        self.tokens: tuple[str, ...] = ("<pad>", *OPERATOR_TOKENS, *CONSTANT_TOKENS, *names)
        self._operator_ids = {op: index + 1 for index, op in enumerate(OPERATOR_TOKENS)}
        self._constant_ids = {TRUE_OP: 7, FALSE_OP: 8}
        self._proposition_ids = {name: index + 9 for index, name in enumerate(names)}
        self._arity = np.zeros(len(self.tokens), dtype=np.int64)
        for op, index in self._operator_ids.items():
            self._arity[index] = OPERATOR_ARITY[op]

    def __len__(self) -> int:
        """Number of ids, padding included (an embedding table needs this many rows)."""
        return len(self.tokens)

    def __repr__(self) -> str:
        return f"Vocabulary({list(self.propositions)!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Vocabulary) and other.propositions == self.propositions

    def __hash__(self) -> int:
        return hash(self.propositions)

    @property
    def arities(self) -> np.ndarray:
        """Number of operands of every id (0 for padding, constants and propositions)."""
        return self._arity.copy()

    def tokenize(self, formula: Formula) -> list[int]:
        """The ids of ``formula`` in prefix order (n-ary ``&``/``|``: ``n − 1`` operator tokens, then the operands)."""
        unknown = sorted(formula.propositions - self._proposition_ids.keys())
        if unknown:
            raise ValueError(
                f"proposition(s) {unknown} of '{formula}' are not in the vocabulary; "
                f"known propositions: {', '.join(self.propositions)}"
            )
        ids: list[int] = []
        for node in formula.walk():
            if node.op == PROP_OP:
                ids.append(self._proposition_ids[node.name])  # type: ignore[index]
            elif node.op in self._constant_ids:
                ids.append(self._constant_ids[node.op])
            elif node.op in (AND, OR):
                ids.extend([self._operator_ids[node.op]] * (len(node.args) - 1))
            elif node.op in self._operator_ids:
                ids.append(self._operator_ids[node.op])
            else:
                raise ValueError(f"'{node}' has no token: only co-safe formulas can be encoded")
        return ids

    def encode(self, formula: Formula, max_len: int, dtype: np.typing.DTypeLike = np.int16) -> np.ndarray:
        """``formula`` as a padded id array of length ``max_len``.

        :raises ValueError: if the formula has more than ``max_len`` tokens or a proposition
            outside the vocabulary (naming it).
        """
        ids = self.tokenize(formula)
        if len(ids) > max_len:
            raise ValueError(f"formula '{formula}' has {len(ids)} tokens, more than max_len={max_len}")
        encoded = np.zeros(max_len, dtype=dtype)
        encoded[: len(ids)] = ids
        return encoded

    def decode(self, ids: Sequence[int] | np.ndarray) -> Formula:
        """The formula of a (padded) id sequence; the inverse of :meth:`encode`.

        Ids are integers: Python or numpy integers (the env's observation is ``int16``), or
        floats holding an exact integer (``9.0``), since an observation may have passed through a
        wrapper that casts it to float. Anything else is refused rather than truncated: ``9.7``,
        ``True``, NaN, infinities, ``None``, strings, and integers outside ``0…len(self) - 1``.

        :raises ValueError: on a malformed or unknown id (naming its position and value), a
            truncated sequence, or tokens after the formula.
        """
        raw = (
            ids.reshape(-1).tolist()
            if isinstance(ids, np.ndarray)
            else np.asarray(ids, dtype=object).reshape(-1).tolist()
        )
        values = [self._checked_id(value, position) for position, value in enumerate(raw)]
        length = len(values)
        while length and values[length - 1] == PAD:
            length -= 1
        if length == 0:
            raise ValueError("cannot decode an empty (all-padding) token sequence")
        # Build bottom-up from the right: a prefix expression read backwards is postfix. The loop
        # never recurses; a node deeper than MAX_DEPTH is refused as it is built.
        stack: list[Formula] = []
        ops_by_id = {index: op for op, index in self._operator_ids.items()}
        props_by_id = {index: name for name, index in self._proposition_ids.items()}
        for position in range(length - 1, -1, -1):
            token = values[position]
            if token in ops_by_id:
                op = ops_by_id[token]
                arity = OPERATOR_ARITY[op]
                if len(stack) < arity:
                    raise ValueError(f"operator '{op}' at position {position} is missing operands")
                operands = [stack.pop() for _ in range(arity)]
                try:
                    stack.append(build(op, *operands))  # Formula refuses a node beyond MAX_DEPTH
                except ValueError:
                    raise ValueError(
                        f"token sequence nests deeper than {MAX_DEPTH} levels (hytl_envs.ltl.MAX_DEPTH) "
                        f"at position {position}"
                    ) from None
            elif token == 7:
                stack.append(TRUE)
            elif token == 8:
                stack.append(FALSE)
            elif token in props_by_id:
                stack.append(Prop(props_by_id[token]))
            else:  # padding inside the sequence: _checked_id refused every other unknown id
                raise ValueError(
                    f"padding (id {token}) inside the token sequence at position {position}; "
                    f"formula ids are 1…{len(self) - 1}"
                )
        if len(stack) != 1:
            raise ValueError(f"token sequence holds {len(stack)} formulas, not one: {values[:length]}")
        return stack[0]

    def _checked_id(self, value: object, position: int) -> int:
        """``value`` as a token id, or ``ValueError`` naming ``position`` and ``value``."""
        if isinstance(value, np.generic):
            value = value.item()  # numpy scalars as Python ones (np.bool_ as bool: refused)
        if isinstance(value, int) and not isinstance(value, bool):
            token = value
        elif isinstance(value, float) and math.isfinite(value) and value.is_integer():
            token = int(value)
        else:
            raise ValueError(
                f"token id at position {position} is {value!r}: ids are integers 0…{len(self) - 1}"
            )
        if not 0 <= token < len(self):
            raise ValueError(
                f"unknown token id {value!r} at position {position}; ids are 0 (padding) and 1…{len(self) - 1}"
            )
        return token


__all__ = ["CONSTANT_TOKENS", "OPERATOR_ARITY", "OPERATOR_TOKENS", "PAD", "Vocabulary"]
