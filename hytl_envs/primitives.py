"""MAPLE's five behaviour primitives, ported to robosuite 1.5's absolute world-frame OSC_POSE.

A hybrid action is a primitive index and a padded vector of :data:`PARAM_DIM` = 8 values in
[-1, 1]; each primitive reads only the slots it needs:

========== ========================= ============= =========== ============ ==========
slot       atomic                    reach         grasp       push         release
========== ========================= ============= =========== ============ ==========
0:3        Δxyz (× 5 cm)             target xyz    target xyz  start xyz    –
3          Δyaw (× 0.5 rad)          –             yaw         yaw          –
4          gripper (< −0.1 open,     –             –           –            –
           > 0.1 close, else hold)
5:8        –                         –             –           push Δxyz    –
========== ========================= ============= =========== ============ ==========

This module is pure numpy: it knows nothing about robosuite. A primitive is executed by
:func:`execute` against an :class:`Arm`, one low-level control step at a time; the environment
supplies the arm (a thin adapter over robosuite's controller), so the primitive logic, the goal
clipping and the top-down orientation live here, in one place.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

#: One-hot order of the primitives (MAPLE's ``open`` is called ``release`` here).
PRIMITIVE_NAMES: tuple[str, ...] = ("atomic", "reach", "grasp", "push", "release")
#: K, the number of primitives.
NUM_PRIMITIVES = len(PRIMITIVE_NAMES)
#: P, the length of the padded parameter vector every primitive receives.
PARAM_DIM = 8

ATOMIC, REACH, GRASP, PUSH, RELEASE = range(NUM_PRIMITIVES)


@dataclass(frozen=True)
class PrimitiveConfig:
    """Geometry, thresholds and step budgets of the primitives (MAPLE's values unless noted).

    Every position is in the world frame, in metres; every angle in radians. Tasks override
    single fields with :func:`dataclasses.replace` (e.g. Nut Assembly's grasp affordance
    threshold, Peg Insertion's lower goal ceiling).

    Args:
        workspace_low: lower corner of the box that absolute position parameters map onto.
        workspace_high: upper corner of that box.
        contact_z_max: ceiling of the target z for the contact primitives (grasp, push).
        goal_low: lower corner of the box every controller goal is clipped to.
        goal_high: upper corner of that box.
        yaw_range: the absolute yaw parameter maps [-1, 1] linearly onto this interval.
        lift_height: height the reach, grasp and push paths rise to before moving over.
        path_threshold: distance under which a path waypoint counts as reached.
        yaw_threshold: the grasp and push paths descend only once the gripper yaw is this close
            to its target.
        atomic_pos_scale: metres per unit of the atomic Δxyz parameters.
        atomic_yaw_scale: radians per unit of the atomic Δyaw parameter.
        push_delta_scale: metres per unit of the push Δxyz parameters.
        max_steps: low-level step budget of each primitive (MAPLE's, except grasp: see below).
        grasp_close_steps: low-level steps the grasp spends closing at its target. robosuite
            1.5 moves the Panda's gripper command by 0.2 per control step (v1.1: 2.5x faster),
            so closing from fully open (-1) reaches contact with a 4 cm cube only after ~5
            steps; 8 steps leave the command at +0.6, a firm grip (MAPLE: 2 closing + 3
            holding steps on v1.1). With a reach path of up to 15 steps the grasp budget is
            raised from MAPLE's 20 to 25.
        release_steps: low-level steps the release spends opening: 10 (MAPLE: 4 on v1.1's
            2.5x faster gripper), so that the command always ends fully open (-1), whatever
            it was. From a fully closed command (+1) the fingers only clear a 4 cm cube after
            ~6 steps, and a lifted cube is then still in the air.
        affordance_thresholds: per-axis half-widths of the box around a keypoint inside which
            a primitive's target scores affordance 1.
    """

    workspace_low: tuple[float, float, float] = (-0.30, -0.30, 0.80)
    workspace_high: tuple[float, float, float] = (0.15, 0.30, 0.95)
    contact_z_max: float = 0.85
    goal_low: tuple[float, float, float] = (-0.30, -0.30, 0.75)
    goal_high: tuple[float, float, float] = (0.15, 0.30, 1.15)
    yaw_range: tuple[float, float] = (-3.09, -0.05)
    lift_height: float = 0.95
    path_threshold: float = 0.02
    yaw_threshold: float = 0.2
    atomic_pos_scale: float = 0.05
    atomic_yaw_scale: float = 0.5
    push_delta_scale: tuple[float, float, float] = (0.25, 0.25, 0.05)
    max_steps: Mapping[str, int] = field(
        default_factory=lambda: {"atomic": 1, "reach": 15, "grasp": 25, "push": 20, "release": 10}
    )
    grasp_close_steps: int = 8
    release_steps: int = 10
    affordance_thresholds: Mapping[str, tuple[float, float, float]] = field(
        default_factory=lambda: {
            "reach": (0.06, 0.06, 0.06),
            "grasp": (0.03, 0.03, 0.03),
            "push": (0.12, 0.12, 0.04),
        }
    )

    def replace(self, **changes: object) -> PrimitiveConfig:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def position_bounds(self, primitive: str) -> tuple[np.ndarray, np.ndarray]:
        """The box the absolute position parameters of ``primitive`` map onto."""
        low = np.array(self.workspace_low, dtype=np.float64)
        high = np.array(self.workspace_high, dtype=np.float64)
        if primitive in ("grasp", "push"):
            high[2] = min(high[2], self.contact_z_max)
        return low, high


@dataclass(frozen=True)
class PrimitiveCommand:
    """A decoded hybrid action: what one primitive call is asked to do (world frame).

    Attributes:
        name: the primitive's name, one of :data:`PRIMITIVE_NAMES`.
        target: reach/grasp target or push start point (None for atomic and release).
        yaw: absolute gripper yaw for grasp and push (before the 180° symmetry is applied).
        delta: atomic Δxyz, or the push displacement from its start point.
        yaw_delta: atomic Δyaw.
        gripper: atomic gripper command: −1 opens, +1 closes, 0 holds (:func:`binary_gripper`).
    """

    name: str
    target: np.ndarray | None = None
    yaw: float | None = None
    delta: np.ndarray | None = None
    yaw_delta: float = 0.0
    gripper: float = 0.0


class PrimitiveResult(NamedTuple):
    """What a primitive reports after running.

    Attributes:
        low_level_steps: controller steps it took (at least 1).
        reached: whether it reached its goal (reach/push: within ``path_threshold`` of the
            end point; grasp: the closing sequence finished; atomic and release: always).
    """

    low_level_steps: int
    reached: bool


class Arm(Protocol):
    """What a primitive needs from the robot: read the grip site, send one control step."""

    def eef_pos(self) -> np.ndarray:
        """World position of the gripper's grip site."""
        ...

    def eef_yaw(self) -> float:
        """Yaw of the grip site in the ``euler(π, 0, yaw)`` (top-down) convention."""
        ...

    def step(self, goal_pos: np.ndarray, goal_yaw: float, gripper: float) -> None:
        """Run one low-level control step towards a top-down pose, with a gripper command."""
        ...


# --------------------------------------------------------------------------- orientation


def top_down_rotvec(yaw: float) -> np.ndarray:
    """Axis-angle of ``R = euler(π, 0, yaw) = Rz(yaw) · Rx(π)``: the gripper pointing down.

    ``Rz(yaw) · Rx(π)`` is a half turn about the horizontal axis at angle yaw/2, so its axis-angle
    is ``π · (cos(yaw/2), sin(yaw/2), 0)``.
    """
    half = 0.5 * yaw
    return np.array([np.pi * np.cos(half), np.pi * np.sin(half), 0.0])


def yaw_of_rotation(rotation: np.ndarray) -> float:
    """Yaw of a (near) top-down rotation matrix in the ``euler(π, 0, yaw)`` convention.

    The first column of ``Rz(yaw) · Rx(π)`` is ``(cos yaw, sin yaw, 0)``.
    """
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def wrap_angle(angle: float) -> float:
    """Angle wrapped into [-π, π)."""
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


def nearest_symmetric_yaw(yaw: float, reference: float, period: float = np.pi) -> float:
    """The yaw equivalent to ``yaw`` under a ``period`` symmetry that is nearest ``reference``.

    The parallel-jaw gripper is symmetric under half turns (``period=π``), a cube under quarter
    turns (``period=π/2``). Choosing the nearest equivalent keeps the arm from rotating up to
    180° to reach an orientation it could reach by a small turn.
    """
    return float(reference + (yaw - reference + 0.5 * period) % period - 0.5 * period)


# --------------------------------------------------------------------------- parameter maps


def _to_unit(value: np.ndarray | float, low: np.ndarray | float, high: np.ndarray | float) -> np.ndarray:
    return 2.0 * (np.asarray(value, dtype=np.float64) - low) / (np.asarray(high) - low) - 1.0


def _from_unit(unit: np.ndarray | float, low: np.ndarray | float, high: np.ndarray | float) -> np.ndarray:
    return low + (np.asarray(unit, dtype=np.float64) + 1.0) * 0.5 * (np.asarray(high) - low)


#: MAPLE's binary gripper: an atomic gripper value within this of 0 holds the fingers as they are.
GRIPPER_DEAD_ZONE = 0.1


def binary_gripper(value: float) -> float:
    """MAPLE's binary gripper command: 0 (hold) where ``|value| < 0.1``, else ``±1`` by its sign.

    robosuite moves the fingers by the command's sign, so without the dead zone a value just
    below 0 (the mean of an untrained policy) opens a held object.
    """
    return 0.0 if abs(value) < GRIPPER_DEAD_ZONE else float(np.sign(value))


def decode(primitive: int, params: np.ndarray, config: PrimitiveConfig) -> PrimitiveCommand:
    """Map a primitive index and its parameters (already in [-1, 1]) to a world-frame command."""
    name = PRIMITIVE_NAMES[primitive]
    if name == "atomic":
        return PrimitiveCommand(
            name,
            delta=params[0:3] * config.atomic_pos_scale,
            yaw_delta=float(params[3]) * config.atomic_yaw_scale,
            gripper=binary_gripper(float(params[4])),
        )
    if name == "release":
        return PrimitiveCommand(name)
    low, high = config.position_bounds(name)
    target = _from_unit(params[0:3], low, high)
    if name == "reach":
        return PrimitiveCommand(name, target=target)
    yaw = float(_from_unit(params[3], *config.yaw_range))
    if name == "grasp":
        return PrimitiveCommand(name, target=target, yaw=yaw)
    return PrimitiveCommand(
        name, target=target, yaw=yaw, delta=params[5:8] * np.asarray(config.push_delta_scale)
    )


def yaw_to_param(yaw: float, config: PrimitiveConfig) -> float:
    """The absolute yaw parameter for a world yaw, using the gripper's half-turn symmetry.

    The yaw is shifted by multiples of π into the parameter interval ``config.yaw_range``
    (clipped where it falls in the 0.1 rad gap the interval leaves).
    """
    low, high = config.yaw_range
    shifted = low + (yaw - low) % np.pi
    return float(np.clip(_to_unit(np.clip(shifted, low, high), low, high), -1.0, 1.0))


def encode(
    primitive: int,
    config: PrimitiveConfig,
    target: Sequence[float] | None = None,
    yaw: float | None = None,
    delta: Sequence[float] | None = None,
    gripper: float | None = None,
) -> np.ndarray:
    """Parameters making ``primitive`` aim at world-frame values: the inverse of :func:`decode`.

    Args:
        primitive: primitive index.
        config: the primitive geometry.
        target: reach/grasp target or push start (required for those three).
        yaw: grasp/push absolute yaw (required there); atomic Δyaw (default 0).
        delta: atomic Δxyz (default 0) or push displacement (required for push).
        gripper: atomic gripper command (default 0: hold).

    Returns:
        float32 parameters of length :data:`PARAM_DIM`, clipped to [-1, 1] (targets outside the
        workspace are clipped to it).
    """
    name = PRIMITIVE_NAMES[primitive]
    params = np.zeros(PARAM_DIM, dtype=np.float64)

    def require(value: object, what: str) -> None:
        if value is None:
            raise ValueError(f"encode_action({name!r}) needs {what}")

    if name == "atomic":
        if delta is not None:
            params[0:3] = np.asarray(delta, dtype=np.float64) / config.atomic_pos_scale
        params[3] = (0.0 if yaw is None else yaw) / config.atomic_yaw_scale
        params[4] = 0.0 if gripper is None else gripper
    elif name in ("reach", "grasp", "push"):
        require(target, "a target")
        low, high = config.position_bounds(name)
        params[0:3] = _to_unit(np.asarray(target, dtype=np.float64), low, high)
        if name in ("grasp", "push"):
            require(yaw, "a yaw")
            params[3] = yaw_to_param(float(yaw), config)
        if name == "push":
            require(delta, "a push displacement (delta)")
            params[5:8] = np.asarray(delta, dtype=np.float64) / np.asarray(config.push_delta_scale)
    return np.clip(params, -1.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- affordance


def affordance(
    command: PrimitiveCommand, keypoints: Mapping[str, Sequence[np.ndarray]], config: PrimitiveConfig
) -> float:
    """MAPLE's affordance score of a primitive's target against the task's keypoints.

    ``1`` if the target lies within the per-axis threshold box of some keypoint, else
    ``1 - tanh(10 · min_c Σ_axes max(|c - p| - th, 0))``; atomic and release always score 1, a
    primitive whose keypoint list is empty scores 0.
    """
    if command.name in ("atomic", "release"):
        return 1.0
    points = keypoints.get(command.name, ())
    if len(points) == 0:
        return 0.0
    threshold = np.asarray(config.affordance_thresholds[command.name])
    excess = np.maximum(np.abs(np.asarray(points, dtype=np.float64) - command.target) - threshold, 0.0)
    return float(1.0 - np.tanh(10.0 * excess.sum(axis=1).min()))


# --------------------------------------------------------------------------- execution


def _path_waypoint(
    current: np.ndarray, target: np.ndarray, yaw_aligned: bool, config: PrimitiveConfig
) -> np.ndarray:
    """Next goal of MAPLE's lift / move-over / descend path, recomputed from where the eef is."""
    threshold = config.path_threshold
    if np.linalg.norm(current[:2] - target[:2]) < threshold and yaw_aligned:
        return target  # over the target (and turned): descend onto it
    if current[2] >= config.lift_height - threshold:
        return np.array([target[0], target[1], config.lift_height])  # lifted: move over
    return np.array([current[0], current[1], config.lift_height])  # rise first


def execute(
    command: PrimitiveCommand,
    arm: Arm,
    config: PrimitiveConfig,
    max_steps: int,
    on_step: Callable[[int], None] | None = None,
) -> PrimitiveResult:
    """Run one primitive on ``arm`` for at most ``max_steps`` (≥ 1) low-level control steps.

    Every controller goal is clipped to ``config.goal_low``/``goal_high`` and sent as a top-down
    orientation ``euler(π, 0, yaw)``. Every primitive takes at least one step, so an episode's
    low-level budget always runs out.

    ``on_step``, if given, is called after every low-level step with the number of steps taken
    so far (1, 2, …); a video recorder renders a frame there (:mod:`hytl_envs.video`).
    """
    max_steps = max(1, int(max_steps))
    goal_low = np.asarray(config.goal_low)
    goal_high = np.asarray(config.goal_high)
    threshold = config.path_threshold
    steps = 0

    def send(goal: np.ndarray, yaw: float, gripper: float) -> None:
        nonlocal steps
        arm.step(np.clip(goal, goal_low, goal_high), yaw, gripper)
        steps += 1
        if on_step is not None:
            on_step(steps)

    def follow_path(target: np.ndarray, yaw: float, gripper: float, budget: int) -> bool:
        """Lift / move over / descend until within the threshold of ``target``."""
        for _ in range(budget):
            yaw_aligned = abs(wrap_angle(arm.eef_yaw() - yaw)) < config.yaw_threshold
            send(_path_waypoint(arm.eef_pos(), target, yaw_aligned, config), yaw, gripper)
            if np.linalg.norm(arm.eef_pos() - target) < threshold:
                return True
        return False

    def straight_to(target: np.ndarray, yaw: float, gripper: float, budget: int) -> bool:
        for _ in range(budget):
            send(target, yaw, gripper)
            if np.linalg.norm(arm.eef_pos() - target) < threshold:
                return True
        return False

    current_yaw = arm.eef_yaw()
    if command.name == "atomic":
        send(arm.eef_pos() + command.delta, current_yaw + command.yaw_delta, command.gripper)
        return PrimitiveResult(steps, True)
    if command.name == "release":
        hold = arm.eef_pos()
        for _ in range(min(config.release_steps, max_steps)):
            send(hold, current_yaw, -1.0)
        return PrimitiveResult(steps, steps == config.release_steps)

    target = np.clip(command.target, goal_low, goal_high)
    if command.name == "reach":
        # The gripper is held as it is (command 0) and the current yaw kept, made top-down.
        reached = follow_path(target, current_yaw, 0.0, max_steps)
        return PrimitiveResult(steps, reached)

    yaw = nearest_symmetric_yaw(command.yaw, current_yaw, np.pi)
    if command.name == "grasp":
        # Approach open, leaving room for the closing sequence, then close at the target.
        approach_budget = max(1, max_steps - config.grasp_close_steps)
        reached = follow_path(target, yaw, -1.0, approach_budget)
        if not reached:
            return PrimitiveResult(steps, False)
        close_steps = min(config.grasp_close_steps, max_steps - steps)
        for _ in range(close_steps):
            send(target, yaw, 1.0)
        return PrimitiveResult(steps, close_steps == config.grasp_close_steps)

    # push: closed gripper to the start point along the path, then straight to start + delta.
    end = np.clip(target + command.delta, goal_low, goal_high)
    reached_start = follow_path(target, yaw, 1.0, max_steps)
    if not reached_start or steps >= max_steps:
        return PrimitiveResult(steps, False)
    reached = straight_to(end, yaw, 1.0, max_steps - steps)
    return PrimitiveResult(steps, reached)
