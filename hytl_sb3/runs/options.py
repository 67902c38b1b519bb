"""The options of a training run: every one of them, with its type, default and help, in one place.

:class:`RunOptions` is what ``hytl-train`` builds from its command line and ``--config`` file,
what a sweep builds from its grid file, and what ``config.json`` records. The preset's own fields
(:class:`hytl_sb3.presets.MethodPreset`: the method fields and the HybridSAC arguments) are
separate: they configure the method, these the run.
"""

from __future__ import annotations

import dataclasses
import json
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Literal

from hytl_envs.registration import ENV_IDS
from hytl_sb3.config import build, check_values, field_types
from hytl_sb3.presets import PRESETS, PROFILES, MethodPreset, get_preset
from hytl_sb3.runs.folder import RunError

#: Preset fields a run sets itself (a user may not override them).
RESERVED_PRESET_FIELDS = ("seed", "tensorboard_log", "verbose")
#: ``config.json``'s ``preset_version``: 2 records the preset as :meth:`MethodPreset.fields`
#: writes it; a run without it (version 1) recorded MAPLE's discrete entropy scales where it
#: meant the task's own; 3 records ``waypoint_guidance`` and the resolved guidance weight. A run
#: of an earlier version that planned waypoints was guided by the released code's term.
PRESET_VERSION = 3
#: Packages whose versions are saved with every run.
VERSIONED_PACKAGES = (
    "hytl",
    "stable-baselines3",
    "sb3-contrib",
    "gymnasium",
    "robosuite",
    "mujoco",
    "torch",
    "numpy",
)
VecEnvKind = Literal["auto", "dummy", "subproc"]


@dataclass(frozen=True)
class RunOptions:
    """Everything that defines a training run besides its preset's fields.

    ``None`` for an interval means "a tenth of ``steps``" (:meth:`resolved` fills it in).
    """

    env: str | None = field(default=None, metadata={"help": "task id, e.g. HyTL-Lift-v0", "required": True})
    algo: str | None = field(
        default=None,
        metadata={"help": "preset: " + ", ".join(PRESETS), "required": True, "metavar": "PRESET"},
    )
    profile: Literal[tuple(PROFILES)] = field(  # type: ignore[valid-type]
        default="paper",
        metadata={
            "help": "learning settings on top of the preset: paper (MAPLE's method and scale, the "
            "default), cpu (a few CPU cores, with the measured learner fixes) or cpu-maple (MAPLE's "
            "update at the cpu scale); see hytl_sb3.presets.PROFILES and docs/learning/ablations.md"
        },
    )
    steps: int | None = field(
        default=None, metadata={"help": "low-level environment steps to train for", "required": True}
    )
    seed: int = field(default=0, metadata={"help": "random seed (default 0)"})
    n_envs: int = field(default=1, metadata={"help": "parallel environments (default 1)"})
    eval_every: int | None = field(
        default=None, metadata={"help": "low-level steps between evaluations (default steps/10)"}
    )
    eval_episodes: int = field(
        default=5, metadata={"help": "deterministic episodes per evaluation (default 5)"}
    )
    checkpoint_every: int | None = field(
        default=None, metadata={"help": "low-level steps between checkpoints (default steps/10)"}
    )
    keep_checkpoints: int = field(
        default=2, metadata={"help": "newest intact checkpoints to keep (default 2)"}
    )
    keep_every: int | None = field(
        default=None,
        metadata={
            "help": "also keep the first checkpoint after every N low-level steps, as a milestone "
            "for hytl-eval and hytl-explain, without its replay buffer (default steps/10)",
            "metavar": "N",
        },
    )
    vec_env: VecEnvKind = field(
        default="auto", metadata={"help": "vector env kind (default auto: subprocesses when n_envs > 1)"}
    )
    env_kwargs: dict = field(default_factory=dict, metadata={"help": "env constructor argument"})
    demos: int = field(
        default=0,
        metadata={
            "help": "put N episodes of the task's scripted policy into the replay buffer before "
            "training (prior data, outside the paper's methods; default 0)",
            "metavar": "N",
        },
    )

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(option.name for option in dataclasses.fields(cls))

    @classmethod
    def types(cls) -> dict[str, Any]:
        return field_types(cls)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "run options") -> RunOptions:
        """Options from a table (a config file, a sweep table, ``config.json``), each checked.

        :raises RunError: naming an unknown key or a value of the wrong type.
        """
        try:
            return build(cls, values)
        except ValueError as error:
            raise RunError(f"{where}: {error}") from error

    def missing(self) -> list[str]:
        """The required options that are not set."""
        return [
            option.name
            for option in dataclasses.fields(self)
            if option.metadata.get("required") and getattr(self, option.name) is None
        ]

    def resolved(self) -> RunOptions:
        """These options checked, with the intervals' defaults filled in.

        :raises RunError: for a missing required option, an unknown env id or preset, or a
            non-positive count.
        """
        if self.missing():
            raise RunError(f"--{self.missing()[0].replace('_', '-')} is required (or --resume RUN_DIR)")
        check_env_id(self.env)
        check_preset(self.algo)
        steps = int(self.steps)
        for name in (
            "steps",
            "n_envs",
            "eval_every",
            "eval_episodes",
            "checkpoint_every",
            "keep_checkpoints",
            "keep_every",
        ):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise RunError(f"--{name.replace('_', '-')} must be positive, got {value}")
        if self.demos < 0:
            raise RunError(f"--demos must be 0 or more, got {self.demos}")
        return dataclasses.replace(
            self,
            eval_every=self.eval_every or max(steps // 10, 1),
            checkpoint_every=self.checkpoint_every or max(steps // 10, 1),
            keep_every=self.keep_every or max(steps // 10, 1),
        )

    def preset(self, overrides: Mapping[str, Any] | None = None) -> MethodPreset:
        """The run's preset: ``algo`` under ``profile``, with ``overrides`` and this run's seed.

        :raises RunError: for an unknown preset field or a value of the wrong type.
        """
        overrides = dict(overrides or {})
        reserved = sorted(set(overrides) & set(RESERVED_PRESET_FIELDS))
        if reserved:
            raise RunError(f"preset field(s) {reserved} are set by the run itself")
        try:
            checked = check_values(preset_field_types(), overrides, "the preset")
            preset = get_preset(check_preset(self.algo), self.profile, self.env, **checked)
        except ValueError as error:
            raise RunError(str(error)) from error
        return preset.with_fields({"seed": self.seed})

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: HybridSAC arguments that take objects (a noise process, a buffer class), which no command line,
#: file or ``config.json`` can hold: Python callers pass them to ``make_model``.
OBJECT_ARGUMENTS = ("action_noise", "replay_buffer_class")


def preset_field_types() -> dict[str, Any]:
    """The preset fields a user may set as values, with their types: the method fields and the
    HybridSAC arguments (:meth:`MethodPreset.field_types`) but :data:`RESERVED_PRESET_FIELDS` and
    :data:`OBJECT_ARGUMENTS`."""
    return {
        name: annotation
        for name, annotation in MethodPreset.field_types().items()
        if name not in RESERVED_PRESET_FIELDS + OBJECT_ARGUMENTS
    }


def preset_field_names() -> list[str]:
    """The names of :func:`preset_field_types`, sorted."""
    return sorted(preset_field_types())


def with_overrides(preset: MethodPreset, overrides: Mapping[str, Any]) -> MethodPreset:
    """The preset with ``overrides`` from a command line or a file, each checked and converted.

    :raises ValueError: for an unknown field (listing the valid ones) or a value of the wrong type.
    """
    return preset.with_fields(check_values(preset_field_types(), overrides, "the preset"))


def check_env_id(env_id: str | None) -> str:
    """The env id, or a :class:`RunError` listing the valid ones.

    Only the registered HyTL ids pass, so a ``module:Env`` string never reaches ``gymnasium.make``.
    """
    if env_id not in ENV_IDS:
        raise RunError(f"unknown env id {env_id!r}; valid ids: {', '.join(ENV_IDS)}")
    return env_id


def check_preset(name: str | None) -> MethodPreset:
    """The preset of that name, or a :class:`RunError` listing the valid ones."""
    if name not in PRESETS:
        raise RunError(f"unknown --algo {name!r}; valid presets: {', '.join(PRESETS)}")
    return PRESETS[name]


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a run depends on, and Python's."""
    versions = {"python": platform.python_version()}
    for package in VERSIONED_PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def preset_to_json(preset: MethodPreset) -> dict[str, Any]:
    """A preset as one flat table of JSON-friendly values (:meth:`MethodPreset.fields`)."""
    return json.loads(json.dumps(preset.fields()))


def preset_from_json(values: Mapping[str, Any], version: int = PRESET_VERSION) -> MethodPreset:
    """The inverse of :func:`preset_to_json` (lists become the tuples the fields declare).

    Exactly the recorded HybridSAC arguments are passed on; one a run did not record keeps
    HybridSAC's default.

    :param version: the run's ``preset_version`` (:data:`PRESET_VERSION`)
    :raises RunError: for an unknown field or a value of the wrong type.
    """
    values = dict(values)
    name = values.pop("name", None)
    if not isinstance(name, str):
        raise RunError("the run's recorded preset has no name")
    if version < 2 and values.get("discrete_entropy_scales") in ([0.97, 0.5], (0.97, 0.5)):
        del values["discrete_entropy_scales"]  # version 1 recorded the default for the task's own
    if version < 3 and values.get("use_waypoints"):
        values.setdefault("waypoint_guidance", "released")  # the only guidance before version 3
    try:
        checked = check_values(MethodPreset.field_types(), values, "the run's recorded preset")
        return MethodPreset(name, hyperparameters={}).with_fields(checked)
    except ValueError as error:
        raise RunError(f"the run's recorded preset: {error}") from error
