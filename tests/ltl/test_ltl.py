"""The sc-LTL core: reference test vectors, properties against a direct evaluator, fuzzing."""

from __future__ import annotations

import itertools
import math
import pickle
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hytl_envs.ltl import (
    FALSE,
    MAX_DEPTH,
    TRUE,
    And,
    Eventually,
    Formula,
    Next,
    Not,
    Or,
    Prop,
    Until,
    Vocabulary,
    parse,
    progress,
    simplify,
)


def progress_trace(formula: Formula, trace: list[set[str]]) -> list[Formula]:
    states = []
    for labels in trace:
        formula = progress(formula, labels)
        states.append(formula)
    return states


# -- the reference test vectors, written out -------------------------------------------------------------
PHI_AB = "F(a & F b)"
PHI_ABC = "F(a & F(b & F c))"
PHI_UNTIL = "!a U (b & (!c U d))"
VECTORS = [
    (PHI_AB, [set(), {"a"}, set(), {"b"}], [PHI_AB, "F b", "F b", "true"]),
    (PHI_AB, [{"a", "b"}], ["true"]),
    (PHI_AB, [{"b"}], [PHI_AB]),
    (PHI_ABC, [{"a"}, {"b"}, {"c"}], ["F(b & F c)", "F c", "true"]),
    (PHI_ABC, [{"b"}, {"a"}, {"c"}], [PHI_ABC, "F(b & F c)", "F(b & F c)"]),
    ("F a & F b", [{"b"}, {"a"}], ["F a", "true"]),
    (PHI_ABC, [{"a"}, {"a", "b"}, {"a", "b", "c"}], ["F(b & F c)", "F c", "true"]),
    (PHI_UNTIL, [set(), {"b"}, {"c"}], [PHI_UNTIL, f"(!c U d) | ({PHI_UNTIL})", PHI_UNTIL]),
    (PHI_UNTIL, [{"a"}], ["false"]),
    ("X a", [set(), {"a"}], ["a", "true"]),
    ("F grasp", [{"reach_grasp"}], ["F grasp"]),
]


@pytest.mark.parametrize(("formula", "trace", "expected"), VECTORS)
def test_reference_vectors(formula: str, trace: list[set[str]], expected: list[str]) -> None:
    assert progress_trace(parse(formula), trace) == [parse(text) for text in expected]


def test_vectors_print_canonically() -> None:
    assert str(progress(parse(PHI_AB), {"a"})) == "F b"
    assert str(progress(parse(PHI_ABC), {"a"})) == "F(b & F c)"
    assert str(parse(PHI_UNTIL)) == PHI_UNTIL
    assert str(progress(parse(PHI_UNTIL), {"b"})) == f"(!c U d) | ({PHI_UNTIL})"


def test_default_task_formulas_progress() -> None:
    nut = parse("F(nut_reached & F(nut_grasped & F nut_on_peg))")
    assert progress_trace(nut, [{"nut_reached"}, {"nut_grasped"}, {"nut_on_peg"}])[-1] == TRUE
    cleanup = parse("F jello_pushed & F spam_in_bin")
    assert progress(cleanup, {"spam_in_bin"}) == parse("F jello_pushed")
    assert progress_trace(cleanup, [{"spam_in_bin"}, {"jello_pushed"}])[-1] == TRUE
    assert progress(cleanup, {"spam_in_bin", "jello_pushed"}) == TRUE


def test_labels_are_matched_exactly() -> None:
    formula = parse("F(peg_grasped & F peg_inserted)")
    assert progress(formula, {"peg_grasped_twice", "grasped"}) == formula
    with pytest.raises(ValueError, match="set of proposition names"):
        progress(formula, "peg_grasped")


# -- simplification rules -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "simplified"),
    [
        ("true & a", "a"),
        ("false & a", "false"),
        ("true | a", "true"),
        ("false | a", "a"),
        ("a U true", "true"),
        ("a U false", "false"),
        ("true U a", "F a"),
        ("F true", "true"),
        ("F false", "false"),
        ("X true", "true"),
        ("X false", "false"),
        ("a & a", "a"),
        ("a | a", "a"),
        ("a & (b & c)", "a & b & c"),
        ("F F a", "F a"),
        ("a | F a", "F a"),
        ("F b | F(a & F b)", "F b"),
        ("b | a U b", "a U b"),
        ("a & !a", "false"),
    ],
)
def test_simplification_rules(text: str, simplified: str) -> None:
    assert simplify(parse(text)) == parse(simplified)


def test_operand_order_is_canonical() -> None:
    assert parse("b & a") == parse("a & b")
    assert str(parse("F b & a")) == "a & F b"
    assert hash(parse("c | b | a")) == hash(parse("a | (b | c)"))


# -- formulas as values ----------------------------------------------------------------------------------
def test_formulas_are_immutable_hashable_values() -> None:
    formula = parse(PHI_AB)
    with pytest.raises(AttributeError):
        formula.op = "or"  # type: ignore[misc]
    assert {formula: 1}[parse(PHI_AB)] == 1
    assert formula != parse("F(b & F a)")
    assert formula.propositions == frozenset({"a", "b"})
    assert TRUE.propositions == frozenset()
    assert pickle.loads(pickle.dumps(formula)) == formula


def test_tuple_form() -> None:
    expected = ("eventually", ("and", "a", ("eventually", "b")))
    assert parse(PHI_AB).to_tuple() == expected
    assert Formula.from_tuple(expected) == parse(PHI_AB)
    assert Formula.from_tuple("True") == TRUE
    assert Formula.from_tuple("False") == FALSE
    assert Formula.from_tuple(("until", ("not", "a"), "b")) == parse("!a U b")
    with pytest.raises(ValueError, match="unknown operator 'implies'"):
        Formula.from_tuple(("implies", "a", "b"))
    with pytest.raises(ValueError, match="takes 1 operand"):
        Formula.from_tuple(("eventually", "a", "b"))
    with pytest.raises(ValueError, match="not co-safe"):
        Formula.from_tuple(("always", "a"))


# -- co-safety and errors ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "offending"),
    [("G a", "'G a'"), ("F(a & G b)", "'G b'"), ("!F a", "'!F a'"), ("!(a U b)", "'!(a U b)'")],
)
def test_non_co_safe_formulas_are_refused(text: str, offending: str) -> None:
    with pytest.raises(ValueError, match=re.escape(f"{offending} is not co-safe")):
        parse(text)


def test_negation_is_pushed_to_propositions() -> None:
    assert parse("!(a | X b)") == parse("!a & X !b")
    assert parse("!!a") == parse("a")
    assert parse("!true") == FALSE


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("F (a &", "position 6"),
        ("a b", "position 2, found proposition 'b'"),
        ("F(A)", "invalid proposition 'A' at position 2"),
        ("a -> b", "unexpected character '-' at position 2"),
        ("a % b", "unexpected character '%' at position 2"),
        ("", "empty formula"),
        ("   ", "empty formula"),
        ("(a", "the '(' at position 0 is never closed"),
        ("(a b)", "expected an operator (& | U) or ')' at position 3, found proposition 'b'"),
        ("a)", "position 1, found ')'"),
        ("XF a", "unknown token 'XF' at position 0"),
        ("& a", "position 0, found '&'"),
    ],
)
def test_malformed_input_names_the_position(text: str, fragment: str) -> None:
    with pytest.raises(ValueError, match=re.escape(fragment)):
        parse(text)


@pytest.mark.parametrize(
    ("text", "position"),
    [
        ("F(cube_grasped & F cube_lifted", 1),  # the '(' never closed
        ("F(a b)", 4),
        ("a -> b", 2),
        ("F(a &\tB)", 6),  # a tab shows as one column
        ("F(a & F(" + "b & " * 40 + "c d))", 170),  # a long formula shows a window around it
        ("(" * 200 + "a", 74),  # nests too deep
    ],
)
def test_a_parse_error_names_one_position_and_puts_a_caret_under_it(text: str, position: int) -> None:
    with pytest.raises(ValueError) as error:
        parse(text)
    message, shown, caret = str(error.value).split("\n")
    assert re.findall(r"position (\d+)", message) == [str(position)]
    assert shown.startswith("  ") and caret.strip() == "^" and caret.startswith("  ")
    column = len(caret) - 1
    plain = text.replace("\t", " ")
    # the caret stands under the character at `position`, with the formula's text before it
    assert shown[column] == plain[position]
    assert shown[max(column - 5, 2) : column] == plain[max(position - 5, 0) : position][-(column - 2) :]
    if len(text) <= 80:
        assert column - 2 == position and shown[2:] == plain


@pytest.mark.parametrize("value", [None, 3, b"F a", ["F", "a"]])
def test_non_strings_are_refused(value: object) -> None:
    with pytest.raises(ValueError, match="expects the formula as a str"):
        parse(value)  # type: ignore[arg-type]


def test_deep_nesting_is_a_value_error() -> None:
    for text in ["(" * 5000 + "a" + ")" * 5000, "F " * 5000 + "a", " U ".join(["a"] * 5000)]:
        with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH}"):
            parse(text)
    deep = "a"
    for _ in range(5000):
        deep = ("eventually", deep)
    with pytest.raises(ValueError, match="deeper"):
        Formula.from_tuple(deep)


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet="abXFGU!&|() _A1-tT\n", max_size=40) | st.text(max_size=30))
def test_fuzzed_strings_raise_only_value_error(text: str) -> None:
    try:
        formula = parse(text)
    except ValueError:
        return
    assert parse(str(formula)) == formula


# -- vocabulary ----------------------------------------------------------------------------------------------
def test_vocabulary_ids_are_fixed() -> None:
    vocab = Vocabulary(["cube_grasped", "cube_lifted"])
    assert len(vocab) == 11
    assert vocab.tokens[:9] == ("<pad>", "not", "next", "eventually", "until", "and", "or", "True", "False")
    formula = parse("F(cube_grasped & F cube_lifted)")
    ids = vocab.encode(formula, max_len=8)
    assert ids.dtype == np.int16
    assert ids.tolist() == [3, 5, 9, 3, 10, 0, 0, 0]
    assert vocab.decode(ids) == formula
    assert vocab.encode(TRUE, 4).tolist() == [7, 0, 0, 0]
    assert vocab.arities.tolist() == [0, 1, 1, 1, 2, 2, 2, 0, 0, 0, 0]


def test_vocabulary_keeps_long_names_whole() -> None:
    vocab = Vocabulary(["reach_grasp", "grasp"])
    assert vocab.tokenize(parse("F reach_grasp")) == [3, 9]


def test_vocabulary_errors_name_the_problem() -> None:
    vocab = Vocabulary(["a", "b"])
    with pytest.raises(ValueError, match=r"\['c'\].*known propositions: a, b"):
        vocab.encode(parse("F(a & F c)"), 16)
    with pytest.raises(ValueError, match="has 5 tokens, more than max_len=4"):
        vocab.encode(parse("F(a & F b)"), 4)
    with pytest.raises(ValueError, match="unknown token id 42"):
        vocab.decode([3, 42])
    with pytest.raises(ValueError, match="missing operands"):
        vocab.decode([4, 9])
    with pytest.raises(ValueError, match="not one"):
        vocab.decode([9, 10])
    with pytest.raises(ValueError, match="repeated"):
        Vocabulary(["a", "a"])
    with pytest.raises(ValueError, match="invalid proposition name"):
        Vocabulary(["Cube"])


@pytest.mark.parametrize(
    ("ids", "position", "value"),
    [
        ([3, 9.7], 1, "9.7"),
        ([3, True], 1, "True"),
        ([3, np.bool_(True)], 1, "True"),
        ([3, math.nan], 1, "nan"),
        ([3, math.inf], 1, "inf"),
        ([3, -math.inf], 1, "-inf"),
        ([None], 0, "None"),
        ([3, "9"], 1, "'9'"),
        ([3, 11], 1, "11"),
        ([3, -1], 1, "-1"),
        ([3, 9, 2**70], 2, str(2**70)),
        (np.array([3, 9.5]), 1, "9.5"),
        (np.array([3.0, 1e30]), 1, "1e+30"),
    ],
)
def test_malformed_token_ids_are_refused_naming_position_and_value(ids, position, value) -> None:
    vocab = Vocabulary(["a", "b"])
    with pytest.raises(
        ValueError,
        match=rf"token id {re.escape(value)} at position {position}|at position {position} is {re.escape(value)}",
    ):
        vocab.decode(ids)


def test_integer_ids_of_any_type_decode() -> None:
    vocab = Vocabulary(["a", "b"])
    formula = parse("F(a & F b)")
    ids = vocab.encode(formula, 8)
    for variant in (
        ids,
        ids.astype(np.int64),
        ids.astype(np.uint8),
        ids.tolist(),
        [np.int16(i) for i in ids],
    ):
        assert vocab.decode(variant) == formula
    # An observation cast to float by a wrapper holds exact integers: those decode too.
    for variant in (ids.astype(np.float32), ids.astype(np.float64), [float(i) for i in ids]):
        assert vocab.decode(variant) == formula
    assert vocab.decode(np.int64(9)) == Prop("a")


# -- property-based tests against a direct evaluator -------------------------------------------------------
PROPS = ("a", "b", "c")
LABEL_SETS = [frozenset(s) for r in range(len(PROPS) + 1) for s in itertools.combinations(PROPS, r)]


def holds(formula: Formula, trace: list[frozenset[str]], i: int = 0) -> bool:
    """Strong finite-trace semantics: pending X/U/F obligations are unmet at the end."""
    op = formula.op
    n = len(trace)
    if op == "True":
        return True
    if op == "False":
        return False
    if op == "prop":
        return i < n and formula.name in trace[i]
    if op == "not":
        return i < n and formula.args[0].name not in trace[i]
    if op == "and":
        return all(holds(arg, trace, i) for arg in formula.args)
    if op == "or":
        return any(holds(arg, trace, i) for arg in formula.args)
    if op == "next":
        return i + 1 < n and holds(formula.args[0], trace, i + 1)
    if op == "eventually":
        return any(holds(formula.args[0], trace, j) for j in range(i, n))
    if op == "until":
        left, right = formula.args
        return any(
            holds(right, trace, j) and all(holds(left, trace, k) for k in range(i, j)) for j in range(i, n)
        )
    raise AssertionError(op)


literals = st.sampled_from(PROPS).map(Prop) | st.sampled_from(PROPS).map(lambda name: Not(Prop(name)))
co_safe_formulas = st.recursive(
    literals,
    lambda children: st.one_of(
        children.map(Eventually),
        children.map(Next),
        st.tuples(children, children).map(lambda pair: Until(*pair)),
        st.tuples(children, children).map(lambda pair: And(*pair)),
        st.tuples(children, children).map(lambda pair: Or(*pair)),
    ),
    max_leaves=8,
)
traces = st.lists(st.sampled_from(LABEL_SETS), min_size=1, max_size=7)
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(co_safe_formulas, traces)
def test_progression_reaches_true_exactly_when_the_trace_satisfies(formula: Formula, trace) -> None:
    progressed = progress_trace(formula, trace)
    for length in range(1, len(trace) + 1):
        assert (progressed[length - 1] == TRUE) == holds(formula, trace[:length]), (formula, trace[:length])


@SETTINGS
@given(co_safe_formulas, traces, st.lists(st.sampled_from(LABEL_SETS), max_size=6))
def test_false_only_when_no_continuation_satisfies(formula: Formula, trace, random_tail) -> None:
    progressed = progress_trace(formula, trace)
    if FALSE not in progressed:
        return
    prefix = trace[: progressed.index(FALSE) + 1]
    continuations = [
        list(tail) for length in range(3) for tail in itertools.product(LABEL_SETS, repeat=length)
    ]
    for tail in [*continuations, random_tail]:
        assert not holds(formula, prefix + tail), (formula, prefix, tail)


@SETTINGS
@given(co_safe_formulas, traces)
def test_progression_preserves_semantics_step_by_step(formula: Formula, trace) -> None:
    """σ₀σ₁… ⊨ φ iff σ₁σ₂… ⊨ prog(φ, σ₀)."""
    assert holds(formula, trace) == holds(progress(formula, trace[0]), trace[1:])


@SETTINGS
@given(co_safe_formulas)
def test_print_and_tuple_round_trips(formula: Formula) -> None:
    assert parse(str(formula)) == formula
    assert Formula.from_tuple(formula.to_tuple()) == formula
    vocab = Vocabulary(PROPS)
    assert vocab.decode(vocab.encode(formula, formula.size)) == formula


@SETTINGS
@given(
    st.lists(st.sampled_from(PROPS), min_size=1, max_size=5),
    st.lists(st.sampled_from(LABEL_SETS), max_size=40),
)
def test_sequence_formulas_never_grow(steps: list[str], trace) -> None:
    formula: Formula = Eventually(Prop(steps[-1]))
    for name in reversed(steps[:-1]):
        formula = Eventually(And(Prop(name), formula))
    size = formula.size
    for labels in trace:
        formula = progress(formula, labels)
        assert formula.size <= size


def test_decoding_deep_token_sequences_is_a_value_error() -> None:
    with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH}"):
        Vocabulary(["a"]).decode([3] * 3000 + [9])


# -- absorption stays near-linear ---------------------------------------------------------------------------
def _conjunction_of_subtasks(count: int) -> Formula:
    return And(*(Eventually(And(Prop(f"p{i}"), Eventually(Prop(f"q{i}")))) for i in range(count)))


@pytest.mark.parametrize("count", [50, 400])
def test_absorption_tests_only_operands_that_share_a_proposition(count: int, monkeypatch) -> None:
    import hytl_envs.ltl.progression as progression

    calls = 0
    implies = progression.implies.__wrapped__

    def counted(premise: Formula, conclusion: Formula) -> bool:
        nonlocal calls
        calls += 1
        return implies(premise, conclusion)

    monkeypatch.setattr(progression, "implies", counted)
    formula = _conjunction_of_subtasks(count)
    labels = {f"p{i}" for i in range(0, count, 2)}
    progressed = progress(formula, labels)
    # Each subtask is tested against itself only (a handful of implies calls), never the others.
    assert calls <= 12 * count
    expected = [f"F q{i}" if i % 2 == 0 else f"F(p{i} & F q{i})" for i in range(count)]
    assert progressed == And(*(parse(text) for text in expected))


def test_absorption_still_compares_operands_with_a_constant_inside() -> None:
    from hytl_envs.ltl.progression import make_and, make_or

    # Unsimplified operands (a constant inside) share no proposition and are still absorbed.
    assert make_or([And(FALSE, Prop("a")), Prop("b")]) == Prop("b")
    assert make_and([Or(TRUE, Prop("a")), Prop("b")]) == Prop("b")
    # Operands sharing a proposition with others: the absorptions of the simplification rules.
    assert make_and([parse("F b"), parse("F(a & F b)"), parse("F c")]) == parse("F(a & F b) & F c")
    assert make_or([parse("F b"), parse("F(a & F b)"), parse("c")]) == parse("c | F b")
