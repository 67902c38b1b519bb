"""robosuite 1.5 models of the HyTL tasks (one task per module), with the HyTL hooks.

Each class is a robosuite environment (so robosuite registers it by its unique class name)
that also exposes what the HyTL gymnasium env reads after every primitive: ``labels()``,
``keypoints()``, ``object_observation()``, ``reward()`` / ``staged_rewards()``,
``_check_success()``, ``propositions``, ``default_formula``, ``primitive_overrides``,
``discrete_entropy_factor``, ``placement_samplers()`` and ``reseed(seed)``
(:class:`~hytl_envs.tasks.models.common.HyTLTaskModel`). Importing this package imports
robosuite.
"""

from hytl_envs.tasks.models.cleanup import HyTLCleanupTask
from hytl_envs.tasks.models.common import ROBOSUITE_DEFAULTS, HyTLTaskModel
from hytl_envs.tasks.models.nut_assembly import HyTLNutAssemblyTask
from hytl_envs.tasks.models.peg_insertion import HyTLPegInsertionTask
from hytl_envs.tasks.models.stack import HyTLStackTask

__all__ = [
    "ROBOSUITE_DEFAULTS",
    "HyTLCleanupTask",
    "HyTLNutAssemblyTask",
    "HyTLPegInsertionTask",
    "HyTLStackTask",
    "HyTLTaskModel",
]
