"""``HyTL-NutAssembly-v0``: the round nut onto the round peg,
specified as ``F(nut_reached & F(nut_grasped & F nut_on_peg))``."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import robosuite.utils.transform_utils as T
from robosuite.environments.manipulation.nut_assembly import NutAssembly
from robosuite.models.arenas import PegsArena
from robosuite.models.objects import RoundNutObject
from robosuite.utils.mjcf_utils import array_to_string

from hytl_envs.env import HyTLEnv
from hytl_envs.tasks import TASKS
from hytl_envs.tasks.common import TABLE_OFFSET, HyTLTaskModel, true_propositions, xyzw
from hytl_envs.tasks.docstring import env_docstring

#: MAPLE's pegs (world frame): centre position and geom half-size. Stock robosuite 1.5 puts
#: them at x = 0.23 with half-height 0.1.
SQUARE_PEG_POS = (0.05, 0.1, 0.85)
SQUARE_PEG_HALF_SIZE = (0.016, 0.016, 0.05)
ROUND_PEG_POS = (0.05, -0.1, 0.85)
ROUND_PEG_SIZE = (0.02, 0.05)  # cylinder radius, half-height
#: Nut placement, table-relative (world x ∈ [-0.19, -0.185], y ∈ [-0.225, -0.11]): stock's
#: round-nut range, random yaw, z offset 0.02.
NUT_X_RANGE = (-0.115, -0.11)
NUT_Y_RANGE = (-0.225, -0.11)
NUT_Z_OFFSET = 0.02
#: The lift stage's target height: the table body's centre (z 0.775) + 0.15 = 0.925 (stock: + 0.2).
LIFT_TARGET_Z = 0.925
#: ``on_peg``: the nut within 3 cm of the peg axis (x and y) and its centre below z 0.85.
ON_PEG_XY = 0.03
ON_PEG_MAX_Z = TABLE_OFFSET[2] + 0.05
#: Released: the grip site farther than this from the nut's centre, i.e. robosuite's test
#: ``1 - tanh(10 d) < 0.6`` written as a distance (d > atanh(0.4) / 10 ≈ 0.042 m).
RELEASE_DISTANCE = float(np.arctanh(0.4) / 10.0)
#: ``nut_reached``: the grip site within 3 cm of the nut's handle.
REACHED_DISTANCE = 0.03
#: The reach keypoint's height above the round peg.
REACH_KEYPOINT_Z = 0.95


class NutStages(NamedTuple):
    """MAPLE's staged Nut Assembly terms (unscaled; all 0 once the nut is on the peg)."""

    reach: float  # 0.1 (1 - tanh(10 d_handle))
    grasp: float  # 0.35 while grasped
    lift: float  # 0.35 + 0.15 (1 - tanh(15 max(0.925 - nut_z, 0))) while grasped
    hover: float  # lift + 0.2 (1 - tanh(10 ‖peg_xy - nut_xy‖))


class HyTLNutAssemblyTask(HyTLTaskModel, NutAssembly):
    """MAPLE's round-nut assembly: put the round nut over the round peg and let go.

    Built on robosuite 1.5's :class:`NutAssembly` with only the round nut in the model (stock
    ``NutAssemblyRound`` also builds the square nut and throws it off the table every reset).

    The nut is robosuite's ``RoundNutObject``: a ring of 8 boxes with a handle 0.06 m along
    its local +x, density 100, friction (0.95, 0.3, 0.1). It starts at table-relative
    x ∈ [-0.115, -0.11], y ∈ [-0.225, -0.11] (world x ∈ [-0.19, -0.185]), random yaw, z offset
    0.02 (stock's range for the round nut).

    Differences from stock robosuite 1.5 (MAPLE's values):

    - arena: the pegs are moved and shortened, square peg half (0.016, 0.016, 0.05) at
      (0.05, 0.1, 0.85), round peg radius 0.02, half-height 0.05 at (0.05, -0.1, 0.85)
      (stock: x = 0.23, half-height 0.1), and the table offset is (-0.075, 0, 0.8) (stock
      (0, 0, 0.82)), so the pegs stand 10 cm out of the table top;
    - the lift stage's target is the table body + 0.15 = z 0.925 (stock + 0.2), a height the
      primitives' 0.95 lift height reaches;
    - the reward is not halved (one nut): ``(on_peg + max(stages)) · reward_scale``, at most 5.

    Kept from stock: reach 0.1 (1 - tanh(10 d_handle)), grasp 0.35, lift 0.35..0.5, hover +0.2
    (1 - tanh(10 ‖peg_xy - nut_xy‖)); ``on_peg`` = ``|dx|, |dy| < 0.03`` from the round peg, nut
    z < 0.85 and released: the grip site more than ~4.2 cm from the nut's centre (MAPLE's test)
    and the nut not grasped (added here: the handle is 6 cm from the centre, so MAPLE's test
    alone holds while the handle is still held). Once on
    the peg the staged terms are 0 (stock drops nuts on their pegs from the stages).

    Args:
        **kwargs: any argument of robosuite's ``NutAssembly`` except ``single_object_mode``
            and ``nut_type`` (there is one nut); defaults as
            :data:`~hytl_envs.tasks.common.ROBOSUITE_DEFAULTS`, ``table_offset``
            (-0.075, 0, 0.8).
    """

    def __init__(self, **kwargs: Any) -> None:
        for fixed in ("single_object_mode", "nut_type"):
            if fixed in kwargs:
                raise TypeError(f"{type(self).__name__} has one round nut: {fixed!r} cannot be set")
        super().__init__(single_object_mode=0, **{"table_offset": TABLE_OFFSET, **kwargs})

    def _load_model(self) -> None:
        # Skip NutAssembly's model (two nuts, stock pegs); load the robot as it does.
        super(NutAssembly, self)._load_model()
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)

        arena = PegsArena(
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        arena.set_origin([0, 0, 0])
        for body, pos, size in (
            (arena.peg1_body, SQUARE_PEG_POS, SQUARE_PEG_HALF_SIZE),
            (arena.peg2_body, ROUND_PEG_POS, ROUND_PEG_SIZE),
        ):
            body.set("pos", array_to_string(pos))
            for geom in body.findall("geom"):  # the collision and the visual geom
                geom.set("size", array_to_string(size))

        self.nut = RoundNutObject(name="RoundNut")
        self.nuts = [self.nut]
        self._place_on_table("RoundNutSampler", self.nut, NUT_X_RANGE, NUT_Y_RANGE, NUT_Z_OFFSET)
        self._build_task(arena, self.nuts)

    def _setup_references(self) -> None:
        super()._setup_references()
        self.nut_body_id = self.obj_body_id[self.nut.name]
        self.nut_handle_site_id = self.sim.model.site_name2id(self.nut.important_sites["handle"])
        self.round_peg_body_id = self.peg2_body_id

    # ------------------------------------------------------------------ reward and success

    def _nut_pos(self) -> np.ndarray:
        return self._body_pos(self.nut_body_id)

    def _handle_pos(self) -> np.ndarray:
        return self.sim.data.site_xpos[self.nut_handle_site_id].copy()

    def _round_peg_pos(self) -> np.ndarray:
        return self._body_pos(self.round_peg_body_id)

    def _nut_over_peg(self) -> bool:
        """The nut's centre within 3 cm of the round peg's axis and below z 0.85."""
        nut, peg = self._nut_pos(), self._round_peg_pos()
        return bool(np.all(np.abs(nut[:2] - peg[:2]) < ON_PEG_XY) and nut[2] < ON_PEG_MAX_Z)

    def staged_rewards(self) -> NutStages:
        """MAPLE's staged terms (see :class:`NutStages`)."""
        if self._check_success():
            return NutStages(0.0, 0.0, 0.0, 0.0)
        nut = self._nut_pos()
        reach = 0.1 * (1.0 - np.tanh(10.0 * np.linalg.norm(self._grip_site_pos() - self._handle_pos())))
        grasped = self._grasping(self.nut)
        grasp = 0.35 if grasped else 0.0
        lift = 0.0
        if grasped:
            lift = 0.35 + 0.15 * (1.0 - np.tanh(15.0 * max(LIFT_TARGET_Z - nut[2], 0.0)))
        hover = lift + 0.2 * (1.0 - np.tanh(10.0 * np.linalg.norm(self._round_peg_pos()[:2] - nut[:2])))
        return NutStages(float(reach), grasp, float(lift), float(hover))

    def reward(self, action: Any = None) -> float:
        """``(on_peg + max(stages)) · reward_scale`` (sparse: ``on_peg · reward_scale``)."""
        reward = float(self._check_success())
        if self.reward_shaping:
            reward += max(self.staged_rewards())
        if self.reward_scale is not None:
            reward *= self.reward_scale
        return float(reward)

    def _check_success(self) -> bool:
        """On the round peg and released (MAPLE's ``on_peg``)."""
        # MAPLE's (and stock robosuite's) distance test alone passes while the handle, 6 cm from
        # the nut's centre, is still held: require that the nut is not grasped as well.
        far = np.linalg.norm(self._grip_site_pos() - self._nut_pos()) > RELEASE_DISTANCE
        released = far and not self._grasping(self.nut)
        on_peg = self._nut_over_peg() and bool(released)
        self.objects_on_pegs = np.array([float(on_peg)])
        return on_peg

    # ------------------------------------------------------------------ HyTL interface

    def labels(self) -> set[str]:
        return true_propositions(
            nut_reached=np.linalg.norm(self._grip_site_pos() - self._handle_pos()) < REACHED_DISTANCE,
            nut_grasped=self._grasping(self.nut),
            nut_on_peg=self._check_success(),
        )

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        peg = self._round_peg_pos()
        return {
            "reach": [np.array([peg[0], peg[1], REACH_KEYPOINT_Z])],
            "grasp": [self._nut_pos()],
            "push": [],
        }

    def object_observation(self) -> np.ndarray:
        """14 values: nut pos, nut quat (xyzw), nut pos and quat in the gripper frame.

        The gripper frame is robosuite's ``robot0_eef_pos`` / ``robot0_eef_quat`` pose (grip
        site position, hand orientation), as in robosuite's ``RoundNut_to_robot0_eef_*``.
        """
        nut_quat = xyzw(self.sim.data.body_xquat[self.nut_body_id])
        nut_pose = T.pose2mat((self._nut_pos(), nut_quat))
        world_in_gripper = T.pose_inv(T.pose2mat((self._grip_site_pos(), xyzw(self._hand_quat()))))
        rel_pos, rel_quat = T.mat2pose(T.pose_in_A_to_pose_in_B(nut_pose, world_in_gripper))
        return np.concatenate([self._nut_pos(), nut_quat, rel_pos, rel_quat]).astype(np.float32)


class NutAssemblyEnv(HyTLEnv):
    __doc__ = env_docstring(
        "Fit the round nut over the round peg with MAPLE's primitives, under an sc-LTL formula.",
        description="""
            MAPLE's round-nut assembly on robosuite 1.5 (:class:`HyTLNutAssemblyTask`):
            robosuite's round nut (a ring of 8 boxes with a handle 0.06 m along its local +x) and
            MAPLE's arena, whose pegs are moved nearer and shortened: square peg half
            (0.016, 0.016, 0.05) at (0.05, 0.1, 0.85), round peg radius 0.02, half-height 0.05 at
            (0.05, −0.1, 0.85), so both stand 10 cm out of the table top (z 0.80). Grasp the
            handle, carry the ring over the round peg, lower it and let go.
        """,
        state_dim=25,
        objects="""nut position (3), nut quaternion (4, xyzw), nut position in the gripper frame
            (3) and nut quaternion in the gripper frame (4, xyzw)""",
        rewards="""
            ``reward = r_env + r_aff + r_phi`` per primitive call (each term in ``info``). ``r_env =
            (on_peg + max(r_reach, r_grasp, r_lift, r_hover)) · 5`` (at most 5): r_reach = 0.1 (1 −
            tanh(10 d_handle)); r_grasp = 0.35 while grasped; r_lift = 0.35 + 0.15 (1 − tanh(15
            max(0.925 − nut_z, 0))) while grasped; r_hover = r_lift + 0.2 (1 − tanh(10 ‖peg_xy −
            nut_xy‖)); the staged terms are 0 once on the peg. The grasp affordance threshold is
            6 cm, as MAPLE's.
        """,
        starting_state="the nut at world x ∈ [−0.19, −0.185], y ∈ [−0.225, −0.11], random yaw, dropped from 2 cm.",
        specification="""
            - Formula (default): ``F(nut_reached & F(nut_grasped & F nut_on_peg))``. Any co-safe
              formula over the propositions can be passed as ``ltl=``.
            - ``nut_reached``: the grip site within 3 cm of the nut's handle.
            - ``nut_grasped``: robosuite's grasp check on the nut (both finger pads touching it).
            - ``nut_on_peg``: MAPLE's success, the nut's centre within 3 cm (``|dx|``, ``|dy|``) of the round
              peg's axis, below z 0.85, and the grip site more than ~4.2 cm from it (released).
            - Keypoints: grasp = [nut centre] (threshold 6 cm), reach = [(peg_x, peg_y, 0.95)],
              push = [].
        """,
        differences="""
            Only the round nut is in the model (MAPLE's and stock's Round variant also build the
            square nut and throw it off the table at every reset); the lift target is MAPLE's
            table + 0.15 (stock robosuite: + 0.2), a height the 0.95 m lift height of the
            primitives reaches. The reward is not halved (one nut). Grasp and release step counts
            are retuned for robosuite 1.5's slower gripper.
        """,
        version="MAPLE's primitives, pegs and reward",
    )

    task = TASKS["HyTL-NutAssembly-v0"]
    model_class = HyTLNutAssemblyTask
