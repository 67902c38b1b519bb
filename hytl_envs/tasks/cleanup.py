"""``HyTL-Cleanup-v0``: spam into the bin and jello onto its spot,
specified as ``F jello_pushed & F spam_in_bin``."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.objects import BoxObject, CompositeObject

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

#: The bin, attached to the table at table-local (-0.175, -0.175, 0): world (-0.25, -0.175, 0.775).
BIN_TABLE_POS = (-0.175, -0.175, 0.0)
BIN_FRICTION = (1.0, 0.005, 0.0001)
#: Bin geoms in the bin frame: (name, half-size, position). Base z 0.775-0.815, walls to 0.875,
#: interior 0.18 × 0.28 m.
BIN_GEOMS = (
    ("base", (0.1, 0.15, 0.02), (0.0, 0.0, 0.02)),
    ("wall_neg_y", (0.11, 0.01, 0.05), (0.0, -0.15, 0.05)),
    ("wall_pos_y", (0.11, 0.01, 0.05), (0.0, 0.15, 0.05)),
    ("wall_neg_x", (0.01, 0.15, 0.05), (-0.1, 0.0, 0.05)),
    ("wall_pos_x", (0.01, 0.15, 0.05), (0.1, 0.0, 0.05)),
)
#: The storage patch (visual only): half (0.2, 0.4, 0.026) at table-local (-0.2, 0, 0).
STORAGE_TABLE_POS = (-0.2, 0.0, 0.0)
STORAGE_HALF_SIZE = (0.2, 0.4, 0.026)
#: Where jello is pushed to (world xy, on the storage patch) and how close counts as pushed.
PUSH_TARGET_XY = (-0.225, 0.15)
PUSHED_DISTANCE = 0.10
#: Objects: box half-sizes, density 1000 (MuJoCo's default).
SPAM_HALF_SIZE = (0.03, 0.0165, 0.02475)
JELLO_HALF_SIZE = (0.042, 0.051, 0.015)  # 10.2 cm wide: wider than the ~8 cm gripper opening
OBJECT_DENSITY = 1000.0
#: Placement, table-relative (world x ∈ [-0.075, 0.085]), random yaw, non-overlapping. The
#: z offset is not in MAPLE's spec; 0.01 is robosuite's Stack value.
OBJECT_X_RANGE = (0.0, 0.16)
OBJECT_Y_RANGE = (-0.16, 0.16)
OBJECT_Z_OFFSET = 0.01
#: In the bin: the spam's centre within the bin's walls (``|dx| < 0.10``, ``|dy| < 0.15``) and below 0.85.
IN_BIN_HALF_XY = (0.10, 0.15)
IN_BIN_MAX_Z = 0.85
#: The lift stage's target height: the table body's centre (z 0.775) + 0.15, as in Nut Assembly.
LIFT_TARGET_Z = 0.925
#: The reach keypoint: this far above the bin's origin.
REACH_KEYPOINT_HEIGHT = 0.15


class CleanupStages(NamedTuple):
    """MAPLE's Cleanup reward terms (unscaled)."""

    reach: float  # 0.1 (1 - tanh(10 ‖eef - spam‖))
    grasp: float  # 0.35 while spam is grasped
    lift: float  # 0.35 + 0.15 (1 - tanh(15 max(0.925 - spam_z, 0))) while grasped
    hover: float  # lift + 0.2 (1 - tanh(10 ‖bin_xy - spam_xy‖)) while grasped
    pnp: float  # 1 with spam in the bin, else max(reach, grasp, lift, hover)
    push: float  # 1 - tanh(5 ‖jello_xy - target_xy‖)


class HyTLCleanupTask(TableTaskModel, ManipulationEnv):
    """MAPLE's Cleanup: put the spam box into the bin and push the jello box onto its spot.

    robosuite 1.5 has no Cleanup; this rebuilds MAPLE's from robosuite's ``TableArena``,
    ``CompositeObject``, ``BoxObject``, materials and ``UniformRandomSampler``, with MAPLE's
    numbers:

    - table: 0.8 × 0.8 × 0.05 m, offset (-0.075, 0, 0.8), friction (1, 5e-3, 1e-4);
    - a visual "storage" patch, half (0.2, 0.4, 0.026) at table-local (-0.2, 0, 0), with a
      visual disc of radius 0.10 marking where the jello counts as pushed;
    - a bin attached to the table at table-local (-0.175, -0.175, 0), world
      (-0.25, -0.175, 0.775): base half (0.1, 0.15, 0.02) at +0.02 (z 0.775-0.815), walls to
      z 0.875, two half (0.11, 0.01, 0.05) at y ±0.15 and two half (0.01, 0.15, 0.05) at
      x ±0.1, friction (1, 0.005, 0.0001); interior 0.18 × 0.28 m;
    - ``spam``: box half (0.03, 0.0165, 0.02475), red, density 1000: pick it and place it in
      the bin; ``jello``: box half (0.042, 0.051, 0.015), green, density 1000, wider than the
      gripper opens, so it can only be pushed;
    - both start at table-relative x ∈ [0, 0.16], y ∈ [-0.16, 0.16], random yaw,
      non-overlapping, z offset 0.01.

    Reward ``(pnp + push) · reward_scale`` (at most 10), the terms of :class:`CleanupStages`.
    The spam is in the bin when its centre is within ``|dx| < 0.10``, ``|dy| < 0.15`` of the bin's
    centre and below z 0.85; the jello is pushed when its centre is within 0.10 m (xy) of
    (-0.225, 0.15). Success: both. Sparse reward (``reward_shaping=False``):
    ``(in_bin + pushed) · reward_scale``.

    Differences from MAPLE: plain robosuite wood textures instead of MAPLE's photo textures
    (robosuite 1.5 ships neither). As MAPLE's, the lift and hover terms are paid only while
    the spam is grasped.

    Args:
        **kwargs: as :class:`~hytl_envs.tasks.common.TableTaskModel`.
    """

    # ------------------------------------------------------------------ model

    def _load_model(self) -> None:
        super()._load_model()
        arena = self._table_arena()

        self.bin = box_assembly(
            "bin", BIN_GEOMS, (0.11, 0.16, 0.05), ["bin_wood_mat"] * len(BIN_GEOMS), BIN_FRICTION, joints=None
        )
        self.bin.append_material(wood_material("WoodDark", "bin_wood"))
        # The push-target disc in the storage frame, just above the patch's top face.
        push_target_local = (
            PUSH_TARGET_XY[0] - TABLE_BODY_POS[0] - STORAGE_TABLE_POS[0],
            PUSH_TARGET_XY[1] - TABLE_BODY_POS[1] - STORAGE_TABLE_POS[1],
            STORAGE_HALF_SIZE[2] + 0.0005,
        )
        self.storage = CompositeObject(
            name="storage",
            total_size=STORAGE_HALF_SIZE,
            geom_types=["box", "cylinder"],
            geom_sizes=[STORAGE_HALF_SIZE, (PUSHED_DISTANCE, 0.0005)],
            geom_locations=[(0.0, 0.0, 0.0), push_target_local],
            geom_names=["patch", "push_target"],
            geom_rgbas=[(0.55, 0.45, 0.35, 1.0), (0.2, 0.6, 0.2, 0.6)],
            locations_relative_to_center=True,
            joints=None,
            obj_types="visual",
        )
        self._fix_to_table(arena, self.bin, BIN_TABLE_POS)
        self._fix_to_table(arena, self.storage, STORAGE_TABLE_POS)

        self.spam, self.jello = (
            BoxObject(
                name=name,
                size=size,
                rgba=rgba,
                material=wood_material(texture, f"{name}_wood"),
                density=OBJECT_DENSITY,
            )
            for name, size, rgba, texture in (
                ("spam", SPAM_HALF_SIZE, (0.8, 0.1, 0.1, 1.0), "WoodRed"),
                ("jello", JELLO_HALF_SIZE, (0.1, 0.7, 0.1, 1.0), "WoodGreen"),
            )
        )
        objects = [self.spam, self.jello]
        self._place_on_table("ObjectSampler", objects, OBJECT_X_RANGE, OBJECT_Y_RANGE, OBJECT_Z_OFFSET)
        self._build_task(arena, objects, fixtures=(self.bin, self.storage))

    def _setup_references(self) -> None:
        super()._setup_references()
        self.spam_body_id, self.jello_body_id, self.bin_body_id = (
            self.sim.model.body_name2id(obj.root_body) for obj in (self.spam, self.jello, self.bin)
        )

    # ------------------------------------------------------------------ geometry

    def _spam_pos(self) -> np.ndarray:
        return self._body_pos(self.spam_body_id)

    def _jello_pos(self) -> np.ndarray:
        return self._body_pos(self.jello_body_id)

    def _bin_pos(self) -> np.ndarray:
        return self._body_pos(self.bin_body_id)

    def spam_in_bin(self) -> bool:
        """The spam's centre inside the bin's walls and below z 0.85."""
        offset = np.abs(self._spam_pos()[:2] - self._bin_pos()[:2])
        return bool(np.all(offset < IN_BIN_HALF_XY) and self._spam_pos()[2] < IN_BIN_MAX_Z)

    def push_distance(self) -> float:
        """‖jello_xy - target_xy‖."""
        return float(np.linalg.norm(self._jello_pos()[:2] - np.array(PUSH_TARGET_XY)))

    def jello_pushed(self) -> bool:
        """The jello's centre within 0.10 m (xy) of the push target."""
        return self.push_distance() <= PUSHED_DISTANCE

    # ------------------------------------------------------------------ reward and success

    def staged_rewards(self) -> CleanupStages:
        """MAPLE's terms (see :class:`CleanupStages`)."""
        spam = self._spam_pos()
        reach = 0.1 * (1.0 - np.tanh(10.0 * np.linalg.norm(self._grip_site_pos() - spam)))
        grasped = self._grasping(self.spam)
        grasp = 0.35 if grasped else 0.0
        lift = hover = 0.0
        if grasped:  # MAPLE pays lift and hover only while the spam is held
            lift = 0.35 + 0.15 * (1.0 - np.tanh(15.0 * max(LIFT_TARGET_Z - spam[2], 0.0)))
            hover = lift + 0.2 * (1.0 - np.tanh(10.0 * np.linalg.norm(self._bin_pos()[:2] - spam[:2])))
        pnp = 1.0 if self.spam_in_bin() else max(reach, grasp, lift, hover)
        push = 1.0 - np.tanh(5.0 * self.push_distance())
        return CleanupStages(float(reach), grasp, float(lift), float(hover), float(pnp), float(push))

    def reward(self, action: Any = None) -> float:
        """``(pnp + push) · reward_scale`` (sparse: ``(in_bin + pushed) · reward_scale``)."""
        if self.reward_shaping:
            stages = self.staged_rewards()
            reward = stages.pnp + stages.push
        else:
            reward = float(self.spam_in_bin()) + float(self.jello_pushed())
        if self.reward_scale is not None:
            reward *= self.reward_scale
        return float(reward)

    def _check_success(self) -> bool:
        """Spam in the bin and jello pushed."""
        return self.spam_in_bin() and self.jello_pushed()

    # ------------------------------------------------------------------ HyTL interface

    def labels(self) -> set[str]:
        return true_propositions(
            jello_pushed=self.jello_pushed(),
            spam_in_bin=self.spam_in_bin(),
        )

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        return {
            "reach": [self._bin_pos() + np.array((0.0, 0.0, REACH_KEYPOINT_HEIGHT))],
            "grasp": [self._spam_pos()],
            "push": [self._jello_pos()],
        }

    def object_observation(self) -> np.ndarray:
        """14 values: spam pos, jello pos, spam quat (xyzw), jello quat (xyzw)."""
        data = self.sim.data
        return np.concatenate(
            [
                self._spam_pos(),
                self._jello_pos(),
                xyzw(data.body_xquat[self.spam_body_id]),
                xyzw(data.body_xquat[self.jello_body_id]),
            ]
        ).astype(np.float32)


class CleanupEnv(HyTLEnv):
    __doc__ = env_docstring(
        "Tidy the table: pick-and-place one box, push the other, under an sc-LTL formula.",
        description="""
            MAPLE's Cleanup, rebuilt from robosuite 1.5's building blocks (robosuite has no
            Cleanup; :class:`HyTLCleanupTask`): the table (top at z 0.80) with a visual storage
            patch (half (0.2, 0.4, 0.026) at table-local (−0.2, 0, 0)) marked with a disc of radius
            0.10 around the push target (−0.225, 0.15), a bin fixed to the table at world
            (−0.25, −0.175, 0.775) (interior ≈ 0.18 × 0.28 m, walls to z 0.875), a red ``spam`` box
            (half (0.03, 0.0165, 0.02475)) to pick and drop into the bin, and a green ``jello`` box
            (half (0.042, 0.051, 0.015)), wider than the gripper opens, that can only be pushed.
        """,
        state_dim=25,
        objects="""spam position (3), jello position (3), spam quaternion (4, xyzw), jello quaternion
            (4, xyzw)""",
        rewards="""
            ``reward = r_env + r_aff + r_phi`` per primitive call (each term in ``info``). ``r_env =
            (rew_pnp + rew_push) · 5`` (at most 10): rew_pnp = 1 with the spam in the bin, else
            max(r_reach, r_grasp, r_lift, r_hover) (r_reach = 0.1 (1 − tanh(10 ‖eef − spam‖)),
            r_grasp = 0.35 while grasped, r_lift = 0.35 + 0.15 (1 − tanh(15 max(0.925 − z, 0)))
            while grasped, r_hover = r_lift + 0.2 (1 − tanh(10 ‖bin_xy − spam_xy‖)) while grasped);
            rew_push = 1 − tanh(5 ‖jello_xy − target_xy‖).
        """,
        starting_state="""
            both boxes uniformly at world x ∈ [−0.075, 0.085], y ∈ [−0.16, 0.16], random yaw, not
            overlapping, dropped from 1 cm.
        """,
        specification="""
            - Formula (default): ``F jello_pushed & F spam_in_bin``, both, in either order. Any
              co-safe formula over the propositions can be passed as ``ltl=``, e.g.
              ``F(spam_in_bin & F jello_pushed)`` to put the spam away first.
            - ``spam_in_bin``: the spam's centre within the bin's walls (``|dx| < 0.10``, ``|dy| < 0.15``
              from the bin's centre) and below z 0.85.
            - ``jello_pushed``: the jello's centre within 0.10 m (xy) of the push target
              (−0.225, 0.15).
            - Keypoints: grasp = [spam], push = [jello], reach = [bin + (0, 0, 0.15)].
        """,
        differences="""
            robosuite wood textures instead of MAPLE's photo textures (robosuite 1.5 ships
            neither); as MAPLE's, the lift and hover terms are paid only while the spam is
            grasped; the objects are dropped from 1 cm (MAPLE does not state it). Grasp and
            release step counts are retuned for robosuite 1.5's slower gripper.
        """,
        version="MAPLE's primitives, arena and reward",
    )

    task = TASKS["HyTL-Cleanup-v0"]
    model_class = HyTLCleanupTask
