"""Benchmark: one progression of a conjunction of N independent two-step subtasks.

The formula is ``F(p_0 & F q_0) & ... & F(p_{N-1} & F q_{N-1})`` and the label set makes every
other ``p_i`` true, so half the subtasks advance (``F(p_i & F q_i)`` becomes ``F q_i``, the
absorption ``F q_i | F(p_i & F q_i) = F q_i``) and half stay. Each round times
``progress(formula, labels)`` on a fresh formula (the progression caches are cleared first) and
checks the result is exactly the expected conjunction, so it fails loudly if the work timed is
not the work described.

Usage::

    python scripts/bench_ltl.py [--conjuncts 800] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from hytl_envs.console import ScriptParser, positive_int
from hytl_envs.ltl import And, Eventually, Formula, Prop, progress, progression


def subtasks(count: int) -> Formula:
    return And(*(Eventually(And(Prop(f"p{i}"), Eventually(Prop(f"q{i}")))) for i in range(count)))


def expected_progression(count: int) -> Formula:
    return And(
        *(
            Eventually(Prop(f"q{i}"))
            if i % 2 == 0
            else Eventually(And(Prop(f"p{i}"), Eventually(Prop(f"q{i}"))))
            for i in range(count)
        )
    )


def clear_caches() -> None:
    """Empty every ``lru_cache`` of the progression module, so each round starts cold."""
    for value in vars(progression).values():
        if callable(getattr(value, "cache_clear", None)):
            value.cache_clear()


def main() -> None:
    parser = ScriptParser(  # a bad argument: one line, exit 2
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--conjuncts", type=positive_int, default=800)
    parser.add_argument("--rounds", type=positive_int, default=3)
    args = parser.parse_args()
    if args.conjuncts < 2 or args.rounds < 1:
        parser.error("--conjuncts must be at least 2 and --rounds at least 1")

    labels = {f"p{i}" for i in range(0, args.conjuncts, 2)}
    expected = expected_progression(args.conjuncts)
    seconds = []
    for _ in range(args.rounds):
        formula = subtasks(args.conjuncts)
        clear_caches()
        start = time.perf_counter()
        progressed = progress(formula, labels)
        seconds.append(time.perf_counter() - start)
        if progressed != expected:
            raise SystemExit(f"bench_ltl: the progression is not the expected one: {progressed!r:.200}")
    print(
        f"progress of {args.conjuncts} conjuncts F(p_i & F q_i): median {statistics.median(seconds):.4f} s, "
        f"fastest {min(seconds):.4f} s over {args.rounds} rounds (formula size {subtasks(args.conjuncts).size} "
        f"-> {expected.size} tokens)"
    )


if __name__ == "__main__":
    main()
