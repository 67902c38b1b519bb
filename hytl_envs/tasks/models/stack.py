"""Stack: robosuite 1.5's Stack with MAPLE's table, staged reward and success test."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from robosuite.environments.manipulation.stack import Stack

from hytl_envs.tasks.models.common import TABLE_OFFSET, HyTLTaskModel, with_defaults, xyzw

#: cubeA counts as lifted when its centre is above this height (table top + 4 cm).
LIFT_HEIGHT = TABLE_OFFSET[2] + 0.04


class StackStages(NamedTuple):
    """MAPLE's staged Stack reward terms (unscaled)."""

    reach: float  # 0.25 (1 - tanh(10 ‖eef - A‖)) + 0.25 grasp(A), in [0, 0.5]
    lift: float  # 1 + 0.5 (1 - tanh(‖A_xy - B_xy‖)) once lifted, in {0} ∪ [1, 1.5]
    stack: float  # 2.5 lifted and touching B, + 2.0 not grasped, in {0, 2.5, 4.5}


class HyTLStackTask(HyTLTaskModel, Stack):
    """robosuite 1.5's Stack task as MAPLE ran it: put the red cubeA on the green cubeB.

    Geometry, objects and placement are stock robosuite 1.5: cubeA half-size 0.02, cubeB
    half-size 0.025, both placed uniformly with x, y ∈ [-0.08, 0.08] around the table centre,
    random yaw, z offset 0.01, non-overlapping.

    Differences from stock robosuite 1.5 (all from MAPLE's Stack, ``shared/spec/tasks.md``):

    - table offset (-0.075, 0, 0.8) instead of (0, 0, 0.8) (stock hard-codes it; it is set
      again in :meth:`_load_model`), so the cubes sit 7.5 cm nearer the robot;
    - staged reward: stacking pays 2.5 once cubeA is lifted and touches cubeB, plus 2.0 once
      it is then released (stock: 2.0, only when released), and the shaped reward is scaled by
      ``reward_scale / 3`` (stock ``/ 2``): ``max(reach, lift, stack) · 5 / 3``, at most 7.5;
    - success requires the release: ``stack > 2.5``.

    Stock terms kept: reach ``0.25 (1 - tanh(10 d))`` + 0.25 while grasped; lift 1 when cubeA's
    centre is above table top + 0.04, plus ``0.5 (1 - tanh(‖A_xy - B_xy‖))``. The sparse
    reward (``reward_shaping=False``) is the stack term alone, scaled the same way.

    Args:
        **kwargs: any argument of robosuite's :class:`~robosuite.environments.manipulation.stack.Stack`;
            :data:`~hytl_envs.tasks.models.common.ROBOSUITE_DEFAULTS` changes the defaults to
            MAPLE's (Panda, reward shaping, reward scale 5, 10 Hz, no cameras,
            ``hard_reset=False``, a horizon never reached).
    """

    propositions = ("cube_grasped", "cube_stacked")
    default_formula = "F(cube_grasped & F cube_stacked)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**with_defaults(kwargs))

    def _load_model(self) -> None:
        self.table_offset = np.array(TABLE_OFFSET)
        super()._load_model()

    # ------------------------------------------------------------------ reward and success

    def staged_rewards(self) -> StackStages:
        """MAPLE's staged terms in the current state (see :class:`StackStages`)."""
        cube_a = self.sim.data.body_xpos[self.cubeA_body_id]
        cube_b = self.sim.data.body_xpos[self.cubeB_body_id]
        grasping_a = self._grasping(self.cubeA)

        reach = 0.25 * (1.0 - np.tanh(10.0 * np.linalg.norm(self._grip_site_pos() - cube_a)))
        reach += 0.25 if grasping_a else 0.0

        lifted = cube_a[2] > LIFT_HEIGHT
        lift = 0.0
        if lifted:
            lift = 1.0 + 0.5 * (1.0 - np.tanh(np.linalg.norm(cube_a[:2] - cube_b[:2])))

        stack = 0.0
        if lifted and self.check_contact(self.cubeA, self.cubeB):
            stack = 2.5 + (0.0 if grasping_a else 2.0)
        return StackStages(float(reach), float(lift), float(stack))

    def reward(self, action: Any = None) -> float:
        """``max(reach, lift, stack) · reward_scale / 3`` (sparse: ``stack`` alone, same scale)."""
        stages = self.staged_rewards()
        reward = max(stages) if self.reward_shaping else stages.stack
        if self.reward_scale is not None:
            reward *= self.reward_scale / 3.0
        return float(reward)

    def _check_success(self) -> bool:
        """cubeA lifted, touching cubeB and released (MAPLE: ``r_stack > 2.5``)."""
        return self.staged_rewards().stack > 2.5

    # ------------------------------------------------------------------ HyTL interface

    def labels(self) -> set[str]:
        labels = set()
        if self._grasping(self.cubeA):
            labels.add("cube_grasped")
        if self._check_success():
            labels.add("cube_stacked")
        return labels

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        return {
            "reach": [self.sim.data.body_xpos[self.cubeB_body_id].copy()],
            "grasp": [self.sim.data.body_xpos[self.cubeA_body_id].copy()],
            "push": [],
        }

    def object_observation(self) -> np.ndarray:
        """23 values: A pos, A quat (xyzw), B pos, B quat, gripper→A, gripper→B, A→B."""
        data = self.sim.data
        cube_a, cube_b = data.body_xpos[self.cubeA_body_id], data.body_xpos[self.cubeB_body_id]
        eef = self._grip_site_pos()
        return np.concatenate(
            [
                cube_a,
                xyzw(data.body_xquat[self.cubeA_body_id]),
                cube_b,
                xyzw(data.body_xquat[self.cubeB_body_id]),
                cube_a - eef,
                cube_b - eef,
                cube_b - cube_a,
            ]
        ).astype(np.float32)
