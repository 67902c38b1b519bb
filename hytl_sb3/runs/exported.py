"""A run's evaluations exported on their own: ``<env id>-<method>-seed<N>.csv``.

``hytl-plot --csv-dir`` (and ``scripts/bench_learning.py``) copy each run's ``evaluations.csv``
under that name, the way ``docs/learning`` keeps its curves without the run folders. An
:class:`ExportedEvaluations` reads such a file back as a run that has nothing but its
evaluations, so the figures and tables of ``hytl-plot`` can be redrawn from the committed CSV
files alone::

    hytl-plot docs/learning/lift/HyTL-Lift-v0-hytl-cpu-seed*.csv --out runs/lift.png

Beside it, ``<env id>-<method>-seed<N>.sketches.json`` is the run's ``evaluation_sketches.json``
(the task sketches of its last evaluation's successful episodes), where the run has one: what
the compositionality score across seeds needs.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hytl_sb3.runs.folder import (
    RunError,
    RunFolder,
    find_runs,
    read_evaluation_sketches_file,
    read_evaluations_csv,
)

#: ``<env id>-<method>-seed<N>.csv``: the env id ends at its version (``-v0``), the method is
#: everything up to ``-seed`` (it may hold dashes: ``hytl-cpu-utd2``).
EXPORTED_NAME = re.compile(r"^(?P<env_id>.+?-v\d+)-(?P<algo>.+)-seed(?P<seed>\d+)\.csv$")


def exported_name(config: Mapping[str, Any]) -> str:
    """The file name of a run's exported evaluations, from its ``config.json`` (or the same keys)."""
    return f"{config['env_id']}-{config['algo']}-seed{config['seed']}.csv"


def sketches_name(exported: str | Path) -> str:
    """The name of the sketches file beside an exported evaluations file: ``….sketches.json``."""
    return Path(exported).name.removesuffix(".csv") + ".sketches.json"


@dataclass(frozen=True)
class ExportedEvaluations:
    """One exported ``evaluations.csv``, read as a run: its task, method and seed come from its name.

    It offers the part of :class:`~hytl_sb3.runs.RunFolder` that curves and tables need
    (``read_config``, ``read_evaluations``, ``evaluations_file``, ``read_evaluation_sketches``,
    ``evaluation_sketches_file``: the ``.sketches.json`` file beside it, if there is one).

    :raises RunError: a name that is not ``<env id>-<method>-seed<N>.csv``
    """

    path: Path

    def __post_init__(self) -> None:
        if self.parse_name(self.path) is None:
            raise RunError(
                f"{str(self.path)!r} is not an exported evaluations file: its name must read "
                "<env id>-<method>-seed<N>.csv, e.g. HyTL-Lift-v0-hytl-seed0.csv"
            )

    @staticmethod
    def parse_name(path: str | Path) -> dict[str, Any] | None:
        """``{"env_id", "algo", "seed"}`` from an exported file's name (``None`` for another name)."""
        match = EXPORTED_NAME.match(Path(path).name)
        if match is None:
            return None
        return {"env_id": match["env_id"], "algo": match["algo"], "seed": int(match["seed"])}

    def __str__(self) -> str:
        return str(self.path)

    @property
    def evaluations_file(self) -> Path:
        return self.path

    @property
    def evaluation_sketches_file(self) -> Path:
        return self.path.with_name(sketches_name(self.path))

    def read_evaluation_sketches(self) -> tuple[int, list[list[str]]] | None:
        """The step and sketches of the file beside it (``None`` where it has none).

        :raises RunError: for a malformed file
        """
        return read_evaluation_sketches_file(self.evaluation_sketches_file)

    def read_config(self) -> dict[str, Any]:
        """The task, method and seed the file's name gives (a run folder's ``config.json`` holds more)."""
        config = self.parse_name(self.path)
        assert config is not None  # checked when the object was made
        return config

    def read_evaluations(self) -> dict[str, np.ndarray]:
        """The columns of the file as float arrays (empty for an empty file).

        :raises RunError: the file is missing
        """
        if not self.path.is_file():
            raise RunError(f"{self.path} is missing")
        return read_evaluations_csv(self.path)


def find_curve_sources(paths: Iterable[str | Path]) -> list[RunFolder | ExportedEvaluations]:
    """The runs among ``paths``, as :func:`~hytl_sb3.runs.find_runs` finds them, and the exported files.

    A path named ``<env id>-<method>-seed<N>.csv`` is read as exported evaluations; a folder is
    searched for run folders and for such files outside them. Other files (a sweep's
    ``summary.csv``) are passed over.

    :raises RunError: an exported file and another input are the same task, method and seed
        (plotted together they would count that seed twice)
    """
    sources: list[RunFolder | ExportedEvaluations] = []
    for path in map(Path, paths):
        if path.is_file() and ExportedEvaluations.parse_name(path) is not None:
            sources.append(ExportedEvaluations(path))
            continue
        runs = find_runs([path])
        sources += runs
        if path.is_dir():
            inside = {run.path for run in runs}
            for candidate in sorted(path.rglob("*.csv")):
                if ExportedEvaluations.parse_name(candidate) is not None and not inside & set(
                    candidate.parents
                ):
                    sources.append(ExportedEvaluations(candidate))
    sources = list(dict.fromkeys(sources))
    seen: dict[str, RunFolder | ExportedEvaluations] = {}
    for source in sources:
        name = exported_name(source.read_config())
        other = seen.setdefault(name, source)
        if other is not source and ExportedEvaluations in (type(other), type(source)):
            raise RunError(f"{other} and {source} are both {name[:-4]}; pass only one of them")
    return sources
