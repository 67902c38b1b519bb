"""HyTL environments: LTL-specified manipulation tasks on robosuite 1.5.

Importing this package registers the Gymnasium ids ``HyTL-Lift-v0``, ``HyTL-Stack-v0``,
``HyTL-NutAssembly-v0``, ``HyTL-Cleanup-v0`` and ``HyTL-PegInsertion-v0`` with string entry
points, so ``import hytl_envs`` stays cheap: it imports neither robosuite nor torch nor SB3.
The LTL layer (:mod:`hytl_envs.ltl`) is pure Python.
"""

from hytl_envs.registration import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "register_envs"]
