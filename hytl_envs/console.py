"""What the scripts and examples share on the console: robosuite's log lines hidden, bad input
answered with one line.

- :func:`quiet_robosuite` keeps robosuite's warnings and INFO lines (five at import, one per
  env built) out of the console, as ``hytl-train`` does; its errors still show.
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
import logging
import sys
from typing import NoReturn

from hytl_envs.ltl import Formula, parse
from hytl_envs.registration import ENV_IDS

#: The logger robosuite writes its console messages to.
ROBOSUITE_LOGGER = "robosuite_logs"


class _ErrorsOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


def quiet_robosuite(verbose: bool = False) -> None:
    """Keep robosuite's warnings and INFO lines out of the console unless ``verbose``.

    robosuite prints five warnings and several INFO lines when it is imported and when an env is
    built (no private macro file, no robosuite_models, no mink, the controller config's path),
    none of which concern a HyTL env. Its errors still show. Call it before robosuite is
    imported (or any time after: the filter sits on robosuite's logger).
    """
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    for existing in [f for f in logger.filters if isinstance(f, _ErrorsOnly)]:
        logger.removeFilter(existing)
    if not verbose:
        logger.addFilter(_ErrorsOnly())


def robosuite_is_quiet() -> bool:
    """Whether :func:`quiet_robosuite` filters robosuite's console messages in this process."""
    return any(isinstance(f, _ErrorsOnly) for f in logging.getLogger(ROBOSUITE_LOGGER).filters)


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
    """``type=`` of an argument that names a HyTL id (the valid ones listed when it is not one)."""
    if text not in ENV_IDS:
        raise argparse.ArgumentTypeError(f"unknown env id {text!r}; valid ids: {', '.join(ENV_IDS)}")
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
    "ROBOSUITE_LOGGER",
    "ScriptParser",
    "env_id",
    "formula",
    "positive_int",
    "quiet_robosuite",
    "robosuite_is_quiet",
]
