"""HyTL's learning side: a Stable-Baselines3 extension (sb3-contrib style).

Modules, from the bottom layer up (each imports only the ones listed before it):

* :mod:`hytl_sb3.task_representation`: HyTL's LTL Transformer, LTL2Action's R-GCN and the
  features extractor;
* :mod:`hytl_sb3.waypoint_planning`: the GRU waypoint planner and the waypoint guidance;
* :mod:`hytl_sb3.hybrid_sac`: :class:`HybridSAC`, MAPLE's hybrid SAC over
  ``FlattenHybridAction`` actions, with its policies, its waypoint rollouts and
  :func:`~hytl_sb3.hybrid_sac.env_facts.env_facts`, the one reader of a HyTL env's facts;
* :mod:`hytl_sb3.presets`: the paper's six methods and :func:`~hytl_sb3.presets.make_model`;
* :mod:`hytl_sb3.analysis.attcat`: AttCAT explanations of the LTL Transformer.
"""

from hytl_sb3.hybrid_sac import HybridSAC, HybridSACPolicy

__version__ = "0.1.0"

__all__ = ["HybridSAC", "HybridSACPolicy", "__version__"]
