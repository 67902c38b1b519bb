"""``HyTL-PegInsertion-v0``: a handled peg into a square hole,
specified as ``F(peg_grasped & F(hole_reached & F peg_inserted))``."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv

from hytl_envs.env import HyTLEnv
from hytl_envs.tasks import TASKS
from hytl_envs.tasks.common import (
    TABLE_BODY_POS,
    TableTaskModel,
    box_assembly,
    true_propositions,
    wood_material,
    xyzw,
)
from hytl_envs.tasks.docstring import env_docstring

#: The block's centre (world) and orientation: rotated -90° about z, so its local +x (the hole
#: axis) points along world -y. Spans x ∈ [-0.275, 0.125], y ∈ [-0.38, -0.22], z ∈ [0.80, 1.00].
BLOCK_POS = (-0.075, -0.30, 0.90)
BLOCK_QUAT_WXYZ = (np.cos(-np.pi / 4), 0.0, 0.0, np.sin(-np.pi / 4))
BLOCK_FRICTION = (1.0, 0.005, 0.0001)
#: Block geoms in the block frame: (name, half-size, position). The square hole, 6 × 6 cm, runs
#: the block's whole 16 cm length along local x (sides' inner faces at y = ±0.03, bottom's top
#: face and top's bottom face at z = ∓0.03).
BLOCK_GEOMS = (
    ("side_neg_y", (0.08, 0.085, 0.10), (0.0, -0.115, 0.0)),
    ("side_pos_y", (0.08, 0.085, 0.10), (0.0, 0.115, 0.0)),
    ("bottom", (0.08, 0.03, 0.035), (0.0, 0.0, -0.065)),
    ("top", (0.08, 0.03, 0.035), (0.0, 0.0, 0.065)),
)
#: The peg: 20 cm long, 4 × 4 cm (1 cm clearance per side in the hole): main box at the origin,
#: handle box at local x = -0.10; density 100, friction (0.95, 0.3, 0.2), condim 4.
PEG_GEOMS = (
    ("shaft", (0.075, 0.02, 0.02), (0.0, 0.0, 0.0)),
    ("handle", (0.025, 0.02, 0.02), (-0.10, 0.0, 0.0)),
)
PEG_DENSITY = 100.0
PEG_FRICTION = (0.95, 0.3, 0.2)
PEG_CONDIM = 4
#: Peg placement: x, y ∈ [-0.08, 0.08] around the table centre, yaw ∈ [-157.5°, -22.5°] (the
#: shaft's end roughly toward the hole). The z offset is not in MAPLE's spec; 0.01 as Stack's.
PEG_XY_RANGE = (-0.08, 0.08)
PEG_YAW_RANGE = (np.deg2rad(-157.5), np.deg2rad(-22.5))
PEG_Z_OFFSET = 0.01
#: Success (``peg_inserted``): d < 0.05, -0.05 ≤ t ≤ 0.05, cos > 0.95.
INSERTED_MAX_D = 0.05
INSERTED_T = (-0.05, 0.05)
ALIGNED_MIN_COS = 0.95
#: ``hole_reached``: grasped and lined up in front of the hole, 0.05 < t ≤ 0.35.
IN_FRONT_T = (0.05, 0.35)
#: The reach keypoint: 0.3 m in front of the hole, along its axis.
REACH_KEYPOINT_OFFSET = 0.30


class PegAlignment(NamedTuple):
    """Where the peg is relative to the hole (n: hole axis, c: hole centre, p: peg centre)."""

    cos: float  # n · v / ‖v‖, v the peg's axis (its local +x)
    t: float  # (c - p) · n, the offset along the axis (> 0: in front of the hole)
    d: float  # ‖n × (p - c)‖, the distance from the axis


class PegStages(NamedTuple):
    """MAPLE's Peg Insertion reward terms (unscaled)."""

    reach: float  # 0.10 (1 - tanh(10 ‖eef - handle‖))
    grasp: float  # 0.15 while the handle is grasped
    align: float  # 0.15 + 0.70 (cos_rew + d_rew + 5 t_rew) / 7 while grasped
    insert: float  # 1 on success


class HyTLPegInsertionTask(TableTaskModel, ManipulationEnv):
    """MAPLE's single-arm Peg Insertion: grasp the peg by its handle, push it into the hole.

    robosuite 1.5 has only the two-arm peg-in-hole; this rebuilds MAPLE's single-arm task
    from robosuite's ``TableArena``, ``CompositeObject``, materials and
    ``UniformRandomSampler``, with MAPLE's numbers:

    - table: 0.8 × 0.8 × 0.05 m, offset (-0.075, 0, 0.8), friction (1, 5e-3, 1e-4);
    - a block fixed to the table (a child of the table body) at world (-0.075, -0.30, 0.90),
      rotated -90° about z, spanning x ∈ [-0.275, 0.125], y ∈ [-0.38, -0.22],
      z ∈ [0.80, 1.00], with a square 6 × 6 cm hole running 16 cm through it along world -y
      (hole centre z 0.90). Built from boxes (block frame): sides half (0.08, 0.085, 0.10) at
      y ±0.115, bottom and top half (0.08, 0.03, 0.035) at z ∓0.065; friction
      (1, 0.005, 0.0001);
    - the peg, a free body 20 cm long with a 4 × 4 cm cross-section (1 cm clearance per side):
      shaft half (0.075, 0.02, 0.02) at the origin, green handle half (0.025, 0.02, 0.02) at
      local x = -0.10; density 100, friction (0.95, 0.3, 0.2), condim 4. It starts with
      x, y ∈ [-0.08, 0.08] around the table centre, yaw ∈ [-157.5°, -22.5°], z offset 0.01.

    With n the hole axis (world (0, -1, 0)), c the block's centre, p the peg's centre and v the
    peg's axis (:class:`PegAlignment`): t = (c - p) · n, d = ‖n × (p - c)‖, cos = n · v / ‖v‖.
    Reward ``max(reach, grasp, align, insert) · reward_scale`` (at most 5, :class:`PegStages`):
    cos_rew = 1 - tanh(3 (1 - (cos + 1) / 2)), d_rew = (1 - tanh(15 d)) cos_rew,
    t_rew = (1 - tanh(7.5 ``|t|``)) cos_rew (1 - tanh(15 d)). Success: d < 0.05,
    -0.05 ≤ t ≤ 0.05, cos > 0.95; the peg need not be released. Sparse reward: success ·
    ``reward_scale``.

    Differences from MAPLE: robosuite wood textures. The task's primitive settings (controller
    goals clipped to z ≤ 1.00, MAPLE's peg setting; the default is 1.15) and MAPLE's discrete
    entropy factor 0.375 are in its :class:`~hytl_envs.tasks.TaskSpec`.

    Args:
        **kwargs: as :class:`~hytl_envs.tasks.common.TableTaskModel`.
    """

    # ------------------------------------------------------------------ model

    def _load_model(self) -> None:
        super()._load_model()
        arena = self._table_arena()

        self.block = box_assembly(
            "block",
            BLOCK_GEOMS,
            (0.08, 0.2, 0.1),
            ["block_wood_mat"] * len(BLOCK_GEOMS),
            BLOCK_FRICTION,
            joints=None,
        )
        self.block.append_material(wood_material("WoodLight", "block_wood"))
        self._fix_to_table(arena, self.block, np.array(BLOCK_POS) - TABLE_BODY_POS, quat=BLOCK_QUAT_WXYZ)

        self.peg = box_assembly(
            "peg",
            PEG_GEOMS,
            (0.125, 0.02, 0.02),  # half-extents from the origin (the handle end)
            ["peg_shaft_wood_mat", "peg_handle_wood_mat"],
            PEG_FRICTION,
            geom_condims=[PEG_CONDIM] * len(PEG_GEOMS),
            density=PEG_DENSITY,
        )
        self.peg.append_material(wood_material("WoodLight", "peg_shaft_wood"))
        self.peg.append_material(wood_material("WoodGreen", "peg_handle_wood"))

        self._place_on_table("PegSampler", self.peg, PEG_XY_RANGE, PEG_XY_RANGE, PEG_Z_OFFSET, PEG_YAW_RANGE)
        self._build_task(arena, [self.peg], fixtures=(self.block,))

    def _setup_references(self) -> None:
        super()._setup_references()
        self.peg_body_id = self.sim.model.body_name2id(self.peg.root_body)
        self.block_body_id = self.sim.model.body_name2id(self.block.root_body)
        self.handle_geom = self.peg.correct_naming("handle")
        self.handle_geom_id = self.sim.model.geom_name2id(self.handle_geom)

    # ------------------------------------------------------------------ geometry

    def _peg_pos(self) -> np.ndarray:
        return self._body_pos(self.peg_body_id)

    def _handle_pos(self) -> np.ndarray:
        return self.sim.data.geom_xpos[self.handle_geom_id].copy()

    def _hole_pos(self) -> np.ndarray:
        return self._body_pos(self.block_body_id)

    def _hole_axis(self) -> np.ndarray:
        """n: the block's local +x in the world (world (0, -1, 0))."""
        return self.sim.data.body_xmat[self.block_body_id].reshape(3, 3)[:, 0].copy()

    def alignment(self) -> PegAlignment:
        """cos, t and d of the peg relative to the hole (see :class:`PegAlignment`)."""
        n, c, p = self._hole_axis(), self._hole_pos(), self._peg_pos()
        v = self.sim.data.body_xmat[self.peg_body_id].reshape(3, 3)[:, 0]
        return PegAlignment(
            cos=float(n @ v / np.linalg.norm(v)),
            t=float((c - p) @ n),
            d=float(np.linalg.norm(np.cross(n, p - c))),
        )

    def peg_grasped(self) -> bool:
        """robosuite's grasp check on the handle's geom only."""
        return self._grasping(self.handle_geom)

    def peg_inserted(self) -> bool:
        """In the hole: d < 0.05, -0.05 ≤ t ≤ 0.05, cos > 0.95 (no release needed)."""
        a = self.alignment()
        return a.d < INSERTED_MAX_D and INSERTED_T[0] <= a.t <= INSERTED_T[1] and a.cos > ALIGNED_MIN_COS

    def hole_reached(self) -> bool:
        """Grasped and lined up in front of the hole: cos > 0.95, d < 0.05, 0.05 < t ≤ 0.35."""
        a = self.alignment()
        lined_up = a.cos > ALIGNED_MIN_COS and a.d < INSERTED_MAX_D and IN_FRONT_T[0] < a.t <= IN_FRONT_T[1]
        return lined_up and self.peg_grasped()

    # ------------------------------------------------------------------ reward and success

    def staged_rewards(self) -> PegStages:
        """MAPLE's terms (see :class:`PegStages`)."""
        reach = 0.10 * (1.0 - np.tanh(10.0 * np.linalg.norm(self._grip_site_pos() - self._handle_pos())))
        grasped = self.peg_grasped()
        grasp = 0.15 if grasped else 0.0
        align = 0.0
        if grasped:
            a = self.alignment()
            cos_rew = 1.0 - np.tanh(3.0 * (1.0 - (a.cos + 1.0) / 2.0))
            axis_rew = 1.0 - np.tanh(15.0 * a.d)
            d_rew = axis_rew * cos_rew
            t_rew = (1.0 - np.tanh(7.5 * abs(a.t))) * cos_rew * axis_rew
            align = 0.15 + 0.70 * (cos_rew + d_rew + 5.0 * t_rew) / 7.0
        insert = 1.0 if self.peg_inserted() else 0.0
        return PegStages(float(reach), grasp, float(align), insert)

    def reward(self, action: Any = None) -> float:
        """``max(stages) · reward_scale`` (sparse: success · ``reward_scale``)."""
        reward = max(self.staged_rewards()) if self.reward_shaping else float(self.peg_inserted())
        if self.reward_scale is not None:
            reward *= self.reward_scale
        return float(reward)

    def _check_success(self) -> bool:
        return self.peg_inserted()

    # ------------------------------------------------------------------ HyTL interface

    def labels(self) -> set[str]:
        return true_propositions(
            peg_grasped=self.peg_grasped(),
            hole_reached=self.hole_reached(),
            peg_inserted=self.peg_inserted(),
        )

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        reach = self._hole_pos() - REACH_KEYPOINT_OFFSET * self._hole_axis()
        return {"reach": [reach], "grasp": [self._handle_pos()], "push": []}

    def object_observation(self) -> np.ndarray:
        """16 values: peg pos, peg quat (xyzw), gripper→handle, hole pos, cos, t, d."""
        a = self.alignment()
        return np.concatenate(
            [
                self._peg_pos(),
                xyzw(self.sim.data.body_xquat[self.peg_body_id]),
                self._handle_pos() - self._grip_site_pos(),
                self._hole_pos(),
                [a.cos, a.t, a.d],
            ]
        ).astype(np.float32)


class PegInsertionEnv(HyTLEnv):
    __doc__ = env_docstring(
        "Insert a peg into a hole with MAPLE's primitives, under an sc-LTL task formula.",
        description="""
            MAPLE's single-arm peg-in-hole, rebuilt from robosuite 1.5's building blocks
            (robosuite has only a two-arm version; :class:`HyTLPegInsertionTask`): a block fixed
            to the table at world (−0.075, −0.30, 0.90) with a square 6 × 6 cm hole running 16 cm
            through it along world −y (hole centre z 0.90), and a free peg, 20 cm long, 4 × 4 cm
            (1 cm clearance per side), with a green handle at its −x end. Grasp the handle, bring
            the peg in line in front of the hole, slide it in.
        """,
        action_note="Controller goals are clipped to z ≤ 1.00 in this task (MAPLE's setting).",
        state_dim=27,
        objects="""peg position (3), peg quaternion (4, xyzw), handle − grip site (3), hole position
            (3), alignment cos (1, see Rewards), alignment t (1) and alignment d (1)""",
        rewards="""
            With n the hole axis (0, −1, 0), c the hole centre, p the peg centre, v the peg axis:
            t = (c − p) · n, d = ‖n × (p − c)‖, cos = n · v / ‖v‖. ``reward = r_env + r_aff +
            r_phi`` per primitive call (each term in ``info``): ``r_env = max(r_reach, r_grasp,
            r_align, r_insert) · 5`` (at most 5), r_reach = 0.10 (1 − tanh(10 ‖eef − handle‖));
            r_grasp = 0.15 while the handle is grasped; r_align = 0.15 + 0.70 (cos_rew + d_rew +
            5 t_rew) / 7 while grasped; r_insert = 1 on success.
        """,
        starting_state="""
            the peg with x, y ∈ [−0.08, 0.08] around the table centre, yaw ∈ [−157.5°, −22.5°]
            (its far end roughly toward the hole), dropped from 1 cm.
        """,
        specification="""
            - Formula (default): ``F(peg_grasped & F(hole_reached & F peg_inserted))``. Any
              co-safe formula over the propositions can be passed as ``ltl=``.
            - ``peg_grasped``: robosuite's grasp check on the handle's geom only.
            - ``hole_reached``: grasped and lined up in front of the hole, cos > 0.95, d < 0.05,
              0.05 < t ≤ 0.35.
            - ``peg_inserted``: MAPLE's success, d < 0.05, −0.05 ≤ t ≤ 0.05, cos > 0.95 (no
              release needed).
            - Keypoints: grasp = [handle] (threshold 3 cm), reach = [hole + 0.3 m along −n] =
              (−0.075, 0, 0.90), push = [].
            - MAPLE's discrete entropy factor for this task, 0.375, is
              :attr:`~hytl_envs.env.HyTLEnv.discrete_entropy_factor`.
        """,
        differences="""
            robosuite wood textures; the peg is dropped from 1 cm (MAPLE does not state it);
            MAPLE's own propositions for this task were not released, so ``hole_reached`` is
            defined here from MAPLE's alignment terms. Grasp and release step counts are retuned
            for robosuite 1.5's slower gripper.
        """,
        version="MAPLE's primitives, block, peg and reward",
    )

    task = TASKS["HyTL-PegInsertion-v0"]
    model_class = HyTLPegInsertionTask
