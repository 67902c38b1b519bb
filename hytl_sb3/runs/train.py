"""Training a run: start it in a new run folder, or continue it from its last checkpoint.

:func:`train_run` and :func:`resume_run` are what ``hytl-train`` and a sweep's trials call. A
session trains until the run's low-level budget is spent, evaluating and checkpointing on the
way; SIGINT/SIGTERM stops it between two env steps with a checkpoint (a second signal aborts at
once and keeps the previous checkpoint).
"""

from __future__ import annotations

import dataclasses
import datetime
import signal
import sys
import types
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.presets import MethodPreset, make_model
from hytl_sb3.runs.callbacks import (
    LowLevelProgressBar,
    LowLevelStepCounter,
    PeriodicCheckpoint,
    PeriodicEvaluation,
    store_pending_transition,
)
from hytl_sb3.runs.checkpoints import Checkpoint, latest_checkpoint, load_replay_buffer, read_state
from hytl_sb3.runs.envs import make_vec_env
from hytl_sb3.runs.folder import RunError, RunFolder
from hytl_sb3.runs.options import RunOptions, package_versions, preset_from_json, preset_to_json

#: Periodic evaluations start their episodes from ``EVAL_SEED_OFFSET + seed``.
EVAL_SEED_OFFSET = 10_000
#: Session ``K`` of a resumed run reseeds the model and envs with ``seed + SESSION_SEED_STRIDE · K``.
SESSION_SEED_STRIDE = 1000


class Interrupted(SystemExit):
    """Training stopped by a signal (exit status 128 + signal); the run can be resumed."""


def _now() -> str:
    return datetime.datetime.now().isoformat(timespec="seconds")


def run_options_of(config: dict[str, Any]) -> RunOptions:
    """The :class:`RunOptions` recorded in a run's ``config.json``."""
    names = set(RunOptions.names()) - {"env"}
    return RunOptions.from_mapping(
        {"env": config.get("env_id"), **{key: config[key] for key in names if key in config}},
        where="config.json",
    )


def train_run(
    run: RunFolder,
    options: RunOptions,
    preset: MethodPreset,
    *,
    command: Sequence[str] | None = None,
    threads: int | None = None,
    progress: bool = True,
) -> RunFolder:
    """Start a run in a new run folder and train it to its budget.

    :param run: the run folder to create (it must not hold a run)
    :param options: the run options (checked and completed with :meth:`RunOptions.resolved`)
    :param preset: the method (e.g. ``options.preset(overrides)``); its seed is the run's
    :param command: the command line recorded in ``config.json`` (default ``sys.argv``)
    :param threads: torch threads of this process (``None``: leave torch's setting)
    :param progress: show a progress bar
    :raises RunError: for bad options or a folder that already holds a run
    :raises Interrupted: when a signal stopped training (a checkpoint was written)
    """
    options = options.resolved()
    if run.is_run():
        raise RunError(f"{run} already holds a run; continue it with --resume {run} or pick a new --out")
    preset = dataclasses.replace(preset, seed=options.seed)
    config = {
        **{key: value for key, value in options.as_dict().items() if key != "env"},
        "env_id": options.env,
        "algo": preset.name,
        "preset": preset_to_json(preset),
        "versions": package_versions(),
        "command": list(command if command is not None else sys.argv),
        "created": _now(),
    }
    run.path.mkdir(parents=True, exist_ok=True)
    run.write_config(config)
    return _train_session(run, options, preset, None, {}, threads, progress)


def resume_run(
    run: RunFolder,
    steps: int | None = None,
    *,
    command: Sequence[str] | None = None,
    threads: int | None = None,
    progress: bool = True,
) -> RunFolder:
    """Continue a run from its newest complete checkpoint with its recorded configuration.

    :param steps: a new low-level budget (``None``: the recorded one)
    :raises RunError: if the folder holds no run or no usable checkpoint
    :raises Interrupted: when a signal stopped training (a checkpoint was written)
    """
    config = run.read_config()
    if steps is not None:
        config["steps"] = steps
    try:
        checkpoint = latest_checkpoint(run)
        state = read_state(checkpoint)
        options = run_options_of(config).resolved()
        preset = preset_from_json(config.get("preset", {}))
    except RunError as error:
        raise RunError(f"cannot resume {run}: {error}") from error
    config.setdefault("resumed", []).append(
        {
            "from_low_level_steps": state["low_level_steps"],
            "command": list(command if command is not None else sys.argv),
            "time": _now(),
        }
    )
    run.write_config(config)
    return _train_session(run, options, preset, checkpoint, state, threads, progress)


@contextmanager
def _stop_on_signal() -> Iterator[tuple[BaseCallback, types.SimpleNamespace]]:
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

    class StopOnSignal(BaseCallback):
        def _on_step(self) -> bool:
            if received.signal is None:
                return True
            store_pending_transition(self)
            return False

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    try:
        yield StopOnSignal(), received
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _model(
    run: RunFolder, options: RunOptions, preset: MethodPreset, env: Any, checkpoint: Checkpoint | None
) -> HybridSAC:
    """A new model, or the checkpoint's with its replay buffer, logging to a new session folder."""
    if checkpoint is None:
        model = make_model(preset, env)
    else:
        model = HybridSAC.load(checkpoint.model, env=env, device=preset.device)
        if checkpoint.replay_buffer.is_file():
            load_replay_buffer(model, checkpoint.replay_buffer)
    session, log_dir = run.next_session()
    model.set_logger(configure(str(log_dir), ["csv", "tensorboard"]))
    if checkpoint is not None:
        # A resumed session draws fresh episodes and noise (not the first session's again).
        model.set_random_seed(options.seed + SESSION_SEED_STRIDE * session)
        env.seed(options.seed + SESSION_SEED_STRIDE * session)
    return model


def _train_session(
    run: RunFolder,
    options: RunOptions,
    preset: MethodPreset,
    checkpoint: Checkpoint | None,
    state: dict[str, Any],
    threads: int | None,
    progress: bool,
) -> RunFolder:
    if threads:
        th.set_num_threads(threads)
    env = make_vec_env(options.env, preset, options.n_envs, options.seed, options.env_kwargs, options.vec_env)
    eval_env = make_vec_env(options.env, preset, 1, None, options.env_kwargs, "dummy")
    try:
        model = _model(run, options, preset, env, checkpoint)
        if checkpoint is not None:
            # Evaluations made after the checkpoint belong to a history this session replaces.
            run.truncate_evaluations(state["low_level_steps"])
        counter = LowLevelStepCounter(options.steps, state.get("counters"))
        checkpoints = PeriodicCheckpoint(counter, options.checkpoint_every, run, options.keep_checkpoints)
        evaluation = PeriodicEvaluation(
            counter,
            options.eval_every,
            eval_env,
            options.eval_episodes,
            run,
            seed=EVAL_SEED_OFFSET + options.seed,
        )
        with _stop_on_signal() as (stop, received):
            callbacks = CallbackList(
                [counter, stop, LowLevelProgressBar(counter, disable=not progress), evaluation, checkpoints]
            )
            remaining = max(options.steps - counter.low_level_steps, 0)
            if remaining > 0:
                try:
                    # Every primitive call takes >= 1 low-level step, so `remaining` calls is an upper
                    # bound; the counter stops training when the low-level budget is spent.
                    model.learn(
                        remaining, callback=callbacks, log_interval=1, reset_num_timesteps=checkpoint is None
                    )
                except KeyboardInterrupt:
                    if received.aborted or received.signal is None:
                        print(f"hytl-train: aborted; the last checkpoint in {run} is kept", file=sys.stderr)
                        raise Interrupted(128 + int(received.signal or signal.SIGINT)) from None
                    received.signal = received.signal or signal.SIGINT
            model.logger.dump(model.num_timesteps)  # what was recorded since the last episode's dump
            checkpoints.init_callback(model)
            saved = checkpoints.save()
            if received.signal is not None:
                print(
                    f"hytl-train: stopped at {counter.low_level_steps} low-level steps; checkpoint "
                    f"{saved.path}; continue with: hytl-train --resume {run}",
                    file=sys.stderr,
                )
                raise Interrupted(128 + int(received.signal))
        run.save_final_model(model)
        print(
            f"hytl-train: {counter.low_level_steps} low-level steps, {counter.primitive_calls} primitive calls, "
            f"{counter.episodes} episodes, recent success rate {counter.success_rate:.2f}; run folder {run}"
        )
    finally:
        env.close()
        eval_env.close()
    return run
