"""HyTL environments: LTL-specified manipulation tasks on robosuite 1.5.

Importing this package registers the Gymnasium ids ``HyTL-Lift-v0``, ``HyTL-Stack-v0``,
``HyTL-NutAssembly-v0``, ``HyTL-Cleanup-v0`` and ``HyTL-PegInsertion-v0`` with string entry
points, so ``import hytl_envs`` stays cheap: it imports neither robosuite nor torch nor SB3.
Each task is also registered as ``HyTL-<Task>-Flat-v0``, with the flat ``Box(-1, 1, (13,))``
action (:mod:`hytl_envs.registration`). The LTL layer (:mod:`hytl_envs.ltl`) is pure Python.

Importing it also hides robosuite's console warnings and INFO lines (errors still show); set
``HYTL_VERBOSE=1`` to see them (:mod:`hytl_envs.logs`).
"""

from hytl_envs.logs import quiet_robosuite
from hytl_envs.registration import register_envs

__version__ = "0.1.0"

quiet_robosuite()
register_envs()

__all__ = ["__version__", "quiet_robosuite", "register_envs"]
