"""``hytl-train``: train one of the paper's methods on a HyTL task, resumably.

    hytl-train --env HyTL-Lift-v0 --algo hytl --steps 20000 --seed 0 --out runs/lift-hytl
    hytl-train --env HyTL-Stack-v0 --algo maple --steps 3000000 --n-envs 2 --out runs/stack-maple \\
        --config my.toml --batch-size 512 --learning-rate 1e-4
    hytl-train --resume runs/stack-maple

``--steps`` counts **low-level** environment steps (controller steps, the paper's x-axis); the
logs record both low-level steps and primitive calls. Any field of the preset
(:class:`hytl_sb3.presets.MethodPreset`: its method fields and every :class:`hytl_sb3.HybridSAC`
argument) can be overridden as ``--field-name VALUE`` or in a
TOML/YAML ``--config`` file (command line wins); the file may also hold this command's own
options (``steps``, ``seed``, ``n_envs``, ...).
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hytl_envs.console import quiet_robosuite
from hytl_envs.registration import ENV_IDS, check_env_kwargs, env_kwarg_types
from hytl_sb3.cli.common import UsageError, add_options, add_verbose, console_entry, flag, given_fields
from hytl_sb3.config import coerce, load_config_file
from hytl_sb3.runs import RunFolder, RunOptions, resume_run, train_run
from hytl_sb3.runs.options import preset_field_names

#: What ``--resume`` may change; every other option is the run's recorded one.
RESUME_MAY_CHANGE = ("steps", "threads", "no_progress", "verbose")


def build_parser() -> argparse.ArgumentParser:
    """The parser: one flag per :class:`~hytl_sb3.runs.RunOptions` field, then this command's own."""
    parser = argparse.ArgumentParser(
        prog="hytl-train",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog="Any preset field or HybridSAC argument may be given as --name VALUE "
        "(see hytl_sb3.presets.MethodPreset and hytl_sb3.HybridSAC).",
    )
    add_options(parser, RunOptions, skip=("env_kwargs",))
    parser.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="env constructor argument (repeatable)",
    )
    parser.add_argument("--out", type=Path, help="run folder to create")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace the run in --out if it has no checkpoint yet"
    )
    parser.add_argument(
        "--resume", type=Path, metavar="RUN_DIR", help="continue a run from its last checkpoint"
    )
    parser.add_argument("--config", type=Path, help="TOML or YAML file of options and preset fields")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (default 1: small networks on a shared CPU are fastest single-threaded)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_verbose(parser)
    return parser


def _parse_extra(extra: Sequence[str]) -> dict[str, str]:
    """``["--batch-size", "256", "--tau=0.005"]`` → ``{"batch_size": "256", "tau": "0.005"}``."""
    overrides: dict[str, str] = {}
    items = list(extra)
    while items:
        item = items.pop(0)
        if not item.startswith("--"):
            raise UsageError(f"unexpected argument {item!r}")
        name, separator, value = item[2:].partition("=")
        if not separator:
            if not items or items[0].startswith("--"):
                raise UsageError(f"option {item} needs a value")
            value = items.pop(0)
        overrides[name.replace("-", "_")] = value
    return overrides


def _env_kwargs(items: Sequence[str], env_id: Any) -> dict[str, Any]:
    """``["terminate_on_success=true", "horizon=60"]`` → ``{"terminate_on_success": True, "horizon": 60}``,
    each value read by the type the env declares for it (:func:`hytl_envs.registration.env_kwarg_types`).

    Without a valid env id the values stay text: the env id's own error comes first.

    :raises UsageError: for an item that is not KEY=VALUE, an argument the env does not take, or
        a value that is not of its type (``terminate_on_success=maybe``)
    """
    texts: dict[str, str] = {}
    for item in items:
        key, separator, value = item.partition("=")
        if not separator:
            raise UsageError(f"--env-kwarg {item!r} is not KEY=VALUE")
        texts[key] = value
    if env_id not in ENV_IDS:
        return dict(texts)
    try:
        check_env_kwargs(env_id, texts)
    except ValueError as error:
        raise UsageError(f"--env-kwarg: {error}") from error
    types = env_kwarg_types(env_id)
    return {key: _typed_value(key, text, types[key]) for key, text in texts.items()}


def _typed_value(key: str, text: str, annotation: Any) -> Any:
    """The value of ``--env-kwarg KEY=TEXT`` as ``annotation``: the text read as that type, else
    its YAML reading (``[240, 320]``, ``.nan``) as that type."""
    import yaml

    try:
        return coerce(text, annotation, key)
    except ValueError as error:
        with contextlib.suppress(yaml.YAMLError, ValueError):
            parsed = yaml.safe_load(text)
            if parsed != text:
                return coerce(parsed, annotation, key)
        raise UsageError(f"--env-kwarg {error}") from None


def resolve(argv: Sequence[str] | None = None) -> tuple[RunOptions, dict[str, Any], argparse.Namespace]:
    """Parse the command line (and config file) into the run options, the preset overrides and
    the parsed arguments.

    :raises UsageError: naming the bad option and listing the valid ones.
    """
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    overrides = _parse_extra(extra)
    try:
        file_values = load_config_file(args.config) if args.config else {}
    except ValueError as error:
        raise UsageError(str(error)) from error
    names = RunOptions.names()
    values = {key: file_values.pop(key) for key in list(file_values) if key in names}
    values.update(given_fields(args, RunOptions))
    if args.env_kwarg:
        given = _env_kwargs(args.env_kwarg, values.get("env"))
        values["env_kwargs"] = {**values.get("env_kwargs", {}), **given}

    preset_fields = set(preset_field_names())
    for source in (file_values, overrides):
        unknown = sorted(set(source) - preset_fields)
        if unknown:
            valid = sorted(
                {action.dest for action in parser._actions if action.dest != "help"} | preset_fields
            )
            raise UsageError(
                f"unknown option(s) {', '.join(map(flag, unknown))}; valid options: {', '.join(map(flag, valid))}"
            )
    options = RunOptions.from_mapping(values, where=str(args.config) if args.config else "hytl-train")
    args.given = sorted(values) + (["config"] if args.config else []) + (["out"] if args.out else [])
    return options, {**file_values, **overrides}, args


def train(argv: Sequence[str] | None = None) -> Path:
    """Run ``hytl-train`` with the given arguments; returns the run folder.

    :raises UsageError: for bad arguments, an existing run folder, a bad checkpoint.
    """
    options, overrides, args = resolve(argv)
    quiet_robosuite(verbose=args.verbose)
    command = None if argv is None else ["hytl-train", *argv]
    progress = not args.no_progress
    if args.resume is not None:
        given = [flag(name) for name in args.given if name not in RESUME_MAY_CHANGE]
        given += [flag(name) for name in overrides]
        if given:
            raise UsageError(
                f"--resume continues a run with its recorded configuration; drop {', '.join(given)} "
                "(only --steps, --threads and --no-progress may change)"
            )
        run = resume_run(
            RunFolder(args.resume), args.steps, command=command, threads=args.threads, progress=progress
        )
        return run.path
    if args.out is None:
        raise UsageError("--out is required (or --resume RUN_DIR)")
    options = options.resolved()
    preset = options.preset(overrides)
    run = train_run(
        RunFolder(args.out),
        options,
        preset,
        command=command,
        threads=args.threads,
        progress=progress,
        overwrite=args.overwrite,
    )
    return run.path


main = console_entry(train)


if __name__ == "__main__":
    main()
