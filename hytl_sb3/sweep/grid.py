"""The sweep file: methods × tasks × seeds, and the ``hytl-train`` options of every trial.

A sweep file is TOML or YAML::

    methods = ["maple", "hytl"]          # presets (hytl_sb3.presets.PRESETS)
    tasks = ["HyTL-Stack-v0"]            # task ids
    seeds = 6                            # a count (0..5) or a list of seeds
    cpus_per_trial = 2                   # default: the trial's n_envs
    gpus_per_trial = 0                   # fraction of a GPU per trial (default 0)

    [train]                              # every trial: hytl-train options and preset fields,
    steps = 2_000_000                    # exactly what a hytl-train --config file may hold
    n_envs = 2

    [task."HyTL-PegInsertion-v0"]        # that task's trials (wins over [train])
    steps = 5_000_000
    n_waypoints = 4

    [method.sac]                         # that method's trials (wins over [task.*])
    learning_starts = 1000

Every table is checked like ``hytl-train``'s own config: an unknown key fails listing the valid
ones, a value of the wrong type fails naming the field; ``env``, ``algo`` and ``seed`` come from
the grid and may not be set in a table.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hytl_sb3.config import coerce, field_types, load_config_file
from hytl_sb3.presets import get_preset
from hytl_sb3.runs import RunError, RunFolder, RunOptions
from hytl_sb3.runs.options import check_env_id, check_preset, preset_field_names, with_overrides

#: The run options that come from the grid (methods × tasks × seeds), never from a table.
GRID_OPTIONS = ("env", "algo", "seed")
#: Types of the run options a sweep table may set: every other :class:`~hytl_sb3.runs.RunOptions`
#: field (``steps`` is an integer here: a trial without one is refused).
TRIAL_OPTION_TYPES: dict[str, Any] = {
    name: int if name == "steps" else annotation
    for name, annotation in RunOptions.types().items()
    if name not in GRID_OPTIONS
}

#: Options and preset fields counted in steps, scaled by ``--budget-fraction``. ``learning_starts``
#: and ``entropy_switch_steps`` count primitive calls and gradient steps, but both are fixed
#: fractions of the paper's budget, so a reduced run keeps the shape of the paper's schedule.
SCALED_BY_BUDGET = ("steps", "learning_starts", "entropy_switch_steps")
#: Intervals scaled too, but never below a tenth of the reduced budget: an evaluation costs whole
#: episodes whatever the budget, and must not dominate a 1 % pipeline check.
SCALED_INTERVALS = ("eval_every", "checkpoint_every")


def scale_budget(options: dict[str, Any], fraction: float) -> dict[str, Any]:
    """``options`` with its step counts times ``fraction`` (see :data:`SCALED_BY_BUDGET`).

    An interval of :data:`SCALED_INTERVALS` becomes ``max(interval · F, min(interval, steps · F / 10))``:
    unchanged at ``F = 1``, at most ten evaluations and checkpoints per reduced run.
    """
    if fraction == 1.0:
        return options
    scaled = {
        key: max(1, math.ceil(value * fraction)) if key in SCALED_BY_BUDGET else value
        for key, value in options.items()
    }
    for key in SCALED_INTERVALS:
        if key in options:
            floor = min(options[key], math.ceil(scaled["steps"] / 10))
            scaled[key] = max(1, math.ceil(options[key] * fraction), floor)
    return scaled


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep file.

    :param methods: preset names
    :param tasks: task ids
    :param seeds: seeds (a count ``n`` in the file means ``0..n-1``)
    :param cpus_per_trial: Ray CPUs requested per trial (``None``: the trial's ``n_envs``)
    :param gpus_per_trial: Ray GPUs requested per trial
    :param train: hytl-train options and preset fields of every trial
    :param task: per task id, options that win over ``train``
    :param method: per preset, options that win over ``task``
    """

    methods: tuple[str, ...]
    tasks: tuple[str, ...]
    seeds: tuple[int, ...]
    cpus_per_trial: float | None = None
    gpus_per_trial: float = 0.0
    train: dict[str, Any] = field(default_factory=dict)
    task: dict[str, Any] = field(default_factory=dict)
    method: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Trial:
    """One ``hytl-train`` run of the grid.

    :param task: task id
    :param method: preset name
    :param seed: seed
    :param options: its hytl-train options and preset fields (the trial's ``--config``)
    :param cpus: Ray CPUs requested
    :param gpus: Ray GPUs requested
    """

    task: str
    method: str
    seed: int
    options: dict[str, Any]
    cpus: float
    gpus: float

    @property
    def name(self) -> str:
        """``TASK/METHOD/seed_S``: also the run folder's path under the sweep folder."""
        return f"{self.task}/{self.method}/seed_{self.seed}"

    @property
    def slug(self) -> str:
        """The name as one file name."""
        return re.sub(r"[^A-Za-z0-9_.-]", "__", self.name)

    @property
    def steps(self) -> int:
        return int(self.options["steps"])

    def run_folder(self, sweep_dir: str | Path) -> RunFolder:
        """The trial's run folder, ``SWEEP_DIR/TASK/METHOD/seed_S``."""
        return RunFolder(Path(sweep_dir) / self.task / self.method / f"seed_{self.seed}")

    def run_options(self) -> tuple[RunOptions, dict[str, Any]]:
        """The trial's run options and its preset overrides."""
        names = set(TRIAL_OPTION_TYPES)
        run = {key: value for key, value in self.options.items() if key in names}
        overrides = {key: value for key, value in self.options.items() if key not in names}
        options = RunOptions.from_mapping(
            {"env": self.task, "algo": self.method, "seed": self.seed, **run}, where=self.name
        )
        return options, overrides


def _valid_keys() -> list[str]:
    return sorted(set(TRIAL_OPTION_TYPES) | set(preset_field_names()))


def check_trial_options(options: Mapping[str, Any], method: str, where: str) -> dict[str, Any]:
    """Validate a table of hytl-train options and preset fields as ``hytl-train --config`` would.

    :raises RunError: naming the table, the bad key or value, and listing the valid keys.
    """
    from_grid = sorted(set(options) & set(GRID_OPTIONS))
    if from_grid:
        raise RunError(f"{where}: {', '.join(from_grid)} come(s) from methods/tasks/seeds, not from a table")
    valid = _valid_keys()
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise RunError(f"{where}: unknown key(s) {', '.join(unknown)}; valid keys: {', '.join(valid)}")
    checked: dict[str, Any] = {}
    preset_overrides = {key: value for key, value in options.items() if key not in TRIAL_OPTION_TYPES}
    try:
        for key, value in options.items():
            if key in TRIAL_OPTION_TYPES:
                checked[key] = coerce(value, TRIAL_OPTION_TYPES[key], key)
        with_overrides(check_preset(method), preset_overrides)
    except ValueError as error:
        raise RunError(f"{where}: {error}") from error
    return {**checked, **preset_overrides}


def load_sweep_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep file (see the module docstring).

    :raises RunError: for a missing file, an unknown key, method or task, or a bad value.
    """
    try:
        values = load_config_file(path)
    except ValueError as error:
        raise RunError(str(error)) from error
    types = field_types(SweepConfig)
    unknown = sorted(set(values) - set(types))
    if unknown:
        raise RunError(f"{path}: unknown key(s) {', '.join(unknown)}; valid keys: {', '.join(types)}")
    missing = [name for name in ("methods", "tasks", "seeds") if name not in values]
    if missing:
        raise RunError(f"{path}: {', '.join(missing)} missing (a sweep needs methods, tasks and seeds)")
    if isinstance(values["seeds"], int) and not isinstance(values["seeds"], bool):
        values["seeds"] = list(range(values["seeds"]))
    try:
        config = SweepConfig(**{name: coerce(value, types[name], name) for name, value in values.items()})
    except ValueError as error:
        raise RunError(f"{path}: {error}") from error
    for method in config.methods:
        check_preset(method)
    for task in config.tasks:
        check_env_id(task)
    for table, names in (("task", config.tasks), ("method", config.methods)):
        for name, options in getattr(config, table).items():
            if name not in names:
                raise RunError(
                    f"{path}: [{table}.{name!r}] names no {table} of the grid ({', '.join(names)})"
                )
            if not isinstance(options, dict):
                raise RunError(f"{path}: [{table}.{name!r}] must be a table of options")
    if not (config.methods and config.tasks and config.seeds):
        raise RunError(f"{path}: methods, tasks and seeds must each name at least one")
    if len(set(config.seeds)) != len(config.seeds):
        raise RunError(f"{path}: seeds repeat: {list(config.seeds)}")
    return config


def expand(config: SweepConfig, budget_fraction: float = 1.0, where: str = "sweep") -> list[Trial]:
    """The grid's trials, task-major, each with its merged and validated options.

    :raises RunError: for a table that fails validation or a trial without ``steps``.
    """
    if not 0 < budget_fraction <= 1:
        raise RunError(f"--budget-fraction must be in (0, 1], got {budget_fraction}")
    trials = []
    for task in config.tasks:
        for method in config.methods:
            options = {**config.train, **config.task.get(task, {}), **config.method.get(method, {})}
            label = f"{where}: trial {task}/{method}"
            options = check_trial_options(options, method, label)
            if "steps" not in options:
                raise RunError(f"{label} has no steps: set steps in [train] or its [task.*]/[method.*]")
            if budget_fraction != 1.0:  # the preset's own warm-up and entropy switch shrink too
                preset = get_preset(check_preset(method), options.get("profile", "paper"), task).fields()
                for key in SCALED_BY_BUDGET[1:]:
                    options.setdefault(key, preset[key])
            options = scale_budget(options, budget_fraction)
            cpus = config.cpus_per_trial or float(options.get("n_envs", 1))
            trials += [
                Trial(task, method, seed, dict(options), cpus, config.gpus_per_trial) for seed in config.seeds
            ]
    return trials


def _names(text: str, flag: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise RunError(f"{flag} names nothing: give a comma-separated list")
    return names


def select(
    trials: list[Trial], methods: str | None = None, tasks: str | None = None, seeds: str | None = None
) -> list[Trial]:
    """The trials of the grid whose method, task and seed are in the comma-separated selections
    (``None``: every one of the grid), for running part of a grid now and the rest later.

    :raises RunError: for a selection the grid does not have, listing the grid's values.
    """
    chosen = trials
    for flag, text, key in (
        ("--methods", methods, lambda trial: trial.method),
        ("--tasks", tasks, lambda trial: trial.task),
        ("--seeds", seeds, lambda trial: str(trial.seed)),
    ):
        if text is None:
            continue
        grid = list(dict.fromkeys(key(trial) for trial in trials))
        wanted = _names(text, flag)
        if flag == "--seeds":
            bad = [name for name in wanted if not re.fullmatch(r"-?\d+", name)]
            if bad:
                raise RunError(f"--seeds takes integers, got {', '.join(bad)}")
            wanted = [str(int(name)) for name in wanted]
        missing = [name for name in wanted if name not in grid]
        if missing:
            raise RunError(f"{flag}: {', '.join(missing)} not in the grid; it has {', '.join(grid)}")
        chosen = [trial for trial in chosen if key(trial) in wanted]
    return chosen


def as_json(config: SweepConfig) -> dict[str, Any]:
    """The config as JSON-friendly values, for the sweep's manifest."""
    return dataclasses.asdict(config)
