"""What the scripts and examples share on the console: robosuite's log lines hidden, bad input
answered with one line.

- :func:`quiet_robosuite` (from :mod:`hytl_envs.logs`) keeps robosuite's warnings and INFO
  lines (five at import, one per env built) out of the console, as ``hytl-train`` does; its
  errors still show.
- :class:`ScriptParser` is an ``argparse.ArgumentParser`` whose errors are one line,
  ``error: ...``, with exit status 2, like the command-line tools'; :func:`env_id`,
  :func:`positive_int` and :func:`formula` are ``type=`` checks for its arguments that name
  the valid values.

Usage in a script::

    from hytl_envs.console import ScriptParser, env_id, positive_int, quiet_robosuite

    parser = ScriptParser(description="...")
    parser.add_argument("--env", type=env_id, default="HyTL-Lift-v0")
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_verbose()
    args = parser.parse_args()
    quiet_robosuite(verbose=args.verbose)

Nothing here imports robosuite, torch or SB3.
"""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

from hytl_envs.logs import quiet_robosuite, robosuite_is_quiet
from hytl_envs.ltl import Formula, parse
from hytl_envs.registration import ENV_IDS, FLAT_ENV_IDS


class ScriptParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``error: ...``) with exit status 2.

    argparse prints its usage before the error; the scripts answer as the command-line tools
    do, with the error alone (``--help`` shows the usage).
    """

    def error(self, message: str) -> NoReturn:
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)

    def add_verbose(self) -> None:
        """``--verbose``: show robosuite's warnings and INFO lines (hidden by default)."""
        self.add_argument(
            "--verbose",
            action="store_true",
            help="show robosuite's warnings and INFO messages (errors always show)",
        )


def env_id(text: str) -> str:
    """``type=`` of an argument that names a HyTL id, hybrid or flat (the valid ones listed when it is not one)."""
    if text not in ENV_IDS and text not in FLAT_ENV_IDS:
        valid = ", ".join([*ENV_IDS, *FLAT_ENV_IDS])
        raise argparse.ArgumentTypeError(f"unknown env id {text!r}; valid ids: {valid}")
    return text


def positive_int(text: str) -> int:
    """``type=`` of a count: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def formula(text: str) -> Formula:
    """``type=`` of an sc-LTL formula: parsed, or its parse error (with the caret under the formula)."""
    try:
        return parse(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


__all__ = [
    "ScriptParser",
    "env_id",
    "formula",
    "positive_int",
    "quiet_robosuite",
    "robosuite_is_quiet",
]
