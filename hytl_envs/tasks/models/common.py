"""What the four robosuite task models share: MAPLE's common settings and the HyTL hooks.

Every number here is from ``shared/spec/tasks.md`` ("All tasks"). :class:`HyTLTaskModel` is a
plain mixin (not a robosuite env, so robosuite does not register it); each task class lists
it first, before the robosuite class it builds on.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from robosuite.models.arenas import TableArena
from robosuite.models.objects import CompositeObject
from robosuite.utils.mjcf_utils import CustomMaterial
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.placement_samplers import ObjectPositionSampler

#: MAPLE's table placement: the table top's centre at (-0.075, 0, 0.8) (robosuite: (0, 0, 0.8)).
TABLE_OFFSET = (-0.075, 0.0, 0.8)
#: Table size (x, y, thickness) and friction (sliding, torsional, rolling): robosuite's defaults.
TABLE_FULL_SIZE = (0.8, 0.8, 0.05)
TABLE_FRICTION = (1.0, 5e-3, 1e-4)
#: MAPLE's Panda start: ``[0, π/16, 0, -π/2 - π/3, 0, π - 0.2, π/4]`` (robosuite 1.5's Panda
#: default is the same vector; it is pinned here so a robosuite change cannot move it).
PANDA_INIT_QPOS = (0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4.0)
#: robosuite's default joint noise: Gaussian, σ = 0.02 rad per joint.
INITIALIZATION_NOISE = {"magnitude": 0.02, "type": "gaussian"}
#: robosuite's horizon is never reached: the HyTL env counts its own 150-step budget.
LARGE_HORIZON = 10**9

#: The robosuite arguments every task model defaults differently from robosuite (tasks.md).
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

    Attributes:
        propositions: the task's atomic propositions, in vocabulary order.
        default_formula: the task's default sc-LTL formula (infix).
        primitive_overrides: :class:`hytl_envs.primitives.PrimitiveConfig` fields this task
            changes (``PrimitiveConfig().replace(**primitive_overrides)``).
        discrete_entropy_factor: MAPLE's per-task factor of the discrete target entropy, or
            ``None`` for the algorithm's default.
    """

    propositions: ClassVar[tuple[str, ...]] = ()
    default_formula: ClassVar[str] = ""
    primitive_overrides: ClassVar[Mapping[str, Any]] = {}
    discrete_entropy_factor: ClassVar[float | None] = None

    # Set by the robosuite classes these models are mixed into.
    sim: Any
    robots: list[Any]
    rng: np.random.Generator
    control_freq: float
    placement_initializer: ObjectPositionSampler | None

    # ------------------------------------------------------------------ the HyTL interface

    def labels(self) -> set[str]:
        """Every proposition of :attr:`propositions` that holds in the current state."""
        raise NotImplementedError

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        """Affordance keypoints (world positions): ``{"reach": [...], "grasp": [...], "push": [...]}``."""
        raise NotImplementedError

    def object_observation(self) -> np.ndarray:
        """The task's object observation (float32), in tasks.md's order."""
        raise NotImplementedError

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

    def _take_task_settings(self, kwargs: dict[str, Any]) -> dict[str, Any]:
        """Store the table, reward and placement settings of a task built here on
        ``ManipulationEnv`` (which does not take them) and return the remaining arguments."""
        kwargs = with_defaults(kwargs)
        self.table_full_size = kwargs.pop("table_full_size")
        self.table_friction = kwargs.pop("table_friction")
        self.table_offset = np.array(kwargs.pop("table_offset", TABLE_OFFSET))
        self.reward_scale = kwargs.pop("reward_scale")
        self.reward_shaping = kwargs.pop("reward_shaping")
        self.use_object_obs = kwargs.pop("use_object_obs", True)
        self.placement_initializer = kwargs.pop("placement_initializer", None)
        return kwargs

    def _table_arena(self) -> TableArena:
        """Place the robot at the table and build MAPLE's table (tasks built on ``ManipulationEnv``)."""
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        arena.set_origin([0, 0, 0])
        return arena

    def _setup_observables(self) -> dict[str, Observable]:
        return self._add_object_state_observable(super()._setup_observables())  # type: ignore[misc]

    def _place_objects(self) -> None:
        """Set every sampled object's free joint (robosuite's ``_reset_internal`` pattern)."""
        for pos, quat, obj in self.placement_initializer.sample().values():
            self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([np.array(pos), np.array(quat)]))

    def _add_object_state_observable(self, observables: dict[str, Observable]) -> dict[str, Observable]:
        """Add ``object_state`` (:meth:`object_observation`) to robosuite's observables."""
        if self.use_object_obs:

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


def _walk_samplers(sampler: ObjectPositionSampler | None) -> Iterator[ObjectPositionSampler]:
    if sampler is None:
        return
    yield sampler
    for child in getattr(sampler, "samplers", {}).values():
        yield from _walk_samplers(child)
