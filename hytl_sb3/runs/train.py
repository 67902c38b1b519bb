"""Training a run: start it in a new run folder, or continue it from its last checkpoint.

:func:`train_run` and :func:`resume_run` are what ``hytl-train`` and a sweep's trials call. A
session trains until the run's low-level budget is spent, evaluating and checkpointing on the
way; SIGINT/SIGTERM stops it between two env steps with a checkpoint (a second signal aborts at
once and keeps the previous checkpoint).
"""

from __future__ import annotations

import dataclasses
import datetime
import shutil
import signal
import sys
import types
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.presets import MethodPreset, make_model, required_env_kwargs
from hytl_sb3.runs.callbacks import (
    LowLevelProgressBar,
    LowLevelStepCounter,
    PeriodicCheckpoint,
    PeriodicEvaluation,
)
from hytl_sb3.runs.checkpoints import load_checkpoint, newest_intact, remove_staging
from hytl_sb3.runs.demos import add_demonstrations
from hytl_sb3.runs.envs import make_vec_env
from hytl_sb3.runs.folder import RunError, RunFolder
from hytl_sb3.runs.models import read_run, report_skipped
from hytl_sb3.runs.options import PRESET_VERSION, RunOptions, package_versions, preset_to_json

#: Periodic evaluations start their episodes from ``EVAL_SEED_OFFSET + seed``.
EVAL_SEED_OFFSET = 10_000
#: Session ``K`` of a resumed run reseeds the model and envs with ``seed + SESSION_SEED_STRIDE · K``.
SESSION_SEED_STRIDE = 1000


class Interrupted(SystemExit):
    """Training stopped by a signal (exit status 128 + signal); the run can be resumed."""


def _now() -> str:
    return datetime.datetime.now().isoformat(timespec="seconds")


def _add_demonstrations(model: HybridSAC, options: RunOptions) -> None:
    try:
        demos = add_demonstrations(model, str(options.env), options.demos, options.env_kwargs)
    except ValueError as error:
        raise RunError(f"--demos: {error}") from error
    print(
        f"hytl-train: {demos.transitions} transitions of {demos.episodes} scripted episodes "
        f"({demos.successes} successful, {demos.low_level_steps} low-level steps) in the replay buffer",
        flush=True,
    )


def _with_required_env_kwargs(options: RunOptions, preset: MethodPreset) -> RunOptions:
    """The options with the env arguments the preset needs (:func:`required_env_kwargs`) added
    where the caller did not set them; ``config.json`` records the result, so a resumed or
    evaluated run makes the same env."""
    added = {
        name: value
        for name, value in required_env_kwargs(preset, options.env).items()
        if name not in options.env_kwargs
    }
    if not added:
        return options
    shown = ", ".join(f"{name}={value}" for name, value in added.items())
    print(
        f"hytl-train: env kwarg {shown}: the critic's target ends at the time limit "
        "(bootstrap_time_limits=False), so the state shows the time left",
        flush=True,
    )
    return dataclasses.replace(options, env_kwargs={**options.env_kwargs, **added})


def train_run(
    run: RunFolder,
    options: RunOptions,
    preset: MethodPreset,
    *,
    command: Sequence[str] | None = None,
    threads: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> RunFolder:
    """Start a run in a new run folder and train it to its budget.

    The folder is locked for the whole run. ``config.json`` is written only once the envs and
    the model are built, so a run whose set-up fails leaves nothing that blocks the corrected
    command.

    :param run: the run folder to create (it must not hold a run)
    :param options: the run options (checked and completed with :meth:`RunOptions.resolved`)
    :param preset: the method (e.g. ``options.preset(overrides)``); its seed is the run's
    :param command: the command line recorded in ``config.json`` (default ``sys.argv``)
    :param threads: torch threads of this process (``None``: leave torch's setting)
    :param progress: show a progress bar
    :param overwrite: replace a run that has no checkpoint yet (a run with one is never replaced)
    :raises RunError: for bad options, a folder that holds a run, or one another process trains
    :raises Interrupted: when a signal stopped training (a checkpoint was written)
    """
    options = _with_required_env_kwargs(options.resolved(), preset)
    preset = preset.with_fields({"seed": options.seed})
    created = not run.path.exists()
    try:
        with run.lock():
            if run.is_run():
                if not overwrite:
                    raise RunError(
                        f"{run} already holds a run; continue it with --resume {run}, pick a new --out, "
                        "or replace it with --overwrite if it has no checkpoint"
                    )
                if run.checkpoints():
                    raise RunError(f"{run} holds checkpoints: --overwrite replaces only a run without one")
                _clear(run)
            remove_staging(run)
            config = {
                **{key: value for key, value in options.as_dict().items() if key != "env"},
                "env_id": options.env,
                "algo": preset.name,
                "run_id": uuid.uuid4().hex,
                "preset": preset_to_json(preset),
                "preset_version": PRESET_VERSION,
                "versions": package_versions(),
                "command": list(command if command is not None else sys.argv),
                "created": _now(),
            }
            with _Session(options, preset, threads) as session:
                session.model = make_model(preset, session.env)
                if options.demos:
                    _add_demonstrations(session.model, options)
                run.create_config(config)
                session.train(run, config["run_id"], {}, progress, resumed=False)
    except BaseException:
        if created and not run.is_run():
            shutil.rmtree(run.path, ignore_errors=True)  # a set-up that failed: nothing to keep
        raise
    return run


def resume_run(
    run: RunFolder,
    steps: int | None = None,
    *,
    command: Sequence[str] | None = None,
    threads: int | None = None,
    progress: bool = True,
) -> RunFolder:
    """Continue a run from its newest intact checkpoint with its recorded configuration.

    Checkpoints that fail their checks are passed over, each with its reason on stderr; the one
    it resumes from is named on stdout, with its low-level step. ``config.json`` records the new
    session only once the checkpoint is loaded.

    A finished run (its newest intact checkpoint at the budget, its final model saved) is not
    touched: it is reported complete, with the command that extends it (a larger ``--steps``).

    :param steps: a new low-level budget (``None``: the recorded one)
    :raises RunError: if the folder holds no run, a damaged configuration, or no intact checkpoint,
        or another process trains it; a folder that holds no run is left as it was (not created,
        no lock file)
    :raises Interrupted: when a signal stopped training (a checkpoint was written)
    """
    if not run.is_run():  # before the lock, which would create the folder and its lock file
        _read_for_resume(run, steps)
    with run.lock():
        config, options, preset, run_id = _read_for_resume(run, steps)
        remove_staging(run)
        try:
            _, reached = newest_intact(run, run_id)
        except RunError as error:
            raise RunError(f"cannot resume {run}: {error}") from error
        if reached["low_level_steps"] >= options.steps and run.final_model.is_file():
            # (without its final model, a run stopped between its last checkpoint and the model's
            # save: the session below writes it, training nothing)
            _report_complete(run, reached, options.steps)
            return run
        with _Session(options, preset, threads) as session:
            model = session.model = make_model(preset, session.env)
            try:
                checkpoint, state = newest_intact(
                    run,
                    run_id,
                    on_skip=report_skipped("hytl-train"),
                    load=lambda checkpoint, state: load_checkpoint(model, checkpoint, state),
                )
            except RunError as error:
                raise RunError(f"cannot resume {run}: {error}") from error
            config.setdefault("resumed", []).append(
                {
                    "from_low_level_steps": state["low_level_steps"],
                    "checkpoint": checkpoint.name,
                    "command": list(command if command is not None else sys.argv),
                    "time": _now(),
                }
            )
            if steps is not None:
                config["steps"] = steps
            run.write_config(config)
            print(
                f"hytl-train: resuming {run} from checkpoint {checkpoint.name} (low-level step "
                f"{state['low_level_steps']} of a budget of {options.steps})",
                flush=True,
            )
            session.train(run, run_id, state, progress, resumed=True)
    return run


def _read_for_resume(
    run: RunFolder, steps: int | None
) -> tuple[dict[str, Any], RunOptions, MethodPreset, str]:
    try:
        return read_run(run, steps)
    except RunError as error:
        raise RunError(f"cannot resume: {error}") from error


def _report_complete(run: RunFolder, state: dict[str, Any], budget: int) -> None:
    """Say that a run has trained its budget, and how to train it further."""
    counters = state.get("counters", {})
    done = state["low_level_steps"]
    print(
        f"hytl-train: {run} is complete: {done} low-level steps trained of a budget of {budget} "
        f"({counters.get('primitive_calls', '?')} primitive calls, {counters.get('episodes', '?')} "
        f"episodes); nothing to do. To train it further, give a larger budget: "
        f"hytl-train --resume {run} --steps {max(2 * budget, done + 1)}"
    )


def _clear(run: RunFolder) -> None:
    """Empty a run folder (but its lock, which this process holds)."""
    for path in run.path.iterdir():
        if path == run.lock_file:
            continue
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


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
            return received.signal is None

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    try:
        yield StopOnSignal(), received
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


class _Session:
    """One training session: its envs and model, trained to the budget, the envs closed after."""

    def __init__(self, options: RunOptions, preset: MethodPreset, threads: int | None) -> None:
        if threads:
            th.set_num_threads(threads)
        self.options = options
        self.env = make_vec_env(
            options.env, preset, options.n_envs, options.seed, options.env_kwargs, options.vec_env
        )
        try:
            self.eval_env = make_vec_env(options.env, preset, 1, None, options.env_kwargs, "dummy")
        except BaseException:
            self.env.close()
            raise
        self.model: HybridSAC | None = None

    def __enter__(self) -> _Session:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.env.close()
        self.eval_env.close()

    def train(
        self, run: RunFolder, run_id: str, state: dict[str, Any], progress: bool, resumed: bool
    ) -> None:
        options, model, env = self.options, self.model, self.env
        assert model is not None
        session, log_dir = run.next_session()
        model.set_logger(configure(str(log_dir), ["csv", "tensorboard"]))
        if resumed:
            # A resumed session draws fresh episodes and noise (not the first session's again),
            # and evaluations made after the checkpoint belong to a history it replaces.
            model.set_random_seed(options.seed + SESSION_SEED_STRIDE * session)
            env.seed(options.seed + SESSION_SEED_STRIDE * session)
            run.truncate_evaluations(state["low_level_steps"])
        counter = LowLevelStepCounter(options.steps, state.get("counters"))
        checkpoints = PeriodicCheckpoint(counter, run, options, run_id)
        evaluation = PeriodicEvaluation(
            counter,
            options.eval_every,
            self.eval_env,
            options.eval_episodes,
            run,
            seed=EVAL_SEED_OFFSET + options.seed,
        )
        with _stop_on_signal() as (stop, received):
            callbacks = CallbackList(
                [
                    counter,
                    stop,
                    evaluation,
                    checkpoints,
                    LowLevelProgressBar(counter, evaluation, not progress),
                ]
            )
            remaining = max(options.steps - counter.low_level_steps, 0)
            if remaining > 0:
                try:
                    # Every primitive call takes >= 1 low-level step, so `remaining` calls is an upper
                    # bound; the counter stops training when the low-level budget is spent.
                    model.learn(
                        remaining, callback=callbacks, log_interval=1, reset_num_timesteps=not resumed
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
