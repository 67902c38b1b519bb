"""Progress a task formula through a trace of label sets and print each step.

    python scripts/ltl_demo.py
    python scripts/ltl_demo.py --formula "F jello_pushed & F spam_in_bin" --trace "spam_in_bin" "" "jello_pushed"

Each trace entry is a comma-separated set of true propositions ("" for none), each a
proposition of the formula. A malformed formula or an unknown proposition is one error, exit
status 2.
"""

from __future__ import annotations

import argparse

from hytl_envs.console import ScriptParser, formula
from hytl_envs.ltl import TRUE, Vocabulary, progress


def main() -> None:
    parser = ScriptParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--formula", type=formula, default=formula("F(nut_reached & F(nut_grasped & F nut_on_peg))")
    )
    parser.add_argument(
        "--trace", nargs="*", default=["nut_grasped", "nut_reached", "", "nut_grasped", "nut_on_peg"]
    )
    args = parser.parse_args()

    progressed = args.formula
    propositions = sorted(progressed.propositions)
    trace = [{name.strip() for name in entry.split(",") if name.strip()} for entry in args.trace]
    unknown = sorted(set().union(*trace) - set(propositions))
    if unknown:
        parser.error(
            f"--trace: {', '.join(unknown)} is not a proposition of the formula "
            f"(its propositions: {', '.join(propositions)})"
        )
    vocabulary = Vocabulary(propositions)
    print(f"formula: {progressed}   tokens: {vocabulary.tokenize(progressed)}")
    for step, labels in enumerate(trace, start=1):
        progressed = progress(progressed, labels)
        print(
            f"step {step}: labels {sorted(labels) or '{}'} -> {progressed}   "
            f"tokens: {vocabulary.tokenize(progressed)}"
        )
        if progressed.is_constant:
            print("satisfied" if progressed == TRUE else "violated")
            break


if __name__ == "__main__":
    main()
