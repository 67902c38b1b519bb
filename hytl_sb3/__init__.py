"""HyTL's learning side: a Stable-Baselines3 extension (sb3-contrib style).

* :class:`HybridSAC` (``hytl_sb3.hybrid_sac``): MAPLE's hybrid SAC over ``FlattenHybridAction``
  actions, with HyTL's LTL Transformer (:mod:`hytl_sb3.task_representation`), LTL2Action's R-GCN
  (:mod:`hytl_sb3.ltl2action`) and the GRU waypoint planner (:mod:`hytl_sb3.waypoint_planning`).
* :mod:`hytl_sb3.presets`: the paper's six methods and :func:`make_model`.
"""

from hytl_sb3.hybrid_sac import HybridSAC, HybridSACPolicy

__version__ = "0.1.0"

__all__ = ["HybridSAC", "HybridSACPolicy", "__version__"]
