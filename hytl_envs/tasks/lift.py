"""``HyTL-Lift-v0``: lift a cube, specified as ``F(cube_grasped & F cube_lifted)``."""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.environments.manipulation.lift import Lift

from hytl_envs.env import HyTLEnv, as_keypoint_lists

#: MAPLE's table placement: table top centre at (-0.075, 0, 0.8).
TABLE_OFFSET = (-0.075, 0.0, 0.8)
#: ``cube_lifted``: the cube's bottom is more than this far above the table top.
LIFT_CLEARANCE = 0.04


class HyTLRobosuiteLift(Lift):
    """robosuite 1.5's Lift with MAPLE's table offset (robosuite hard-codes (0, 0, 0.8)).

    The class name is unique because robosuite registers every env subclass by name.
    """

    def _load_model(self) -> None:
        self.table_offset = np.array(TABLE_OFFSET)
        super()._load_model()


class LiftEnv(HyTLEnv):
    """Lift a cube off the table with MAPLE's primitives, under an sc-LTL task formula.

    ## Description
    robosuite 1.5's Lift task (a Panda arm, one red cube of half-size 0.020–0.022 m on a
    0.8 × 0.8 m table) with MAPLE's table offset (-0.075, 0, 0.8), so the table top is at
    z = 0.80. The quick task of the suite: a grasp followed by a reach upwards solves it.

    ## Action Space
    ``Tuple(Discrete(5), Box(-1, 1, (8,), float32))``: the primitive (atomic, reach, grasp,
    push, release) and its padded parameters (see :mod:`hytl_envs.primitives`); parameters
    outside [-1, 1] are clipped, NaN/inf raise ``ValueError``.
    :class:`hytl_envs.wrappers.FlattenHybridAction` gives the ``Box(-1, 1, (13,))`` form.

    ## Observation Space
    ``Dict(state=Box(21,) float32, ltl=Box(0, V-1, (max_len,), int16))``. ``state`` is the
    grip-site position (3, world frame), hand quaternion (4, xyzw), gripper joint positions
    (2) and velocities (2), cube position (3), cube quaternion (4, xyzw) and cube position
    relative to the grip site (3). ``ltl`` holds the token ids of the *progressed* formula,
    padded with 0.

    ## Rewards
    ``reward = r_env + r_aff + r_phi`` per primitive call, each term in ``info``: ``r_env`` is
    robosuite's staged Lift reward at the primitive's last low-level step (reaching
    ``1 - tanh(10 d)``, +0.25 while grasped, 2.25 once the cube's centre is 4 cm above the
    table), scaled to a maximum of 5; ``r_aff = -15 (1 - affordance)``; ``r_phi = +1`` at every call at
    which the progressed formula is true, −1 when it becomes false.

    ## Starting State
    Panda at ``[0, π/16, 0, -π/2 - π/3, 0, π - 0.2, π/4]`` plus Gaussian joint noise (σ 0.02);
    the cube uniformly within ±3 cm of the table centre, with a uniformly random yaw.

    ## Episode End
    Runs the whole budget of ``horizon`` (150) low-level steps (truncated), as MAPLE's
    episodes: success (``info["is_success"]``, which then stays ``True``) does not end it
    unless ``terminate_on_success=True``. Terminated when the formula progresses to false.

    ## Arguments
    See :class:`hytl_envs.env.HyTLEnv`: ``ltl``, ``reward_phi``, ``terminate_on_success``, ``control_freq``,
    ``horizon``, ``robot``, ``seed``, ``render_mode``, ``max_len``, ``affordance_penalty``.

    ## Task specification
    - Formula (default): ``F(cube_grasped & F cube_lifted)``, grasp the cube, then (or at the
      same time) have it lifted. Any co-safe formula over the propositions can be passed.
    - ``cube_grasped``: robosuite's grasp check, both finger pads touching the cube.
    - ``cube_lifted``: the cube's bottom (centre z minus half-height) more than 4 cm above the
      table top.
    - Keypoints: grasp = [cube], reach = [cube + (0, 0, 0.1)], push = [].

    ## Version History
    - v0: initial version (robosuite 1.5.2, MAPLE's primitives).
    """

    propositions = ("cube_grasped", "cube_lifted")
    default_ltl = "F(cube_grasped & F cube_lifted)"

    def _make_sim(self, **robosuite_kwargs: Any) -> HyTLRobosuiteLift:
        sim_env = HyTLRobosuiteLift(**robosuite_kwargs)
        self._cube_body = sim_env.cube_body_id
        self._table_top = TABLE_OFFSET[2]
        return sim_env

    def _cube_pos(self) -> np.ndarray:
        return self._sim_env.sim.data._data.xpos[self._cube_body].copy()

    def _object_state(self) -> np.ndarray:
        data = self._sim_env.sim.data._data
        cube_pos = data.xpos[self._cube_body]
        cube_quat = data.xquat[self._cube_body][[1, 2, 3, 0]]  # wxyz -> xyzw, as robosuite's
        return np.concatenate([cube_pos, cube_quat, cube_pos - self._arm.eef_pos()])

    def labels(self) -> set[str]:
        sim_env = self._sim_env
        labels = set()
        if sim_env._check_grasp(gripper=sim_env.robots[0].gripper, object_geoms=sim_env.cube):
            labels.add("cube_grasped")
        cube_bottom = self._cube_pos()[2] - sim_env.cube.size[2]
        if cube_bottom > self._table_top + LIFT_CLEARANCE:
            labels.add("cube_lifted")
        return labels

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        cube = self._cube_pos()
        return as_keypoint_lists({"grasp": [cube], "reach": [cube + np.array([0.0, 0.0, 0.1])]})
