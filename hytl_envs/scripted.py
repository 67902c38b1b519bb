"""Scripted solutions of the five HyTL tasks: the proof that tasks, primitives and labels fit.

:func:`make_policy` returns, for a HyTL env, a callable from an observation to a hybrid action
that reads only the env's public interface: the observation (its state vector, and the
progressed formula through :attr:`~hytl_envs.env.HyTLEnv.vocabulary`), the affordance
:meth:`~hytl_envs.env.HyTLEnv.keypoints`, :meth:`~hytl_envs.env.HyTLEnv.encode_action` and
:meth:`~hytl_envs.env.HyTLEnv.gripper_yaw`. It never reads the simulator.

Each policy is reactive: at every call it decodes the progressed formula, asks which of the
task's propositions would make it progress (:func:`wanted_propositions`), and picks the
primitive that works towards one of them from the current state (so a dropped object is
grasped again, and a custom formula such as Cleanup's ``F(spam_in_bin & F jello_pushed)`` is
followed in its own order).

Example::

    import gymnasium, hytl_envs
    from hytl_envs.scripted import make_policy

    env = gymnasium.make("HyTL-Cleanup-v0")
    policy = make_policy(env)
    obs, info = env.reset(seed=100)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    print(info["is_success"])
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import gymnasium
import numpy as np

from hytl_envs.env import EEF_POS, GRIPPER_QPOS, OBJECT_STATE, HyTLEnv
from hytl_envs.ltl import FALSE, TRUE, Formula, progress
from hytl_envs.primitives import nearest_symmetric_yaw, wrap_angle
from hytl_envs.tasks import TASKS

#: A hybrid action: (primitive index, 8 parameters).
Action = tuple[int, np.ndarray]
Policy = Callable[[dict[str, np.ndarray]], Action]

#: Table top height (every task).
TABLE_Z = 0.80


def object_slice(start: int, stop: int) -> slice:
    """Values ``start:stop`` of the task's object state, as a slice of the whole state vector."""
    return slice(OBJECT_STATE.start + start, OBJECT_STATE.start + stop)


def wanted_propositions(formula: Formula, propositions: Iterable[str]) -> list[str]:
    """The propositions whose truth alone would make ``formula`` progress without violating it.

    ``F(a & F b)`` wants ``a``; ``F a & F b`` wants both; ``F b`` (after ``a``) wants ``b``.
    """
    wanted = []
    for name in propositions:
        progressed = progress(formula, {name})
        if progressed != formula and progressed != FALSE:
            wanted.append(name)
    return wanted


def yaw_of_quat(quat_xyzw: np.ndarray) -> float:
    """Yaw (rotation about world z) of an xyzw quaternion."""
    x, y, z, w = (float(value) for value in quat_xyzw)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def axis_of_quat(quat_xyzw: np.ndarray) -> np.ndarray:
    """The local +x axis of an xyzw quaternion's rotation, in the world frame."""
    x, y, z, w = (float(value) for value in quat_xyzw)
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])


def finger_gap(state: np.ndarray) -> float:
    """Opening between the Panda's fingers (m): about 0.08 open, 0 closed on nothing."""
    left, right = state[GRIPPER_QPOS]
    return float(left - right)


class ScriptedPolicy:
    """Base of the task scripts: formula decoding and the helpers every script uses.

    Args:
        env: the HyTL env (wrappers are looked through with ``env.unwrapped``).
    """

    #: Yaw error (rad) under which :meth:`careful_grasp` stops turning the gripper.
    TURN_TOLERANCE = 0.15
    #: Height above the grasp target from which :meth:`careful_grasp` grasps.
    APPROACH_HEIGHT = 0.04

    def __init__(self, env: gymnasium.Env) -> None:
        self.env: HyTLEnv = env.unwrapped  # type: ignore[assignment]

    def __call__(self, obs: dict[str, np.ndarray]) -> Action:
        formula = self.env.vocabulary.decode(obs["ltl"])
        if formula == TRUE:  # done: hold still (gripper held) for the rest of the episode
            return self.env.encode_action("atomic")
        # In float64: numpy 2 keeps ``float32 scalar + Python float`` in float32 (NEP 50) where
        # numpy 1 widened it, so float32 arithmetic here would depend on the numpy version.
        state = np.asarray(obs["state"], dtype=np.float64)
        return self.act(state, wanted_propositions(formula, self.env.propositions))

    def act(self, state: np.ndarray, wanted: list[str]) -> Action:
        """The next primitive, given the state vector and the wanted propositions."""
        raise NotImplementedError

    def holding(self, state: np.ndarray, point: np.ndarray, distance: float = 0.03) -> bool:
        """The fingers are closed on something (not fully closed, not open) at ``point``."""
        return 0.005 < finger_gap(state) < 0.07 and bool(np.linalg.norm(state[EEF_POS] - point) < distance)

    def grasp(self, target: np.ndarray, yaw: float, symmetry: float = np.pi) -> Action:
        return self.env.encode_action("grasp", target=target, yaw=yaw, symmetry=symmetry)

    def careful_grasp(
        self, state: np.ndarray, target: np.ndarray, yaw: float, symmetry: float = np.pi
    ) -> Action:
        """A grasp from close by: turn the open gripper first, reach over the target, then grasp.

        The grasp primitive alone rises back to its lift height whenever the descent drifts
        more than 2 cm sideways (frequent near the robot, e.g. at the nut), and spends its
        approach budget doing so; from 4 cm above the target, already turned, it goes
        straight down.
        """
        turn = wrap_angle(
            nearest_symmetric_yaw(yaw, self.env.gripper_yaw(), symmetry) - self.env.gripper_yaw()
        )
        if abs(turn) > self.TURN_TOLERANCE:
            return self.atomic(yaw=float(np.clip(turn, -0.5, 0.5)), gripper=-1.0)
        above = np.array([target[0], target[1], target[2] + self.APPROACH_HEIGHT])
        offset = state[EEF_POS] - above
        if np.linalg.norm(offset[:2]) > 0.015 or offset[2] > 0.03:
            return self.reach(above)
        return self.grasp(target, yaw, symmetry)

    def reach(self, target: np.ndarray) -> Action:
        return self.env.encode_action("reach", target=target)

    def atomic(
        self, delta: Iterable[float] = (0.0, 0.0, 0.0), yaw: float = 0.0, gripper: float = 1.0
    ) -> Action:
        return self.env.encode_action("atomic", delta=tuple(delta), yaw=yaw, gripper=gripper)

    def release(self) -> Action:
        return self.env.encode_action("release")


class LiftPolicy(ScriptedPolicy):
    """Lift: grasp the cube (yaw matched to its faces), then reach 10 cm above where it was."""

    CUBE, CUBE_QUAT = object_slice(0, 3), object_slice(3, 7)

    def act(self, state: np.ndarray, wanted: list[str]) -> Action:
        cube = state[self.CUBE]
        if "cube_lifted" in wanted and self.holding(state, cube):
            return self.reach(np.array([cube[0], cube[1], TABLE_Z + 0.13]))
        return self.grasp(cube, yaw_of_quat(state[self.CUBE_QUAT]), symmetry=np.pi / 2)


class StackPolicy(ScriptedPolicy):
    """Stack: grasp cubeA, reach to just above cubeB, release it there."""

    CUBE_A, CUBE_A_QUAT, CUBE_B = object_slice(0, 3), object_slice(3, 7), object_slice(7, 10)
    #: Grip-site height over cubeB's centre when releasing: the half-sizes (0.025 + 0.02) + 1 cm.
    RELEASE_HEIGHT = 0.055

    def act(self, state: np.ndarray, wanted: list[str]) -> Action:
        cube_a, cube_b = state[self.CUBE_A], state[self.CUBE_B]
        if "cube_stacked" in wanted and self.holding(state, cube_a):
            over_b = cube_b + np.array([0.0, 0.0, self.RELEASE_HEIGHT])
            if np.linalg.norm(state[EEF_POS] - over_b) < 0.02:
                return self.release()
            return self.reach(over_b)
        return self.grasp(cube_a, yaw_of_quat(state[self.CUBE_A_QUAT]), symmetry=np.pi / 2)


class NutAssemblyPolicy(ScriptedPolicy):
    """Nut Assembly: grasp the nut's handle, carry the ring over the round peg, lower, release.

    The ring hangs tilted from the handle, so its centre is lined up with the peg by atomic
    corrections (measured on the nut's own position) before the release.
    """

    NUT, NUT_QUAT = object_slice(0, 3), object_slice(3, 7)
    #: The handle's centre along the nut's local +x.
    HANDLE_OFFSET = 0.06
    #: Grasp height: just below the centre of the handle (2 cm thick) of a nut lying on the table.
    GRASP_Z = TABLE_Z + 0.006
    #: Height of the nut's centre when released over the peg (peg top at z 0.90).
    RELEASE_Z = 0.915
    #: Largest xy offset of the nut's centre from the peg's axis at release (ring clearance 1.1 cm).
    RELEASE_TOLERANCE = 0.006

    def act(self, state: np.ndarray, wanted: list[str]) -> Action:
        nut = state[self.NUT]
        axis = axis_of_quat(state[self.NUT_QUAT])
        handle = nut + self.HANDLE_OFFSET * axis
        if "nut_on_peg" in wanted and self.holding(state, handle):
            peg = self.env.keypoints()["reach"][0]  # over the round peg
            error = np.array([peg[0] - nut[0], peg[1] - nut[1], self.RELEASE_Z - nut[2]])
            if np.linalg.norm(error[:2]) < self.RELEASE_TOLERANCE and abs(error[2]) < 0.015:
                return self.release()
            if np.linalg.norm(error) > 0.04:
                return self.reach(state[EEF_POS] + error)
            return self.atomic(delta=error)
        # Gripper yaw = the nut's yaw (measured to grasp the handle bar best; see the module doc).
        target = np.array([handle[0], handle[1], min(handle[2], self.GRASP_Z)])
        return self.careful_grasp(state, target, yaw_of_quat(state[self.NUT_QUAT]))


class CleanupPolicy(ScriptedPolicy):
    """Cleanup: push the jello onto its spot, pick the spam and drop it into the bin.

    Which comes first follows the formula: ``F(spam_in_bin & F jello_pushed)`` picks first,
    ``F(jello_pushed & F spam_in_bin)`` pushes first, the default either way (pick first, so
    that the spam is off the table while the jello slides).
    """

    SPAM, JELLO, SPAM_QUAT, JELLO_QUAT = (
        object_slice(0, 3),
        object_slice(3, 6),
        object_slice(6, 10),
        object_slice(10, 14),
    )
    #: Gripper yaw relative to the spam's yaw that closes the fingers across its thin side.
    SPAM_GRASP_YAW = np.pi / 2
    PUSH_TARGET = np.array([-0.225, 0.15])
    #: Grip-site height of a push (the fingertips end ~1 cm lower; jello: z 0.80-0.83).
    PUSH_Z = 0.812
    #: Push start: this far behind the jello's face, so that the descent clears it.
    FINGER_CLEARANCE = 0.03
    #: Half-thickness of the closed fingers along the push.
    FINGER_HALF_WIDTH = 0.01
    #: Below this y, the jello is first pushed along +y, clear of the bin (its wall: y -0.015).
    CLEAR_OF_BIN_Y = 0.06

    def act(self, state: np.ndarray, wanted: list[str]) -> Action:
        spam, jello = state[self.SPAM], state[self.JELLO]
        if "spam_in_bin" in wanted:
            return self.pick_and_place(state, spam)
        if "jello_pushed" in wanted:
            return self.push(jello, state[self.JELLO_QUAT])
        return self.release()

    def pick_and_place(self, state: np.ndarray, spam: np.ndarray) -> Action:
        if self.holding(state, spam, distance=0.04):
            over_bin = self.env.keypoints()["reach"][0]
            if np.linalg.norm(state[EEF_POS][:2] - over_bin[:2]) < 0.03:
                return self.release()
            return self.reach(over_bin)
        # Gripper yaw = spam yaw + π/2: the fingers close across its 3.3 cm side.
        return self.careful_grasp(state, spam, yaw_of_quat(state[self.SPAM_QUAT]) + self.SPAM_GRASP_YAW)

    def push(self, jello: np.ndarray, jello_quat: np.ndarray) -> Action:
        to_target = self.PUSH_TARGET - jello[:2]
        if jello[1] < self.CLEAR_OF_BIN_Y:
            # Straight at the target the jello would catch the bin's corner: first along +y.
            to_target = np.array([0.0, self.PUSH_TARGET[1] - jello[1]])
        distance = float(np.linalg.norm(to_target))
        direction = to_target / distance
        # The jello's half-extent along the push, from its yaw, plus the closed fingers' half-width.
        yaw = yaw_of_quat(jello_quat)
        local_x, local_y = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
        half_extent = abs(direction @ local_x) * 0.042 + abs(direction @ local_y) * 0.051
        backoff = half_extent + self.FINGER_CLEARANCE
        start = jello[:2] - backoff * direction
        travel = (backoff - half_extent - self.FINGER_HALF_WIDTH + distance) * direction
        # The push primitive moves at most (0.25, 0.25) m: scale the whole displacement down.
        travel *= min(1.0, 0.25 / max(abs(travel[0]), abs(travel[1])))
        # The closed fingers push as well in any orientation: keep the gripper's yaw (no turn
        # to wait for before the descent).
        return self.env.encode_action("push", target=(*start, self.PUSH_Z), yaw=None, delta=(*travel, 0.0))


class PegInsertionPolicy(ScriptedPolicy):
    """Peg Insertion: grasp the handle, reach in front of the hole, turn the peg into line with
    the hole's axis, then slide it in with atomic moves along -y, centring it on the way."""

    PEG, PEG_QUAT, TO_HANDLE = object_slice(0, 3), object_slice(3, 7), object_slice(7, 10)
    HOLE = object_slice(10, 13)
    #: The hole's axis (world): the peg's axis must point along it.
    HOLE_AXIS_YAW = -np.pi / 2
    #: Where the peg's centre waits in front of the hole: t = 0.2 m before the hole's centre.
    WAIT_T = 0.20
    #: Gripper yaw relative to the peg's that closes the fingers across the handle.
    HANDLE_GRASP_YAW = np.pi / 2
    #: Atomic insertion step along the axis.
    INSERT_STEP = 0.04

    def act(self, state: np.ndarray, wanted: list[str]) -> Action:
        eef = state[EEF_POS]
        handle = eef + state[self.TO_HANDLE]
        if "peg_grasped" in wanted or not self.holding(state, handle):
            # Gripper yaw = peg yaw + π/2: the fingers close across the handle's 4 cm width
            # (closing along the peg's axis would pinch the handle against the shaft).
            return self.careful_grasp(
                state, handle, yaw_of_quat(state[self.PEG_QUAT]) + self.HANDLE_GRASP_YAW
            )
        front = self.env.keypoints()["reach"][0]
        if "hole_reached" in wanted and np.linalg.norm(eef - front) > 0.05 and eef[1] > front[1] - 0.1:
            return self.reach(front)
        axis = axis_of_quat(state[self.PEG_QUAT])
        turn = wrap_angle(self.HOLE_AXIS_YAW - float(np.arctan2(axis[1], axis[0])))
        hole, peg = state[self.HOLE], state[self.PEG]
        if "hole_reached" in wanted:
            if abs(turn) > 0.08:
                return self.atomic(yaw=float(np.clip(turn, -0.5, 0.5)))
            goal_y = hole[1] + self.WAIT_T
            return self.atomic(delta=(hole[0] - peg[0], goal_y - peg[1], hole[2] - peg[2]), yaw=turn)
        # In line in front of the hole: slide in, centring the peg on the axis.
        delta = (hole[0] - peg[0], -self.INSERT_STEP, hole[2] - peg[2])
        return self.atomic(delta=delta, yaw=float(np.clip(turn, -0.1, 0.1)))


#: Script of every task that has one, by env id (each task names its own in its TaskSpec).
POLICIES: dict[str, type[ScriptedPolicy]] = {
    env_id: globals()[task.scripted_policy] for env_id, task in TASKS.items() if task.scripted_policy
}


def make_policy(env: gymnasium.Env) -> Policy:
    """The scripted policy of a HyTL task env (wrapped or not).

    Raises:
        ValueError: for an env that is not a HyTL task with a scripted policy.
    """
    task = getattr(env.unwrapped, "task", None)
    if task is None or task.env_id not in POLICIES:
        raise ValueError(
            f"no scripted policy for {type(env.unwrapped).__name__}; scripted tasks: {sorted(POLICIES)}"
        )
    return POLICIES[task.env_id](env)


def run_episode(env: gymnasium.Env, seed: int, policy: Policy | None = None) -> dict[str, Any]:
    """One episode of ``policy`` (default: :func:`make_policy`) from ``reset(seed=seed)``.

    Returns:
        ``is_success``, ``return`` (sum of rewards), ``calls`` (primitive calls),
        ``low_level_steps``, ``primitives`` (the names, in order), and
        ``success_low_level_steps`` / ``success_calls``: the episode's low-level steps and calls
        when the formula first became true (``None`` without success).
    """
    policy = make_policy(env) if policy is None else policy
    obs, info = env.reset(seed=seed)
    total, names = 0.0, []
    success_steps = success_calls = None
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += float(reward)
        names.append(info["primitive"])
        if info["is_success"] and success_steps is None:
            success_steps, success_calls = int(info["episode_low_level_steps"]), len(names)
        if terminated or truncated:
            break
    return {
        "is_success": bool(info["is_success"]),
        "return": total,
        "calls": len(names),
        "low_level_steps": int(info["episode_low_level_steps"]),
        "primitives": names,
        "success_low_level_steps": success_steps,
        "success_calls": success_calls,
    }


def success_rate(env: gymnasium.Env, seeds: Iterable[int]) -> float:
    """Fraction of the seeded episodes in which the scripted policy satisfies the formula."""
    results = [run_episode(env, seed)["is_success"] for seed in seeds]
    return float(np.mean(results))
