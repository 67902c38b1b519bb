"""What the HyTL task models share: MAPLE's common settings and the HyTL hooks.

Every task is a robosuite environment class that also lists :class:`HyTLTaskModel` (a plain
mixin, not a robosuite env, so robosuite does not register it) first among its bases: the
hooks the HyTL env reads after every primitive. :class:`TableTaskModel` adds what a task
built from robosuite's building blocks on ``ManipulationEnv`` needs (the table, placing the
objects at reset).

The common settings are MAPLE's: the table 7.5 cm nearer the robot than robosuite's, reward
scale 5, 10 Hz, robosuite's Panda start and joint noise.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from robosuite.models.arenas import TableArena
from robosuite.models.objects import CompositeObject, MujocoObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import CustomMaterial, array_to_string, find_elements, new_element
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.placement_samplers import ObjectPositionSampler, UniformRandomSampler

from hytl_envs.tasks import WORKSPACE_CAMERA

#: MAPLE's table placement: the table top's centre at (-0.075, 0, 0.8) (robosuite: (0, 0, 0.8)).
TABLE_OFFSET = (-0.075, 0.0, 0.8)
#: Table size (x, y, thickness) and friction (sliding, torsional, rolling): robosuite's defaults.
TABLE_FULL_SIZE = (0.8, 0.8, 0.05)
TABLE_FRICTION = (1.0, 5e-3, 1e-4)
#: The table body's centre (fixtures such as Cleanup's bin are children of the table body).
TABLE_BODY_POS = np.array(TABLE_OFFSET) - np.array((0.0, 0.0, TABLE_FULL_SIZE[2] / 2))
#: MAPLE's Panda start: ``[0, π/16, 0, -π/2 - π/3, 0, π - 0.2, π/4]`` (robosuite 1.5's Panda
#: default is the same vector; it is pinned here so a robosuite change cannot move it).
PANDA_INIT_QPOS = (0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4.0)
#: robosuite's default joint noise: Gaussian, σ = 0.02 rad per joint.
INITIALIZATION_NOISE = {"magnitude": 0.02, "type": "gaussian"}
#: robosuite's horizon is never reached: the HyTL env counts its own 150-step budget.
LARGE_HORIZON = 10**9

#: Where :data:`~hytl_envs.tasks.WORKSPACE_CAMERA` stands: the point it looks at, its distance
#: (m), azimuth from +x and elevation (°); the table top and the space above it, from the front right.
WORKSPACE_VIEW = {"target": (-0.1, 0.0, 0.97), "distance": 1.05, "azimuth": 20.0, "elevation": 30.0}
WORKSPACE_FOVY = 45.0


def look_at(
    target: Sequence[float], distance: float, azimuth: float, elevation: float
) -> tuple[np.ndarray, np.ndarray]:
    """A camera's position and MuJoCo ``xyaxes`` (its right and up axes) looking at ``target``
    from ``distance`` at ``azimuth`` (from +x, towards +y) and ``elevation`` (degrees)."""
    a, e = np.radians(azimuth), np.radians(elevation)
    position = np.asarray(target) + distance * np.array(
        [np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]
    )
    forward = (np.asarray(target) - position) / distance
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    return position, np.concatenate([right, np.cross(right, forward)])


#: The robosuite arguments every task model defaults differently from robosuite: MAPLE's
#: settings, no cameras, and what the HyTL env relies on (``hard_reset=False``, a horizon
#: never reached, ``ignore_done``).
ROBOSUITE_DEFAULTS: dict[str, Any] = {
    "robots": "Panda",
    "initialization_noise": INITIALIZATION_NOISE,
    "table_full_size": TABLE_FULL_SIZE,
    "table_friction": TABLE_FRICTION,
    "use_camera_obs": False,
    "has_renderer": False,
    "has_offscreen_renderer": False,
    "reward_scale": 5.0,
    "reward_shaping": True,
    "control_freq": 10,
    "horizon": LARGE_HORIZON,
    "ignore_done": True,
    "hard_reset": False,
}


def with_defaults(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``kwargs`` over :data:`ROBOSUITE_DEFAULTS` (a caller's value always wins)."""
    return {**ROBOSUITE_DEFAULTS, **kwargs}


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternion in robosuite's observation order (x, y, z, w)."""
    return np.asarray(quat_wxyz)[[1, 2, 3, 0]]


def true_propositions(**holds: bool) -> set[str]:
    """The names of the propositions that hold: ``true_propositions(a=True, b=False) == {"a"}``."""
    return {name for name, value in holds.items() if value}


def wood_material(texture: str, name: str) -> CustomMaterial:
    """One of robosuite's wood textures as a cube-mapped material (as robosuite's Stack)."""
    return CustomMaterial(
        texture=texture,
        tex_name=name,
        mat_name=f"{name}_mat",
        tex_attrib={"type": "cube"},
        mat_attrib={"texrepeat": "1 1", "specular": "0.4", "shininess": "0.1"},
    )


def box_assembly(
    name: str,
    geoms: Sequence[tuple[str, Sequence[float], Sequence[float]]],
    total_size: Sequence[float],
    materials: Sequence[str],
    friction: Sequence[float],
    **kwargs: Any,
) -> CompositeObject:
    """A rigid object made of boxes, from ``(geom name, half size, centre)`` triples.

    :param materials: one material name per geom
    :param kwargs: further ``CompositeObject`` arguments (``joints=None`` for a fixture, density...)
    """
    return CompositeObject(
        name=name,
        total_size=tuple(total_size),
        geom_types=["box"] * len(geoms),
        geom_sizes=[size for _, size, _ in geoms],
        geom_locations=[pos for _, _, pos in geoms],
        geom_names=[geom_name for geom_name, _, _ in geoms],
        geom_materials=list(materials),
        geom_frictions=[tuple(friction)] * len(geoms),
        locations_relative_to_center=True,
        **kwargs,
    )


class HyTLTaskModel:
    """The interface the HyTL gymnasium env reads from a task model after each primitive.

    A task implements :meth:`labels`, :meth:`keypoints`, :meth:`object_observation` and
    robosuite's ``reward`` (its shaped reward) and ``_check_success``; the robot part of the
    observation, reseeding and the shared robosuite defaults are here. The task's
    propositions, default formula and primitive settings are its
    :class:`~hytl_envs.tasks.TaskSpec`.
    """

    # Set by the robosuite classes these models are mixed into.
    sim: Any
    robots: list[Any]
    rng: np.random.Generator
    control_freq: float
    table_offset: np.ndarray
    placement_initializer: ObjectPositionSampler | None

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**with_defaults(kwargs))

    # ------------------------------------------------------------------ the HyTL interface

    def labels(self) -> set[str]:
        """Every proposition of the task that holds in the current state."""
        raise NotImplementedError

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        """Affordance keypoints (world positions): ``{"reach": [...], "grasp": [...], "push": [...]}``."""
        raise NotImplementedError

    def object_observation(self) -> np.ndarray:
        """The task's object observation (float32), in the order of the env's docstring."""
        raise NotImplementedError

    def robot_observation(self) -> np.ndarray:
        """Grip-site position, hand quaternion (xyzw), gripper joint positions and velocities.

        robosuite's ``robot0_eef_pos``, ``robot0_eef_quat``, ``robot0_gripper_qpos`` and
        ``robot0_gripper_qvel``, read from the simulator.
        """
        robot = self.robots[0]
        arm = robot.arms[0]
        data = self.sim.data
        return np.concatenate(
            [
                self._grip_site_pos(),
                xyzw(self._hand_quat()),
                data.qpos[robot._ref_gripper_joint_pos_indexes[arm]],
                data.qvel[robot._ref_gripper_joint_vel_indexes[arm]],
            ]
        )

    def placement_samplers(self) -> list[ObjectPositionSampler]:
        """Every placement sampler of the model (composite samplers and their children).

        Each holds its own ``rng`` reference: reseeding ``env.rng`` alone does not reach them.
        """
        return list(_walk_samplers(self.placement_initializer))

    def reseed(self, seed: int | None) -> None:
        """Give ``env.rng`` and every placement sampler one fresh generator seeded with ``seed``.

        robosuite draws the joint noise from ``env.rng`` and each sampler draws from the
        reference it was built with; both must be replaced for a seeded reset to repeat.
        """
        rng = np.random.default_rng(seed)
        self.rng = rng
        for sampler in self.placement_samplers():
            sampler.rng = rng

    # ------------------------------------------------------------------ shared helpers

    def _initialize_sim(self, xml_string: str | None = None) -> None:
        """robosuite's, with the :data:`WORKSPACE_CAMERA` added to the model (a camera changes
        no physics)."""
        model = self.model  # type: ignore[attr-defined]
        if find_elements(model.worldbody, "camera", {"name": WORKSPACE_CAMERA}, return_first=True) is None:
            position, axes = look_at(**WORKSPACE_VIEW)
            model.worldbody.append(
                new_element(
                    "camera",
                    name=WORKSPACE_CAMERA,
                    pos=array_to_string(position),
                    xyaxes=array_to_string(axes),
                    fovy=str(WORKSPACE_FOVY),
                )
            )
        super()._initialize_sim(xml_string)  # type: ignore[misc]

    def _setup_observables(self) -> dict[str, Observable]:
        """robosuite's observables plus ``object_state`` (:meth:`object_observation`)."""
        observables = super()._setup_observables()  # type: ignore[misc]
        if self.use_object_obs:  # type: ignore[attr-defined]

            @sensor(modality="object")
            def object_state(obs_cache: dict[str, Any]) -> np.ndarray:
                return self.object_observation()

            observables["object_state"] = Observable(
                name="object_state", sensor=object_state, sampling_rate=self.control_freq
            )
        return observables

    def _load_robots(self) -> None:
        super()._load_robots()  # type: ignore[misc]
        robot = self.robots[0]
        if robot.name == "Panda":
            robot.init_qpos = np.array(PANDA_INIT_QPOS)

    def _place_on_table(
        self,
        name: str,
        objects: MujocoObject | list[MujocoObject],
        x_range: tuple[float, float],
        y_range: tuple[float, float],
        z_offset: float,
        rotation: tuple[float, float] | None = None,
    ) -> None:
        """Sample ``objects`` uniformly around the table centre at every reset (robosuite's way).

        Non-overlapping, yaw in ``rotation`` (``None``: any), dropped from ``z_offset``; a
        ``placement_initializer`` passed to the model is used instead.
        """
        if self.placement_initializer is None:
            self.placement_initializer = UniformRandomSampler(
                name=name,
                x_range=x_range,
                y_range=y_range,
                rotation=rotation,
                rotation_axis="z",
                ensure_object_boundary_in_range=False,
                ensure_valid_placement=True,
                reference_pos=self.table_offset,
                z_offset=z_offset,
                rng=self.rng,
            )
        self.placement_initializer.reset()
        self.placement_initializer.add_objects(objects)

    def _build_task(
        self, arena: Any, objects: list[MujocoObject], fixtures: Sequence[MujocoObject] = ()
    ) -> None:
        """The MuJoCo model: arena, robot and objects; ``fixtures`` hang under the table body,
        not in the objects, so their materials are merged here."""
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=objects,
        )
        for fixture in fixtures:
            self.model.merge_assets(fixture)

    def _body_pos(self, body_id: int) -> np.ndarray:
        return self.sim.data.body_xpos[body_id].copy()

    def _grip_site_pos(self) -> np.ndarray:
        """World position of the gripper's grip site (robosuite's ``robot0_eef_pos``)."""
        robot = self.robots[0]
        return self.sim.data.site_xpos[robot.eef_site_id[robot.arms[0]]].copy()

    def _hand_quat(self) -> np.ndarray:
        """Hand body quaternion (w, x, y, z), the frame of robosuite's ``robot0_eef_quat``."""
        robot = self.robots[0]
        body = self.sim.model.body_name2id(robot.robot_model.eef_name[robot.arms[0]])
        return self.sim.data.body_xquat[body].copy()

    def _grasping(self, object_geoms: Any) -> bool:
        """robosuite's grasp check: both finger pads touch ``object_geoms``."""
        return bool(self._check_grasp(gripper=self.robots[0].gripper, object_geoms=object_geoms))  # type: ignore[attr-defined]


class TableTaskModel(HyTLTaskModel):
    """A task built from robosuite's building blocks on ``ManipulationEnv``: MAPLE's table.

    ``ManipulationEnv`` takes neither the table nor the reward settings: they are stored here.

    Args:
        table_full_size, table_friction, table_offset: the table (defaults above).
        reward_scale, reward_shaping: as in robosuite (defaults 5, True).
        use_object_obs: add the ``object_state`` observable (:meth:`object_observation`).
        placement_initializer: a sampler to use instead of the task's own.
        **kwargs: any argument of robosuite's ``ManipulationEnv``; defaults as
            :data:`ROBOSUITE_DEFAULTS`.
    """

    def __init__(self, **kwargs: Any) -> None:
        kwargs = with_defaults(kwargs)
        self.table_full_size = kwargs.pop("table_full_size")
        self.table_friction = kwargs.pop("table_friction")
        self.table_offset = np.array(kwargs.pop("table_offset", TABLE_OFFSET))
        self.reward_scale = kwargs.pop("reward_scale")
        self.reward_shaping = kwargs.pop("reward_shaping")
        self.use_object_obs = kwargs.pop("use_object_obs", True)
        self.placement_initializer = kwargs.pop("placement_initializer", None)
        # The defaults are applied already, and ManipulationEnv takes none of the popped settings.
        super(HyTLTaskModel, self).__init__(**kwargs)

    def _table_arena(self) -> TableArena:
        """Place the robot at the table and build MAPLE's table."""
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        arena.set_origin([0, 0, 0])
        return arena

    def _fix_to_table(
        self, arena: TableArena, fixture: MujocoObject, pos: Sequence[float], **attributes: Any
    ) -> None:
        """Attach ``fixture`` to the table body at table-local ``pos`` (further MJCF attributes:
        ``quat=...``)."""
        body = fixture.get_obj()
        body.set("pos", array_to_string(pos))
        for key, value in attributes.items():
            body.set(key, array_to_string(value))
        arena.table_body.append(body)

    def _reset_internal(self) -> None:
        """robosuite's reset, then every sampled object's free joint set (robosuite's pattern)."""
        super()._reset_internal()  # type: ignore[misc]
        if not self.deterministic_reset:  # type: ignore[attr-defined]
            for pos, quat, obj in self.placement_initializer.sample().values():
                self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([np.array(pos), np.array(quat)]))


def _walk_samplers(sampler: ObjectPositionSampler | None) -> Iterator[ObjectPositionSampler]:
    if sampler is None:
        return
    yield sampler
    for child in getattr(sampler, "samplers", {}).values():
        yield from _walk_samplers(child)
