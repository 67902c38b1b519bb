"""The infix syntax of sc-LTL formulas.

Grammar (tightest binding first: unary, ``U``, ``&``, ``|``; ``U`` is right-associative)::

    or     := and ('|' and)*
    and    := until ('&' until)*
    until  := unary ('U' until)?
    unary  := ('!' | 'X' | 'F' | 'G') unary | atom
    atom   := 'true' | 'false' | proposition | '(' or ')'

Propositions match ``[a-z][a-z0-9_]*``. Every error is a ``ValueError`` that names one
position (a 0-based character offset) and the token at fault, then shows the formula with a
caret under that position::

    ValueError: the '(' at position 1 is never closed: expected ')' before the end of the formula
      F(cube_grasped & F cube_lifted
       ^
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from hytl_envs.ltl.formula import (
    AND,
    FALSE,
    MAX_DEPTH,
    OR,
    PROPOSITION_PATTERN,
    SYMBOLS,
    TRUE,
    UNARY_OPS,
    UNTIL,
    Formula,
    Prop,
    build,
    check_co_safe,
    to_nnf,
)

#: The operator name of every infix symbol (``"F"``: ``"eventually"``).
_OPERATORS = {symbol: op for op, symbol in SYMBOLS.items()}
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_PUNCTUATION = frozenset("()!&|")
_SPACE = frozenset(" \t\r\n")
_OPERATOR_WORDS = frozenset({"X", "F", "G", "U"})
#: Python frames from one parenthesis to the next (parse_atom, parse_or, parse_operands,
#: parse_and, parse_operands, parse_until, parse_unary) and the most the parser may nest.
_PARENTHESIS_FRAMES = 7
_MAX_PARSER_FRAMES = 8 * MAX_DEPTH
#: The most characters of a formula an error shows (a window around the position beyond it).
_SHOWN_WIDTH = 80


def located_error(message: str, text: str, position: int) -> ValueError:
    """``message``, then the formula ``text`` with a caret under ``position`` (a window of it
    around the position, when it is long)."""
    shown = "".join(" " if char in _SPACE else char for char in text)  # one column per character
    start = 0
    if len(shown) > _SHOWN_WIDTH:
        start = min(max(position - _SHOWN_WIDTH // 2, 0), len(shown) - _SHOWN_WIDTH)
        end = start + _SHOWN_WIDTH
        shown = ("…" if start else "") + shown[start:end] + ("…" if end < len(text) else "")
        start -= 1 if start else 0
    return ValueError(f"{message}\n  {shown}\n  {' ' * (position - start)}^")


@dataclass(frozen=True)
class _Token:
    kind: str  # "op", "prop", "const", "(", ")", "end"
    text: str
    position: int

    def describe(self) -> str:
        if self.kind == "end":
            return "end of input"
        if self.kind == "prop":
            return f"proposition '{self.text}'"
        return f"'{self.text}'"


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    position = 0
    while position < len(text):
        char = text[position]
        if char in _SPACE:
            position += 1
            continue
        if char in _PUNCTUATION:
            kind = char if char in "()" else "op"
            tokens.append(_Token(kind, char, position))
            position += 1
            continue
        match = _WORD.match(text, position)
        if match is None:
            raise located_error(
                f"unexpected character {char!r} at position {position}; "
                "operators are ! X F G U & | and parentheses",
                text,
                position,
            )
        word = match.group()
        if word in _OPERATOR_WORDS:
            tokens.append(_Token("op", word, position))
        elif word in ("true", "false"):
            tokens.append(_Token("const", word, position))
        elif PROPOSITION_PATTERN.fullmatch(word):
            tokens.append(_Token("prop", word, position))
        elif word and set(word) <= _OPERATOR_WORDS:
            raise located_error(
                f"unknown token {word!r} at position {position}: separate operators "
                f"with spaces (e.g. '{' '.join(word)} ...')",
                text,
                position,
            )
        else:
            raise located_error(
                f"invalid proposition {word!r} at position {position}: propositions match "
                "[a-z][a-z0-9_]* (lower case), operators are ! X F G U & |",
                text,
                position,
            )
        position = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0
        self.depth = 0

    @property
    def current(self) -> _Token:
        return self.tokens[self.index]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def error(self, expected: str) -> ValueError:
        token = self.current
        return located_error(
            f"expected {expected} at position {token.position}, found {token.describe()}",
            self.text,
            token.position,
        )

    def descend(self, frames: int) -> None:
        """Count the ``frames`` of recursion the parser is about to enter; refuse too many.

        The formula's own depth is checked as its nodes are built (a node deeper than
        MAX_DEPTH is refused); this bounds the recursion before any node exists, as in
        ``((((a))))``. A parenthesis costs 7 frames (``parse_atom`` back to ``parse_atom``),
        a unary operator or ``U`` one. The printed form of a formula at MAX_DEPTH costs at
        most 7.5 frames a level (``a U (b & (c U (d & …)))``), within the bound of
        ``8 · MAX_DEPTH``, so every formula that can be built parses back from its text.
        """
        self.depth += frames
        if self.depth > _MAX_PARSER_FRAMES:
            raise located_error(
                f"formula nests deeper than {MAX_DEPTH} levels (hytl_envs.ltl.MAX_DEPTH): too many "
                f"nested operators and parentheses at position {self.current.position}",
                self.text,
                self.current.position,
            )

    def parse(self) -> Formula:
        formula = self.parse_or()
        if self.current.kind != "end":
            raise self.error("an operator (& | U) or the end of the formula")
        return formula

    def at_operator(self, op: str) -> bool:
        return self.current.kind == "op" and _OPERATORS.get(self.current.text) == op

    def parse_or(self) -> Formula:
        return self.parse_operands(OR, self.parse_and)

    def parse_and(self) -> Formula:
        return self.parse_operands(AND, self.parse_until)

    def parse_operands(self, op: str, parse_operand: Callable[[], Formula]) -> Formula:
        """One operand, or several joined by the n-ary ``op`` (``&`` or ``|``)."""
        operands = [parse_operand()]
        while self.at_operator(op):
            self.advance()
            operands.append(parse_operand())
        return operands[0] if len(operands) == 1 else build(op, *operands)

    def parse_until(self) -> Formula:
        left = self.parse_unary()
        if self.at_operator(UNTIL):
            self.advance()
            self.descend(1)
            right = self.parse_until()
            self.depth -= 1
            return build(UNTIL, left, right)
        return left

    def parse_unary(self) -> Formula:
        token = self.current
        if token.kind == "op" and _OPERATORS[token.text] in UNARY_OPS:
            self.advance()
            self.descend(1)
            operand = self.parse_unary()
            self.depth -= 1
            return build(_OPERATORS[token.text], operand)
        return self.parse_atom()

    def parse_atom(self) -> Formula:
        token = self.current
        if token.kind == "prop":
            self.advance()
            return Prop(token.text)
        if token.kind == "const":
            self.advance()
            return TRUE if token.text == "true" else FALSE
        if token.kind == "(":
            self.advance()
            self.descend(_PARENTHESIS_FRAMES)
            formula = self.parse_or()
            self.depth -= _PARENTHESIS_FRAMES
            if self.current.kind == "end":
                raise located_error(
                    f"the '(' at position {token.position} is never closed: expected ')' before "
                    "the end of the formula",
                    self.text,
                    token.position,
                )
            if self.current.kind != ")":
                raise self.error("an operator (& | U) or ')'")
            self.advance()
            return formula
        raise self.error("a proposition, 'true', 'false', a unary operator (! X F G) or '('")


def parse(text: str, co_safe: bool = True) -> Formula:
    """Parse an infix sc-LTL formula such as ``"F(cube_grasped & F cube_lifted)"``.

    Negations are first pushed down to the propositions where that stays co-safe
    (``!(a | b)`` becomes ``!a & !b``).

    :param text: the formula (see the module docstring for the grammar).
    :param co_safe: refuse formulas outside the co-safe fragment (``G``, or ``!`` above
        ``F``/``U``/``G``); pass ``False`` to parse any LTL formula of this syntax.
    :return: the formula; ``parse(str(f)) == f``.
    :raises ValueError: for a non-string, an empty string, a malformed formula (naming the
        position and token at fault), or a non-co-safe one (naming the offending subformula).
    """
    if not isinstance(text, str):
        raise ValueError(f"parse expects the formula as a str, got {type(text).__name__}: {text!r}")
    if not text.strip():
        raise ValueError("empty formula: expected e.g. 'F(a & F b)'")
    formula = _Parser(text).parse()
    if co_safe:
        formula = check_co_safe(to_nnf(formula))
    return formula
