"""Training runs: the run folder, the run options, training and resuming, checkpoints, evaluation.

:class:`RunFolder` alone knows where a run keeps each file; :class:`RunOptions` alone holds every
run option and its default; :func:`train_run` and :func:`resume_run` train. The command line
(:mod:`hytl_sb3.cli`) and sweeps (:mod:`hytl_sb3.sweep`) are built on these.
"""

from hytl_sb3.runs.exported import ExportedEvaluations, find_curve_sources
from hytl_sb3.runs.folder import Checkpoint, RunError, RunFolder, RunLocked, find_runs
from hytl_sb3.runs.options import RunOptions
from hytl_sb3.runs.train import Interrupted, resume_run, train_run

__all__ = [
    "Checkpoint",
    "ExportedEvaluations",
    "Interrupted",
    "RunError",
    "RunFolder",
    "RunLocked",
    "RunOptions",
    "find_curve_sources",
    "find_runs",
    "resume_run",
    "train_run",
]
