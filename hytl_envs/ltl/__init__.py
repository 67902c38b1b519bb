"""The sc-LTL layer: parse, print, progress and tokenise co-safe LTL formulas.

Pure Python (numpy only for token arrays): no robosuite, no torch.

>>> from hytl_envs.ltl import parse, progress
>>> formula = parse("F(cube_grasped & F cube_lifted)")
>>> str(progress(formula, {"cube_grasped"}))
'F cube_lifted'
>>> progress(progress(formula, {"cube_grasped"}), {"cube_lifted"})
Formula('true')
"""

from hytl_envs.ltl.formula import (
    FALSE,
    MAX_DEPTH,
    TRUE,
    Always,
    And,
    Eventually,
    Formula,
    Next,
    Not,
    Or,
    Prop,
    Until,
    build,
    check_co_safe,
    to_nnf,
)
from hytl_envs.ltl.parser import parse
from hytl_envs.ltl.progression import implies, progress, simplify
from hytl_envs.ltl.vocabulary import PAD, Vocabulary

__all__ = [
    "FALSE",
    "MAX_DEPTH",
    "PAD",
    "TRUE",
    "Always",
    "And",
    "Eventually",
    "Formula",
    "Next",
    "Not",
    "Or",
    "Prop",
    "Until",
    "Vocabulary",
    "build",
    "check_co_safe",
    "implies",
    "parse",
    "progress",
    "simplify",
    "to_nnf",
]
