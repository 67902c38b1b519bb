"""The HyTL env of a task whose robosuite model already carries the HyTL hooks.

The four paper tasks (Stack, Nut Assembly, Cleanup, Peg Insertion) are robosuite models in
:mod:`hytl_envs.tasks.models` that implement labels, keypoints, the object observation, the
shaped reward and the primitive overrides themselves (:class:`~hytl_envs.tasks.models.common.HyTLTaskModel`).
:class:`ModelTaskEnv` is the thin :class:`~hytl_envs.env.HyTLEnv` over such a model; each task
module subclasses it once, naming its model class.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from hytl_envs.env import HyTLEnv, as_keypoint_lists
from hytl_envs.tasks.models.common import HyTLTaskModel


class ModelTaskEnv(HyTLEnv):
    """A :class:`~hytl_envs.env.HyTLEnv` whose task hooks are the robosuite model's own.

    Subclasses set :attr:`model_class` and take :attr:`propositions`, :attr:`default_ltl`,
    :attr:`primitive_config` (``PrimitiveConfig().replace(**model.primitive_overrides)``) and
    :attr:`discrete_entropy_factor` from it.
    """

    #: The robosuite task model (a :class:`HyTLTaskModel`) this env owns.
    model_class: ClassVar[type[HyTLTaskModel]]
    #: MAPLE's per-task factor of the discrete target entropy (``None``: the algorithm's default).
    discrete_entropy_factor: ClassVar[float | None] = None

    def _make_sim(self, **robosuite_kwargs: Any) -> HyTLTaskModel:
        return self.model_class(**robosuite_kwargs)

    def _object_state(self) -> np.ndarray:
        return np.asarray(self._sim_env.object_observation(), dtype=np.float64)

    def labels(self) -> set[str]:
        return self._sim_env.labels()

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        return as_keypoint_lists(self._sim_env.keypoints())

    def _task_reward(self) -> float:
        return float(self._sim_env.reward())
