"""HyTL's learning side: a Stable-Baselines3 extension (sb3-contrib style).

Modules, from the bottom layer up (each imports only its own layer and the ones listed before
it; ``tests/test_layers.py`` checks it):

* :mod:`hytl_sb3.config` and :mod:`hytl_sb3.metrics` (leaves): dataclass validation of options,
  the task-sketch and learning-curve metrics;
* :mod:`hytl_sb3.task_representation`: HyTL's LTL Transformer, LTL2Action's R-GCN and the
  features extractor;
* :mod:`hytl_sb3.waypoint_planning`: the GRU waypoint planner and the waypoint guidance;
* :mod:`hytl_sb3.hybrid_sac`: :class:`HybridSAC`, MAPLE's hybrid SAC over
  flat hybrid actions (:mod:`hytl_envs.actions`), with its policies, its waypoint rollouts and
  :func:`~hytl_sb3.hybrid_sac.env_facts.env_facts`, the one reader of a HyTL env's facts;
* :mod:`hytl_sb3.presets`: the paper's six methods and :func:`~hytl_sb3.presets.make_model`;
* :mod:`hytl_sb3.runs`: run folders, run options, training and resuming, checkpoints, the
  callbacks that count low-level steps, and evaluation;
* :mod:`hytl_sb3.analysis`: summaries and tables of runs, figures, AttCAT explanations of the
  LTL Transformer;
* :mod:`hytl_sb3.sweep`: sweep grids and their trials on Ray;
* :mod:`hytl_sb3.cli`: the command-line tools (``hytl-train``, ``hytl-eval``, ``hytl-explain``,
  ``hytl-plot``, ``hytl-sweep``).
"""

from hytl_sb3.hybrid_sac import HybridSAC, HybridSACPolicy

__version__ = "0.1.0"

__all__ = ["HybridSAC", "HybridSACPolicy", "__version__"]
