"""Progress a task formula through a trace of label sets and print each step.

    python scripts/ltl_demo.py
    python scripts/ltl_demo.py --formula "F jello_pushed & F spam_in_bin" --trace "spam_in_bin" "" "jello_pushed"

Each trace entry is a comma-separated set of true propositions ("" for none).
"""

from __future__ import annotations

import argparse

from hytl_envs.ltl import TRUE, Vocabulary, parse, progress


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--formula", default="F(nut_reached & F(nut_grasped & F nut_on_peg))")
    parser.add_argument(
        "--trace", nargs="*", default=["nut_grasped", "nut_reached", "", "nut_grasped", "nut_on_peg"]
    )
    args = parser.parse_args()

    formula = parse(args.formula)
    vocabulary = Vocabulary(sorted(formula.propositions))
    print(f"formula: {formula}   tokens: {vocabulary.tokenize(formula)}")
    for step, entry in enumerate(args.trace, start=1):
        labels = {name.strip() for name in entry.split(",") if name.strip()}
        formula = progress(formula, labels)
        print(
            f"step {step}: labels {sorted(labels) or '{}'} -> {formula}   tokens: {vocabulary.tokenize(formula)}"
        )
        if formula.is_constant:
            print("satisfied" if formula == TRUE else "violated")
            break


if __name__ == "__main__":
    main()
