"""``HyTL-Lift-v0``: lift a cube, specified as ``F(cube_grasped & F cube_lifted)``."""

from __future__ import annotations

import numpy as np
from robosuite.environments.manipulation.lift import Lift

from hytl_envs.env import HyTLEnv
from hytl_envs.tasks import TASKS
from hytl_envs.tasks.common import TABLE_OFFSET, HyTLTaskModel, true_propositions, xyzw
from hytl_envs.tasks.docstring import env_docstring

#: ``cube_lifted``: the cube's bottom is more than this far above the table top.
LIFT_CLEARANCE = 0.04
#: The reach keypoint: this far above the cube.
REACH_KEYPOINT_HEIGHT = 0.1


class HyTLLiftTask(HyTLTaskModel, Lift):
    """robosuite 1.5's Lift on MAPLE's table, with robosuite's staged reward and success test.

    The only difference from stock robosuite 1.5 is the table offset (-0.075, 0, 0.8) instead
    of (0, 0, 0.8) (stock hard-codes it; it is set again in :meth:`_load_model`).

    Args:
        **kwargs: any argument of robosuite's :class:`~robosuite.environments.manipulation.lift.Lift`;
            :data:`~hytl_envs.tasks.common.ROBOSUITE_DEFAULTS` changes the defaults to MAPLE's.
    """

    def _load_model(self) -> None:
        self.table_offset = np.array(TABLE_OFFSET)
        super()._load_model()

    def _cube_pos(self) -> np.ndarray:
        return self._body_pos(self.cube_body_id)

    def labels(self) -> set[str]:
        return true_propositions(
            cube_grasped=self._grasping(self.cube),
            cube_lifted=self._cube_pos()[2] - self.cube.size[2] > TABLE_OFFSET[2] + LIFT_CLEARANCE,
        )

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        cube = self._cube_pos()
        return {"reach": [cube + np.array([0.0, 0.0, REACH_KEYPOINT_HEIGHT])], "grasp": [cube], "push": []}

    def object_observation(self) -> np.ndarray:
        """10 values: cube pos, cube quat (xyzw), gripper→cube."""
        cube = self._cube_pos()
        cube_quat = xyzw(self.sim.data.body_xquat[self.cube_body_id])
        return np.concatenate([cube, cube_quat, cube - self._grip_site_pos()]).astype(np.float32)


class LiftEnv(HyTLEnv):
    __doc__ = env_docstring(
        "Lift a cube off the table with MAPLE's primitives, under an sc-LTL task formula.",
        description="""
            robosuite 1.5's Lift task (a Panda arm, one red cube of half-size 0.020–0.022 m on a
            0.8 × 0.8 m table) with MAPLE's table offset (-0.075, 0, 0.8), so the table top is at
            z = 0.80 (:class:`HyTLLiftTask`). The quick task of the suite: a grasp followed by a
            reach upwards solves it.
        """,
        state_dim=21,
        objects="cube position (3), cube quaternion (4, xyzw) and cube position relative to the grip site (3)",
        rewards="""
            ``reward = r_env + r_aff + r_phi`` per primitive call, each term in ``info``: ``r_env``
            is robosuite's staged Lift reward at the primitive's last low-level step (reaching
            ``1 - tanh(10 d)``, +0.25 while grasped, 2.25 once the cube's centre is 4 cm above
            the table), scaled to a maximum of 5.
        """,
        starting_state="the cube uniformly within ±3 cm of the table centre, with a uniformly random yaw.",
        specification="""
            - Formula (default): ``F(cube_grasped & F cube_lifted)``, grasp the cube, then (or at
              the same time) have it lifted. Any co-safe formula over the propositions can be
              passed.
            - ``cube_grasped``: robosuite's grasp check, both finger pads touching the cube.
            - ``cube_lifted``: the cube's bottom (centre z minus half-height) more than 4 cm above
              the table top.
            - Keypoints: grasp = [cube], reach = [cube + (0, 0, 0.1)], push = [].
        """,
        version="MAPLE's primitives",
    )

    task = TASKS["HyTL-Lift-v0"]
    model_class = HyTLLiftTask
