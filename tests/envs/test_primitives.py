"""The primitive layer on its own: parameter maps, orientation, affordance, execution logic.

Execution runs against a kinematic fake arm (no robosuite), so these tests take milliseconds.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hytl_envs import primitives
from hytl_envs.primitives import (
    GRASP,
    PRIMITIVE_NAMES,
    PUSH,
    REACH,
    PrimitiveCommand,
    PrimitiveConfig,
    affordance,
    decode,
    encode,
    execute,
    nearest_symmetric_yaw,
    top_down_rotvec,
    wrap_angle,
    yaw_of_rotation,
)

CONFIG = PrimitiveConfig()


class FakeArm:
    """Moves a fraction of the way to each goal per step (position and yaw)."""

    def __init__(self, pos=(0.0, 0.0, 1.0), yaw=1.5, gain=0.6, yaw_gain=1.0):
        self.pos = np.array(pos, dtype=float)
        self.yaw = yaw
        self.gain = gain
        self.yaw_gain = yaw_gain
        self.goals: list[tuple[np.ndarray, float, float]] = []
        self.yaws_before: list[float] = []

    def eef_pos(self):
        return self.pos.copy()

    def eef_yaw(self):
        return self.yaw

    def step(self, goal_pos, goal_yaw, gripper):
        self.goals.append((np.array(goal_pos), goal_yaw, gripper))
        self.yaws_before.append(self.yaw)
        self.pos += self.gain * (goal_pos - self.pos)
        self.yaw += self.yaw_gain * (goal_yaw - self.yaw)


def test_order_and_sizes():
    assert PRIMITIVE_NAMES == ("atomic", "reach", "grasp", "push", "release")
    assert primitives.NUM_PRIMITIVES == 5 and primitives.PARAM_DIM == 8


@pytest.mark.parametrize("yaw", [-3.0, -1.2, 0.7, 1.6, 2.9, 4.0])
def test_top_down_rotvec_is_euler_pi_0_yaw(yaw):
    expected = Rotation.from_euler("xyz", [np.pi, 0.0, yaw]).as_matrix()
    matrix = Rotation.from_rotvec(top_down_rotvec(yaw)).as_matrix()
    np.testing.assert_allclose(matrix, expected, atol=1e-12)
    assert wrap_angle(yaw_of_rotation(matrix) - yaw) == pytest.approx(0.0, abs=1e-12)


def test_nearest_symmetric_yaw():
    assert nearest_symmetric_yaw(-1.5, 1.6, np.pi) == pytest.approx(-1.5 + np.pi)
    assert nearest_symmetric_yaw(0.1, 1.6, np.pi / 2) == pytest.approx(0.1 + np.pi / 2)
    assert nearest_symmetric_yaw(1.0, 1.1, np.pi) == pytest.approx(1.0)


def test_workspace_map_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        target = rng.uniform(CONFIG.workspace_low, (0.15, 0.30, 0.85))
        for index in (REACH, GRASP, PUSH):
            params = encode(index, CONFIG, target=target, yaw=0.3, delta=(0.1, -0.05, 0.0))
            command = decode(index, params.astype(np.float64), CONFIG)
            np.testing.assert_allclose(command.target, target, atol=1e-6)
    # corners of [-1, 1] are the workspace corners; grasp and push stop at z 0.85
    assert decode(REACH, np.ones(8), CONFIG).target[2] == pytest.approx(0.95)
    assert decode(GRASP, np.ones(8), CONFIG).target[2] == pytest.approx(0.85)
    np.testing.assert_allclose(decode(REACH, -np.ones(8), CONFIG).target, (-0.30, -0.30, 0.80))


def test_yaw_param_uses_gripper_symmetry():
    for yaw in np.linspace(-6.0, 6.0, 25):
        params = encode(GRASP, CONFIG, target=(0, 0, 0.82), yaw=yaw)
        decoded = decode(GRASP, params.astype(np.float64), CONFIG).yaw
        assert -3.09 - 1e-6 <= decoded <= -0.05 + 1e-6
        # equal modulo a half turn, except in the 0.1 rad gap the parameter range leaves
        assert abs(wrap_angle(2.0 * (decoded - yaw))) / 2.0 < 0.051


def test_atomic_and_push_scales():
    command = decode(0, np.array([1, -1, 0.5, -1, 1, 0, 0, 0], dtype=float), CONFIG)
    np.testing.assert_allclose(command.delta, (0.05, -0.05, 0.025))
    assert command.yaw_delta == pytest.approx(-0.5) and command.gripper == 1.0
    command = decode(PUSH, np.array([0, 0, 0, 0, 0, 1, -1, 1], dtype=float), CONFIG)
    np.testing.assert_allclose(command.delta, (0.25, -0.25, 0.05))
    params = encode(0, CONFIG, delta=(0.5, 0, 0), gripper=-1)  # beyond 5 cm: clipped
    np.testing.assert_array_equal(params, [1, 0, 0, 0, -1, 0, 0, 0])


def test_affordance():
    keypoints = {"grasp": [np.array([0.0, 0.0, 0.82])], "reach": [], "push": [np.zeros(3)]}
    inside = PrimitiveCommand("grasp", target=np.array([0.02, -0.02, 0.84]))
    assert affordance(inside, keypoints, CONFIG) == 1.0
    outside = PrimitiveCommand("grasp", target=np.array([0.10, 0.0, 0.82]))
    assert affordance(outside, keypoints, CONFIG) == pytest.approx(1 - np.tanh(10 * 0.07))
    assert affordance(PrimitiveCommand("reach", target=np.zeros(3)), keypoints, CONFIG) == 0.0
    push = PrimitiveCommand("push", target=np.array([0.1, -0.1, 0.03]))
    assert affordance(push, keypoints, CONFIG) == 1.0  # push box (0.12, 0.12, 0.04)
    assert affordance(PrimitiveCommand("atomic"), {}, CONFIG) == 1.0
    assert affordance(PrimitiveCommand("release"), {}, CONFIG) == 1.0
    nearest = {"grasp": [np.array([1.0, 1.0, 1.0]), np.array([0.13, 0.0, 0.82])]}
    assert affordance(outside, nearest, CONFIG) == pytest.approx(1 - np.tanh(10 * 0.0))


def test_reach_rises_moves_over_then_descends():
    arm = FakeArm(pos=(0.0, 0.0, 0.85))
    target = np.array([-0.2, 0.2, 0.82])
    result = execute(PrimitiveCommand("reach", target=target), arm, CONFIG, max_steps=15)
    assert result.reached and np.linalg.norm(arm.pos - target) < 0.02
    assert result.low_level_steps == len(arm.goals) <= 15
    first_goal = arm.goals[0][0]
    np.testing.assert_allclose(first_goal, (0.0, 0.0, 0.95))  # rise first
    assert any(np.allclose(goal, (-0.2, 0.2, 0.95)) for goal, *_ in arm.goals)  # move over
    assert all(gripper == 0.0 for *_, gripper in arm.goals)  # gripper held
    assert all(yaw == 1.5 for _, yaw, _ in arm.goals)  # current yaw kept


def test_primitive_takes_at_least_one_step_and_respects_budget():
    arm = FakeArm(pos=(0.0, 0.0, 0.9))
    result = execute(PrimitiveCommand("reach", target=np.array([0.0, 0.0, 0.9])), arm, CONFIG, 15)
    assert result == (1, True)
    slow = FakeArm(pos=(0.0, 0.0, 0.9), gain=0.05)
    result = execute(PrimitiveCommand("reach", target=np.array([0.1, 0.2, 0.82])), slow, CONFIG, 7)
    assert result == (7, False)


def test_goals_are_clipped():
    arm = FakeArm(pos=(0.14, 0.29, 1.14))
    execute(PrimitiveCommand("atomic", delta=np.array([0.05, 0.05, 0.05])), arm, CONFIG, 1)
    np.testing.assert_allclose(arm.goals[0][0], (0.15, 0.30, 1.15))


def test_grasp_turns_before_descending_then_closes():
    arm = FakeArm(pos=(0.0, 0.0, 1.0), yaw=0.5, yaw_gain=0.2)
    target = np.array([-0.1, 0.1, 0.82])
    result = execute(PrimitiveCommand("grasp", target=target, yaw=-1.6), arm, CONFIG, 25)
    assert result.reached
    grippers = [gripper for *_, gripper in arm.goals]
    close = CONFIG.grasp_close_steps
    assert grippers[-close:] == [1.0] * close and set(grippers[:-close]) == {-1.0}
    # the yaw used is the half-turn equivalent of -1.6 nearest the current 0.5
    np.testing.assert_allclose([yaw for _, yaw, _ in arm.goals], -1.6 + np.pi)
    assert all(np.allclose(goal, target) for goal, *_ in arm.goals[-close:])
    # no descent below the lift height until the yaw is within 0.2 rad of its target
    for (goal, yaw, _), before in zip(arm.goals, arm.yaws_before, strict=True):
        if goal[2] < CONFIG.lift_height - 0.02:
            assert abs(before - yaw) < CONFIG.yaw_threshold
    assert abs(arm.yaws_before[0] - arm.goals[0][1]) > CONFIG.yaw_threshold


def test_grasp_that_cannot_arrive_does_not_close():
    arm = FakeArm(gain=0.01)
    result = execute(PrimitiveCommand("grasp", target=np.array([0.1, 0.1, 0.82]), yaw=1.5), arm, CONFIG, 25)
    assert not result.reached
    assert result.low_level_steps == 25 - CONFIG.grasp_close_steps
    assert all(gripper == -1.0 for *_, gripper in arm.goals)


def test_push_goes_to_start_then_straight_to_end():
    arm = FakeArm(pos=(0.0, 0.0, 1.0))
    start = np.array([-0.1, 0.0, 0.82])
    command = PrimitiveCommand("push", target=start, yaw=1.5, delta=np.array([0.2, 0.0, 0.0]))
    result = execute(command, arm, CONFIG, 20)
    assert result.reached
    np.testing.assert_allclose(arm.pos, start + np.array([0.2, 0.0, 0.0]), atol=0.02)
    assert all(gripper == 1.0 for *_, gripper in arm.goals)
    assert np.allclose(arm.goals[-1][0], start + np.array([0.2, 0.0, 0.0]))


def test_release_holds_and_opens():
    arm = FakeArm(pos=(0.0, 0.1, 0.9))
    result = execute(PrimitiveCommand("release"), arm, CONFIG, 10)
    assert result == (CONFIG.release_steps, True)
    assert all(np.allclose(goal, (0.0, 0.1, 0.9)) and gripper == -1.0 for goal, _, gripper in arm.goals)
    assert execute(PrimitiveCommand("release"), FakeArm(), CONFIG, 3) == (3, False)


def test_on_step_is_called_after_every_low_level_step():
    arm = FakeArm()
    calls: list[tuple[int, int]] = []
    result = execute(
        PrimitiveCommand("release"),
        arm,
        CONFIG,
        10,
        on_step=lambda steps: calls.append((steps, len(arm.goals))),
    )
    assert calls == [(step, step) for step in range(1, result.low_level_steps + 1)]
    grasp = PrimitiveCommand("grasp", target=np.array([0.1, 0.1, 0.82]), yaw=1.5)
    calls.clear()
    grasping = FakeArm()
    result = execute(
        grasp, grasping, CONFIG, 25, on_step=lambda steps: calls.append((steps, len(grasping.goals)))
    )
    assert calls == [(step, step) for step in range(1, result.low_level_steps + 1)]


def test_config_replace():
    nut = CONFIG.replace(affordance_thresholds={**CONFIG.affordance_thresholds, "grasp": (0.06,) * 3})
    assert nut.affordance_thresholds["grasp"] == (0.06,) * 3
    assert CONFIG.affordance_thresholds["grasp"] == (0.03,) * 3


def test_atomic_gripper_is_maples_binary_command() -> None:
    config = PrimitiveConfig()
    commands = {}
    for value in (-1.0, -0.3, -0.09, 0.0, 0.05, 0.099, 0.1, 0.7):
        params = np.zeros(primitives.PARAM_DIM)
        params[4] = value
        commands[value] = primitives.decode(primitives.ATOMIC, params, config).gripper
    # |g| < 0.1 holds (a near-zero value must not open a held object), else its sign.
    assert commands == {
        -1.0: -1.0,
        -0.3: -1.0,
        -0.09: 0.0,
        0.0: 0.0,
        0.05: 0.0,
        0.099: 0.0,
        0.1: 1.0,
        0.7: 1.0,
    }
