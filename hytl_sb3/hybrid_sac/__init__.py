"""HybridSAC: hybrid soft actor-critic for parameterised primitives (MAPLE, HyTL)."""

from hytl_sb3.hybrid_sac.hybrid_sac import HybridSAC
from hytl_sb3.hybrid_sac.policies import HybridSACPolicy, MultiInputPolicy

__all__ = ["HybridSAC", "HybridSACPolicy", "MultiInputPolicy"]
