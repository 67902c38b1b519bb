"""What the command-line tools share: one-line errors with exit status 2."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import os
import sys
import typing
from collections.abc import Callable, Collection, Sequence
from typing import Any

from hytl_sb3.config import field_types
from hytl_sb3.runs import RunError


class UsageError(RunError):
    """A command-line mistake: printed as one line, exit status 2."""


def flag(name: str) -> str:
    """The command-line flag of a field: ``n_envs`` → ``--n-envs``."""
    return "--" + name.replace("_", "-")


def add_options(parser: argparse.ArgumentParser, cls: type, skip: Collection[str] = ()) -> None:
    """One flag per field of the dataclass ``cls``, with the help in the field's metadata.

    Every flag defaults to ``None`` ("not given"), so that the dataclass keeps its defaults and a
    config file can tell what the command line set.
    """
    types = field_types(cls)
    for option in dataclasses.fields(cls):
        if option.name in skip:
            continue
        annotation = types[option.name]
        members = typing.get_args(annotation)
        literal = typing.get_origin(annotation) is typing.Literal
        kind = next((number for number in (int, float) if number in (annotation, *members)), None)
        parser.add_argument(
            flag(option.name),
            dest=option.name,
            type=kind,
            choices=members if literal else None,
            metavar=option.metadata.get("metavar"),
            help=option.metadata["help"],
        )


def given_fields(args: argparse.Namespace, cls: type) -> dict[str, Any]:
    """The fields of ``cls`` that the command line set."""
    return {
        option.name: getattr(args, option.name)
        for option in dataclasses.fields(cls)
        if getattr(args, option.name, None) is not None
    }


def add_verbose(parser: argparse.ArgumentParser) -> None:
    """``--verbose``: show robosuite's warnings and INFO lines (hidden by default; errors always show)."""
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="show robosuite's warnings and INFO messages (errors always show)",
    )


def prepare_offscreen_rendering() -> None:
    """Ready this process for offscreen rendering, before any env (and GL context) exists.

    MuJoCo renders through EGL (no display needed). With a CUDA build of torch, importing
    ``triton`` after an EGL context exists crashes the process (a segfault in the GL driver), and
    torch imports it lazily; importing it first, when it is installed, makes the order safe.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


def console_entry(run: Callable[[Sequence[str] | None], Any]) -> Callable[[Sequence[str] | None], None]:
    """The console-script ``main`` of a tool: ``run(argv)``; a :class:`~hytl_sb3.runs.RunError`
    (bad options, a foreign or damaged run folder) is printed as one line with exit status 2."""

    def main(argv: Sequence[str] | None = None) -> None:
        try:
            run(argv)
        except RunError as error:
            fail(str(error))

    main.__doc__ = f"Console entry point of {run.__module__}."
    return main


def fail(message: str) -> None:
    """Print a one-line error to stderr and exit with status 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)
