"""``hytl-train``: train one of the paper's methods on a HyTL task, resumably.

    hytl-train --env HyTL-Lift-v0 --algo hytl --steps 20000 --seed 0 --out runs/lift-hytl
    hytl-train --env HyTL-Stack-v0 --algo maple --steps 3000000 --n-envs 2 --out runs/stack-maple \\
        --config my.toml --batch-size 512 --learning-rate 1e-4
    hytl-train --resume runs/stack-maple

``--steps`` counts **low-level** environment steps (controller steps, the paper's x-axis); the
logs record both low-level steps and primitive calls. Any field of the preset dataclass
(:class:`hytl_sb3.presets.MethodPreset`) can be overridden as ``--field-name VALUE`` or in a
TOML/YAML ``--config`` file (command line wins); the file may also hold this command's own
options (``steps``, ``seed``, ``n_envs``, ...).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import datetime
import os
import signal
import sys
import types
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

from hytl_sb3.callbacks import (
    LowLevelProgressBar,
    LowLevelStepCounter,
    PeriodicCheckpoint,
    PeriodicEvaluation,
    store_pending_transition,
)
from hytl_sb3.checkpoints import CheckpointError, latest_checkpoint, load_replay_buffer, read_state
from hytl_sb3.cli.common import (
    EVALUATIONS,
    FINAL_MODEL,
    UsageError,
    check_env_id,
    check_preset,
    console_entry,
    make_vec_env,
    package_versions,
    preset_from_json,
    preset_to_json,
    read_run_config,
    write_run_config,
)
from hytl_sb3.config import apply_overrides, field_types, load_config_file
from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.presets import PROFILES, get_preset, make_model

#: This command's own options that a config file may set (everything else is a preset field).
RUN_OPTIONS = (
    "env",
    "algo",
    "profile",
    "steps",
    "seed",
    "n_envs",
    "eval_every",
    "eval_episodes",
    "checkpoint_every",
    "keep_checkpoints",
    "vec_env",
    "env_kwargs",
)
#: Preset fields this command sets itself.
RESERVED_FIELDS = ("name", "seed", "tensorboard_log", "verbose")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytl-train",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog="Any preset field may be given as --field-name VALUE (see hytl_sb3.presets.MethodPreset).",
    )
    parser.add_argument("--env", help="task id, e.g. HyTL-Lift-v0")
    parser.add_argument("--algo", help="preset: sac, maple, maple-way, maple-ltl2action, traps-tf-ltl, hytl")
    parser.add_argument(
        "--profile",
        choices=tuple(PROFILES),
        help="learning settings on top of the preset: paper (MAPLE's scale, the default) or cpu "
        "(measured to learn fastest on a few CPU cores; see hytl_sb3.presets.PROFILES)",
    )
    parser.add_argument("--steps", type=int, help="low-level environment steps to train for")
    parser.add_argument("--seed", type=int, help="random seed (default 0)")
    parser.add_argument("--n-envs", type=int, help="parallel environments (default 1)")
    parser.add_argument("--out", type=Path, help="run folder to create")
    parser.add_argument(
        "--resume", type=Path, metavar="RUN_DIR", help="continue a run from its last checkpoint"
    )
    parser.add_argument("--config", type=Path, help="TOML or YAML file of options and preset fields")
    parser.add_argument(
        "--eval-every", type=int, help="low-level steps between evaluations (default steps/10)"
    )
    parser.add_argument("--eval-episodes", type=int, help="deterministic episodes per evaluation (default 5)")
    parser.add_argument(
        "--checkpoint-every", type=int, help="low-level steps between checkpoints (default steps/10)"
    )
    parser.add_argument("--keep-checkpoints", type=int, help="newest checkpoints to keep (default 2)")
    parser.add_argument(
        "--vec-env", choices=("auto", "dummy", "subproc"), help="vector env kind (default auto)"
    )
    parser.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="env constructor argument (repeatable)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (default 1: small networks on a shared CPU are fastest single-threaded)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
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


def _env_kwargs(items: Sequence[str]) -> dict[str, Any]:
    import yaml

    kwargs: dict[str, Any] = {}
    for item in items:
        key, separator, value = item.partition("=")
        if not separator:
            raise UsageError(f"--env-kwarg {item!r} is not KEY=VALUE")
        kwargs[key] = yaml.safe_load(value)
    return kwargs


def resolve(argv: Sequence[str] | None = None) -> tuple[dict[str, Any], Any]:
    """Parse the command line (and config file) into the run options and the preset.

    :raises UsageError: naming the bad option and listing the valid ones.
    """
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    overrides = _parse_extra(extra)
    file_values = load_config_file(args.config) if args.config else {}
    options = {key: file_values.pop(key) for key in list(file_values) if key in RUN_OPTIONS}
    for key in RUN_OPTIONS:
        value = getattr(args, key, None)
        if value is not None and key != "env_kwargs":
            options[key] = value
    if args.env_kwarg:
        options["env_kwargs"] = {**options.get("env_kwargs", {}), **_env_kwargs(args.env_kwarg)}

    preset_fields = set(field_types(type(check_preset("hytl")))) - set(RESERVED_FIELDS)
    for source in (file_values, overrides):
        unknown = sorted(set(source) - preset_fields)
        if unknown:
            valid = sorted(
                {action.dest for action in parser._actions if action.dest != "help"} | preset_fields
            )
            raise UsageError(
                f"unknown option(s) {', '.join('--' + name.replace('_', '-') for name in unknown)}; "
                f"valid options: {', '.join('--' + name.replace('_', '-') for name in valid)}"
            )
    options["preset_overrides"] = {**file_values, **overrides}
    return options, args


def _stop_on_signal() -> tuple[BaseCallback, types.SimpleNamespace]:
    """A callback that ends training at the next env step when SIGINT/SIGTERM arrives.

    Training then stops between steps and is checkpointed. A second signal aborts at once
    (``KeyboardInterrupt``) without writing a new checkpoint: the last one is kept.
    """
    received = types.SimpleNamespace(signal=None, aborted=False)

    def handler(signum: int, frame: Any) -> None:
        if received.signal is not None:
            received.aborted = True
            raise KeyboardInterrupt
        received.signal = signum
        print(f"\nhytl-train: {signal.Signals(signum).name} received, checkpointing...", file=sys.stderr)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)

    class StopOnSignal(BaseCallback):
        def _on_step(self) -> bool:
            if received.signal is None:
                return True
            store_pending_transition(self)
            return False

    return StopOnSignal(), received


def truncate_evaluations(path: Path, low_level_steps: int) -> None:
    """Drop the rows of ``evaluations.csv`` made after ``low_level_steps`` (atomically)."""
    if not path.is_file():
        return
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
        fields = list(rows[0]) if rows else []
    kept = [row for row in rows if int(float(row["low_level_steps"])) <= low_level_steps]
    if len(kept) == len(rows):
        return
    staging = path.with_name(f".{path.name}.tmp")
    with staging.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(kept)
    os.replace(staging, path)


def _save_final(model: HybridSAC, run_dir: Path) -> Path:
    staging = run_dir / f".tmp_{FINAL_MODEL}"
    model.save(staging)
    os.replace(staging, run_dir / FINAL_MODEL)
    return run_dir / FINAL_MODEL


def train(argv: Sequence[str] | None = None) -> Path:
    """Run ``hytl-train`` with the given arguments; returns the run folder.

    :raises UsageError: for bad arguments, an existing run folder, a bad checkpoint.
    """
    options, args = resolve(argv)
    if args.threads:
        th.set_num_threads(args.threads)

    if args.resume is not None:
        given = [
            f"--{key.replace('_', '-')}"
            for key in ("env", "algo", "profile", "seed", "n_envs", "out", "config")
        ]
        given = [flag for flag in given if getattr(args, flag[2:].replace("-", "_")) is not None]
        given += [f"--{name.replace('_', '-')}" for name in options["preset_overrides"]]
        if given:
            raise UsageError(
                f"--resume continues a run with its recorded configuration; drop {', '.join(given)} "
                "(only --steps, --threads and --no-progress may change)"
            )
        run_dir = args.resume
        config = read_run_config(run_dir)
        if args.steps is not None:
            config["steps"] = args.steps
        try:
            checkpoint = latest_checkpoint(run_dir)
            state = read_state(checkpoint)
        except CheckpointError as error:
            raise UsageError(f"cannot resume {run_dir}: {error}") from error
        preset = preset_from_json(config["preset"])
        config.setdefault("resumed", []).append(
            {
                "from_low_level_steps": state["low_level_steps"],
                "command": sys.argv if argv is None else ["hytl-train", *argv],
                "time": datetime.datetime.now().isoformat(timespec="seconds"),
            }
        )
        write_run_config(run_dir, config)
    else:
        for required in ("env", "algo", "steps", "out"):
            if options.get(required) is None and not (required == "out" and args.out):
                raise UsageError(f"--{required} is required (or --resume RUN_DIR)")
        run_dir = args.out
        if (run_dir / "config.json").exists():
            raise UsageError(
                f"{run_dir} already holds a run; continue it with --resume {run_dir} or pick a new --out"
            )
        env_id = check_env_id(options["env"])
        seed = int(options.get("seed", 0))
        profile = options.get("profile", "paper")
        try:
            preset = apply_overrides(
                get_preset(check_preset(options["algo"]), profile), options["preset_overrides"]
            )
        except ValueError as error:
            raise UsageError(str(error)) from error
        preset = dataclasses.replace(preset, seed=seed)
        steps = int(options["steps"])
        if steps <= 0:
            raise UsageError(f"--steps must be positive, got {steps}")
        config = {
            "env_id": env_id,
            "algo": preset.name,
            "profile": profile,
            "steps": steps,
            "seed": seed,
            "n_envs": int(options.get("n_envs", 1)),
            "vec_env": options.get("vec_env", "auto"),
            "env_kwargs": options.get("env_kwargs", {}),
            "eval_every": int(options.get("eval_every") or max(steps // 10, 1)),
            "eval_episodes": int(options.get("eval_episodes", 5)),
            "checkpoint_every": int(options.get("checkpoint_every") or max(steps // 10, 1)),
            "keep_checkpoints": int(options.get("keep_checkpoints", 2)),
            "preset": preset_to_json(preset),
            "versions": package_versions(),
            "command": sys.argv if argv is None else ["hytl-train", *argv],
            "created": datetime.datetime.now().isoformat(timespec="seconds"),
        }
        run_dir.mkdir(parents=True, exist_ok=True)
        write_run_config(run_dir, config)
        checkpoint, state = None, {}

    env = make_vec_env(
        config["env_id"], preset, config["n_envs"], config["seed"], config["env_kwargs"], config["vec_env"]
    )
    eval_env = make_vec_env(config["env_id"], preset, 1, None, config["env_kwargs"], "dummy")
    try:
        if checkpoint is None:
            model = make_model(preset, env)
        else:
            model = HybridSAC.load(checkpoint / "model.zip", env=env, device=preset.device)
            if (checkpoint / "replay_buffer.pkl").is_file():
                load_replay_buffer(model, checkpoint / "replay_buffer.pkl")
        session = len(list((run_dir / "logs").glob("session_*"))) if (run_dir / "logs").is_dir() else 0
        model.set_logger(configure(str(run_dir / "logs" / f"session_{session}"), ["csv", "tensorboard"]))
        if checkpoint is not None:
            # A resumed session draws fresh episodes and noise (not the first session's again),
            # and forgets evaluations made after the checkpoint it continues from.
            model.set_random_seed(config["seed"] + 1000 * session)
            env.seed(config["seed"] + 1000 * session)
            truncate_evaluations(run_dir / EVALUATIONS, state["low_level_steps"])

        counter = LowLevelStepCounter(config["steps"], state.get("counters"))
        checkpoints = PeriodicCheckpoint(
            counter, config["checkpoint_every"], run_dir, config["keep_checkpoints"]
        )
        stop, received = _stop_on_signal()
        callbacks = CallbackList(
            [
                counter,
                stop,
                LowLevelProgressBar(counter, disable=args.no_progress),
                PeriodicEvaluation(
                    counter,
                    config["eval_every"],
                    eval_env,
                    config["eval_episodes"],
                    run_dir / EVALUATIONS,
                    seed=10_000 + config["seed"],
                ),
                checkpoints,
            ]
        )
        remaining = max(config["steps"] - counter.low_level_steps, 0)
        if remaining > 0:
            try:
                # Every primitive call takes >= 1 low-level step, so `remaining` calls is an upper
                # bound; the counter stops training when the low-level budget is spent.
                model.learn(
                    remaining, callback=callbacks, log_interval=1, reset_num_timesteps=checkpoint is None
                )
            except KeyboardInterrupt:
                if received.aborted or received.signal is None:
                    print(f"hytl-train: aborted; the last checkpoint in {run_dir} is kept", file=sys.stderr)
                    raise SystemExit(128 + int(received.signal or signal.SIGINT)) from None
                received.signal = received.signal or signal.SIGINT
        model.logger.dump(model.num_timesteps)  # what was recorded since the last episode's dump
        checkpoints.init_callback(model)
        saved = checkpoints.save()
        if received.signal is not None:
            print(
                f"hytl-train: stopped at {counter.low_level_steps} low-level steps; checkpoint {saved}; "
                f"continue with: hytl-train --resume {run_dir}",
                file=sys.stderr,
            )
            raise SystemExit(128 + int(received.signal))
        _save_final(model, run_dir)
        print(
            f"hytl-train: {counter.low_level_steps} low-level steps, {counter.primitive_calls} primitive calls, "
            f"{counter.episodes} episodes, recent success rate {counter.success_rate:.2f}; run folder {run_dir}"
        )
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        env.close()
        eval_env.close()
    return run_dir


main = console_entry(train)


if __name__ == "__main__":
    main()
