"""A run's model, made from its ``config.json`` and filled from one of its checkpoints.

Nothing here unpickles: the model is built by :func:`hytl_sb3.presets.make_model` from the
run's validated configuration, then :func:`~hytl_sb3.runs.checkpoints.load_checkpoint` copies the
checkpoint's tensors and counters into it.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

from stable_baselines3.common.vec_env import VecEnv

from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.presets import MethodPreset, make_model
from hytl_sb3.runs.checkpoints import (
    Checkpoint,
    CheckpointError,
    OnSkip,
    checkpoint_for,
    load_checkpoint,
    newest_intact,
    validate_checkpoint,
)
from hytl_sb3.runs.folder import RunError, RunFolder
from hytl_sb3.runs.options import RunOptions, preset_from_json


def report_skipped(tool: str) -> OnSkip:
    """An ``on_skip`` that tells the user, on stderr, which checkpoint was passed over and why."""

    def report(checkpoint: Checkpoint, error: CheckpointError) -> None:
        print(f"{tool}: skipped checkpoint {checkpoint.name}: {error}", file=sys.stderr)

    return report


def run_id_of(config: dict[str, Any]) -> str:
    """The run's id from its ``config.json``.

    :raises RunError: if it has none (the folder was not made by ``hytl-train``)
    """
    run_id = config.get("run_id")
    if not isinstance(run_id, str) or not run_id:
        raise RunError("config.json has no run_id, so hytl-train did not write it")
    return run_id


def run_options_of(config: dict[str, Any]) -> RunOptions:
    """The :class:`RunOptions` recorded in a run's ``config.json``."""
    names = set(RunOptions.names()) - {"env"}
    return RunOptions.from_mapping(
        {"env": config.get("env_id"), **{key: config[key] for key in names if key in config}},
        where="config.json",
    )


def read_run(
    run: RunFolder, steps: int | None = None
) -> tuple[dict[str, Any], RunOptions, MethodPreset, str]:
    """A run's ``config.json``, checked: the table, its options, its preset and its run id.

    :param steps: a new low-level budget instead of the recorded one
    :raises RunError: naming what is wrong (a one-line message)
    """
    config = run.read_config()
    try:
        run_id = run_id_of(config)
        options = run_options_of(config)
        if steps is not None:
            options = dataclasses.replace(options, steps=steps)
        options = options.resolved()
        if not isinstance(config.get("preset"), dict):
            raise RunError("config.json has no preset table")
        preset = preset_from_json(config["preset"], version=config.get("preset_version", 1))
    except RunError as error:
        raise RunError(f"{run}: {error}") from error
    return config, options, preset, run_id


def load_run_model(
    run: RunFolder,
    env: VecEnv,
    checkpoint: str | None = None,
    tool: str = "hytl",
    recorded: tuple[RunOptions, MethodPreset, str] | None = None,
) -> tuple[HybridSAC, Checkpoint]:
    """The run's model with the weights of a checkpoint, for evaluation.

    :param checkpoint: a checkpoint's name, its step count or its folder
        (:func:`~hytl_sb3.runs.checkpoints.checkpoint_for`; ``None``: the newest intact
        checkpoint, which is the final model once training has finished)
    :param tool: the name the skipped checkpoints are reported under
    :param recorded: the run's options, preset and run id, when the caller has read them
        (:func:`read_run`)
    :raises RunError: for a damaged configuration or no usable checkpoint
    """
    options, preset, run_id = recorded if recorded is not None else read_run(run)[1:]
    model = make_model(preset, env)
    if checkpoint is None:
        chosen, state = newest_intact(run, run_id, on_skip=report_skipped(tool))
    else:
        chosen = checkpoint_for(run, checkpoint, interval=options.checkpoint_every)
        state = validate_checkpoint(chosen.path, run_id)
    load_checkpoint(model, chosen, state, replay_buffer=False)
    return model, chosen
