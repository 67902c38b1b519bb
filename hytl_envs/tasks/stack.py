"""``HyTL-Stack-v0``: put cubeA on cubeB, specified as ``F(cube_grasped & F cube_stacked)``."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from robosuite.environments.manipulation.stack import Stack

from hytl_envs.env import HyTLEnv
from hytl_envs.tasks import TASKS
from hytl_envs.tasks.common import TABLE_OFFSET, HyTLTaskModel, true_propositions, xyzw
from hytl_envs.tasks.docstring import env_docstring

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

    Differences from stock robosuite 1.5 (all from MAPLE's Stack):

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
            :data:`~hytl_envs.tasks.common.ROBOSUITE_DEFAULTS` changes the defaults to
            MAPLE's (Panda, reward shaping, reward scale 5, 10 Hz, no cameras,
            ``hard_reset=False``, a horizon never reached).
    """

    def _load_model(self) -> None:
        self.table_offset = np.array(TABLE_OFFSET)
        super()._load_model()

    # ------------------------------------------------------------------ reward and success

    def staged_rewards(self) -> StackStages:
        """MAPLE's staged terms in the current state (see :class:`StackStages`)."""
        cube_a, cube_b = self._body_pos(self.cubeA_body_id), self._body_pos(self.cubeB_body_id)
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
        return true_propositions(
            cube_grasped=self._grasping(self.cubeA),
            cube_stacked=self._check_success(),
        )

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        return {
            "reach": [self._body_pos(self.cubeB_body_id)],
            "grasp": [self._body_pos(self.cubeA_body_id)],
            "push": [],
        }

    def object_observation(self) -> np.ndarray:
        """23 values: A pos, A quat (xyzw), B pos, B quat, gripper→A, gripper→B, A→B."""
        quats = self.sim.data.body_xquat
        cube_a, cube_b = self._body_pos(self.cubeA_body_id), self._body_pos(self.cubeB_body_id)
        eef = self._grip_site_pos()
        a_quat, b_quat = xyzw(quats[self.cubeA_body_id]), xyzw(quats[self.cubeB_body_id])
        return np.concatenate(
            [cube_a, a_quat, cube_b, b_quat, cube_a - eef, cube_b - eef, cube_b - cube_a]
        ).astype(np.float32)


class StackEnv(HyTLEnv):
    __doc__ = env_docstring(
        "Stack a red cube on a green one with MAPLE's primitives, under an sc-LTL task formula.",
        description="""
            robosuite 1.5's Stack (a Panda arm, cubeA of half-size 0.02 m, cubeB of half-size
            0.025 m) on MAPLE's table (offset (-0.075, 0, 0.8): table top at z = 0.80), with MAPLE's
            staged reward and success test (:class:`HyTLStackTask`). A grasp, a reach over cubeB
            and a release solve it.
        """,
        state_dim=34,
        objects="""cubeA position (3), cubeA quaternion (4, xyzw), cubeB position (3), cubeB quaternion
            (4, xyzw), cubeA − grip site (3), cubeB − grip site (3), cubeB − cubeA (3)""",
        rewards="""
            ``reward = r_env + r_aff + r_phi`` per primitive call (each term in ``info``). ``r_env``
            is MAPLE's staged reward at the primitive's last low-level step, ``max(r_reach, r_lift,
            r_stack) · 5 / 3`` (at most 7.5): r_reach = 0.25 (1 − tanh(10 ‖eef − A‖)) + 0.25 while A
            is grasped; r_lift = 1 + 0.5 (1 − tanh(‖A_xy − B_xy‖)) once A's centre is above z 0.84;
            r_stack = 2.5 when lifted and touching B, + 2.0 once released.
        """,
        starting_state="""
            both cubes uniformly with x, y ∈ [−0.08, 0.08] around the table centre, random yaw,
            not overlapping, dropped from 1 cm.
        """,
        specification="""
            - Formula (default): ``F(cube_grasped & F cube_stacked)``. Any co-safe formula over the
              propositions can be passed as ``ltl=``.
            - ``cube_grasped``: robosuite's grasp check on cubeA (both finger pads touching it).
            - ``cube_stacked``: MAPLE's success, cubeA lifted (centre above z 0.84), touching cubeB
              and not grasped (``r_stack > 2.5``).
            - Keypoints: grasp = [cubeA], reach = [cubeB], push = [].
        """,
        differences="""
            None in geometry, reward or success. robosuite 1.5's stock Stack differs from MAPLE's
            (its stack stage pays 2.0 only once released, and it scales by ``/ 2``): MAPLE's is
            used, since the paper's numbers are on it. The grasp and release step counts are
            retuned for robosuite 1.5's slower gripper (:class:`~hytl_envs.primitives.PrimitiveConfig`).
        """,
        version="MAPLE's primitives, geometry and reward",
    )

    task = TASKS["HyTL-Stack-v0"]
    model_class = HyTLStackTask
