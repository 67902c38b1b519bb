"""The robosuite task models: MAPLE's settings, and each task's geometry, labels and rewards.

Every number asserted here is MAPLE's (each task env's docstring lists them). States are hand-set by writing
object joints (``set_joint_qpos`` + ``forward``); grasps are real: with gravity off, the arm is
driven by robosuite's default (delta OSC) controller, the object is put between the open
fingers and the gripper closes on it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np
import pytest

from hytl_envs.ltl import parse
from hytl_envs.tasks import TASKS
from hytl_envs.tasks.cleanup import HyTLCleanupTask
from hytl_envs.tasks.common import PANDA_INIT_QPOS
from hytl_envs.tasks.lift import HyTLLiftTask
from hytl_envs.tasks.nut_assembly import HyTLNutAssemblyTask
from hytl_envs.tasks.peg_insertion import HyTLPegInsertionTask
from hytl_envs.tasks.stack import HyTLStackTask

MODELS = {
    # name: (model, size of its object observation, its task)
    "lift": (HyTLLiftTask, 10, TASKS["HyTL-Lift-v0"]),
    "stack": (HyTLStackTask, 23, TASKS["HyTL-Stack-v0"]),
    "nut": (HyTLNutAssemblyTask, 14, TASKS["HyTL-NutAssembly-v0"]),
    "cleanup": (HyTLCleanupTask, 14, TASKS["HyTL-Cleanup-v0"]),
    "peg": (HyTLPegInsertionTask, 16, TASKS["HyTL-PegInsertion-v0"]),
}
SEEDS = (0, 1, 2, 3, 4)


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@pytest.fixture(scope="module")
def envs() -> Iterator[dict[str, object]]:
    built = {name: cls() for name, (cls, _, _) in MODELS.items()}
    yield built
    for env in built.values():
        env.close()


def fresh(env, seed: int = 0):
    env.reseed(seed)
    env.reset()
    return env


def set_pose(env, joint: str, pos, quat=(1.0, 0.0, 0.0, 0.0)) -> None:
    env.sim.data.set_joint_qpos(joint, np.concatenate([np.asarray(pos, float), np.asarray(quat, float)]))
    env.sim.forward()


def object_pos(env, obj) -> np.ndarray:
    return env.sim.data.body_xpos[env.sim.model.body_name2id(obj.root_body)].copy()


@contextlib.contextmanager
def zero_gravity(env) -> Iterator[None]:
    gravity = env.sim.model.opt.gravity.copy()
    env.sim.model.opt.gravity[:] = 0.0
    try:
        yield
    finally:
        env.sim.model.opt.gravity[:] = gravity


def move_grip_site(env, target, steps: int = 40) -> None:
    """Drive the grip site to ``target`` with robosuite's default delta OSC (gripper open)."""
    for _ in range(steps):
        error = np.asarray(target) - env._grip_site_pos()
        if np.linalg.norm(error) < 0.003:
            break
        env.step(np.concatenate([np.clip(error / 0.05, -1.0, 1.0), np.zeros(3), [-1.0]]))
    assert np.linalg.norm(np.asarray(target) - env._grip_site_pos()) < 0.01


def close_gripper(env, steps: int = 8) -> None:
    for _ in range(steps):
        env.step(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))


def grasp_between_the_fingers(env, obj) -> np.ndarray:
    """Put ``obj`` at the grip site, between the open fingers, and close them; its position then."""
    set_pose(env, obj.joints[0], env._grip_site_pos())
    close_gripper(env)
    return object_pos(env, obj)


def rotate_wrist(env, angle: float) -> None:
    """Turn the last Panda joint (about the vertical flange axis: the grip site stays put)."""
    robot = env.robots[0]
    env.sim.data.qpos[robot._ref_joint_pos_indexes[-1]] += angle
    env.sim.forward()


# ---------------------------------------------------------------------- every model


@pytest.mark.parametrize("name", list(MODELS))
def test_common_settings(envs, name) -> None:
    env = fresh(envs[name])
    table = env.sim.model.body_name2id("table")
    table_top = env.sim.data.site_xpos[env.sim.model.site_name2id("table_top")]
    np.testing.assert_allclose(table_top, [-0.075, 0.0, 0.80], atol=1e-9)
    np.testing.assert_allclose(env.sim.data.body_xpos[table], [-0.075, 0.0, 0.775], atol=1e-9)
    collision = env.sim.model.geom_name2id("table_collision")
    np.testing.assert_allclose(env.sim.model.geom_friction[collision], [1.0, 5e-3, 1e-4])
    np.testing.assert_allclose(env.sim.model.geom_size[collision], [0.4, 0.4, 0.025])
    robot = env.robots[0]
    np.testing.assert_allclose(robot.init_qpos, PANDA_INIT_QPOS)
    joints = env.sim.data.qpos[robot._ref_joint_pos_indexes]
    assert 0 < np.max(np.abs(joints - PANDA_INIT_QPOS)) < 0.1  # small Gaussian noise
    assert robot.initialization_noise == {"magnitude": 0.02, "type": "gaussian"}
    base = env.sim.data.body_xpos[env.sim.model.body_name2id(robot.robot_model.root_body)]
    assert base[0] == pytest.approx(-0.56)
    assert (env.control_freq, env.reward_scale, env.reward_shaping) == (10, 5.0, True)
    assert not env.hard_reset and not env.has_offscreen_renderer and not env.use_camera_obs
    assert env.horizon >= 10**6


@pytest.mark.parametrize("name", list(MODELS))
def test_interface(envs, name) -> None:
    env = fresh(envs[name])
    obs = env.object_observation()
    assert obs.shape == (MODELS[name][1],) and obs.dtype == np.float32 and np.all(np.isfinite(obs))
    keypoints = env.keypoints()
    assert set(keypoints) == {"reach", "grasp", "push"}
    for points in keypoints.values():
        assert all(point.shape == (3,) for point in points)
    task = MODELS[name][2]
    assert parse(task.default_ltl).propositions == set(task.propositions)
    assert env.labels() <= set(task.propositions)
    assert isinstance(env._check_success(), (bool, np.bool_)) and not env._check_success()
    assert 0.0 <= env.reward() < 5.0


@pytest.mark.parametrize("name", list(MODELS))
def test_reseeding_is_deterministic(envs, name) -> None:
    env = envs[name]
    runs = []
    for seed in (7, 7, 8):
        fresh(env, seed)
        runs.append(np.concatenate([env.sim.data.qpos.copy(), env.object_observation()]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])
    samplers = env.placement_samplers()
    assert samplers and all(sampler.rng is env.rng for sampler in samplers)


def test_task_primitive_settings_change_only_their_own_fields() -> None:
    from hytl_envs.primitives import PrimitiveConfig

    default = PrimitiveConfig()
    nut = TASKS["HyTL-NutAssembly-v0"].primitive_config
    assert nut == default.replace(
        affordance_thresholds={**default.affordance_thresholds, "grasp": (0.06,) * 3}
    )
    peg = TASKS["HyTL-PegInsertion-v0"].primitive_config
    assert peg == default.replace(goal_high=(*default.goal_high[:2], 1.00))
    assert TASKS["HyTL-PegInsertion-v0"].discrete_entropy_factor == 0.375
    for env_id in ("HyTL-Lift-v0", "HyTL-Stack-v0", "HyTL-Cleanup-v0"):
        assert TASKS[env_id].primitive_config == default
        assert TASKS[env_id].discrete_entropy_factor is None


# ---------------------------------------------------------------------- Stack


def test_stack_placements(envs) -> None:
    env = envs["stack"]
    for seed in SEEDS:
        fresh(env, seed)
        for cube, half in ((env.cubeA, 0.02), (env.cubeB, 0.025)):
            pos = object_pos(env, cube)
            assert -0.155 <= pos[0] <= 0.005 and -0.08 <= pos[1] <= 0.08
            assert pos[2] == pytest.approx(0.80 + half + 0.01)


def test_stack_released_on_b_is_stacked(envs) -> None:
    stack = fresh(envs["stack"])
    b = object_pos(stack, stack.cubeB)
    set_pose(stack, stack.cubeA.joints[0], b + np.array([0.0, 0.0, 0.045 - 0.001]))  # 1 mm into B: touching
    assert stack.labels() == {"cube_stacked"}
    assert stack._check_success()
    assert stack.staged_rewards().stack == 4.5
    assert stack.reward() == pytest.approx(7.5)


def test_stack_lifted_away_from_b(envs) -> None:
    stack = fresh(envs["stack"])
    b = object_pos(stack, stack.cubeB)
    set_pose(stack, stack.cubeA.joints[0], b + np.array([0.1, 0.0, 0.1]))
    stages = stack.staged_rewards()
    assert stages.stack == 0.0 and stack.labels() == set()
    assert stages.lift == pytest.approx(1.0 + 0.5 * (1 - np.tanh(0.1)))
    assert stack.reward() == pytest.approx(max(stages) * 5 / 3)


def test_stack_grasped_on_b_pays_2_5_but_is_not_stacked(envs) -> None:
    stack = fresh(envs["stack"])
    with zero_gravity(stack):
        a = grasp_between_the_fingers(stack, stack.cubeA)
        assert stack.labels() == {"cube_grasped"}
        d = np.linalg.norm(stack._grip_site_pos() - a)
        assert stack.staged_rewards().reach == pytest.approx(0.25 * (1 - np.tanh(10 * d)) + 0.25)
        set_pose(stack, stack.cubeB.joints[0], a - [0.0, 0.0, 0.045 - 0.001])
        assert stack.labels() == {"cube_grasped"}
        assert stack.staged_rewards().stack == 2.5 and not stack._check_success()


# ---------------------------------------------------------------------- Nut Assembly


def test_nut_arena_has_maples_pegs(envs) -> None:
    nut = fresh(envs["nut"])
    model, data = nut.sim.model, nut.sim.data
    for body, pos, size in (
        ("peg1", (0.05, 0.1, 0.85), (0.016, 0.016, 0.05)),
        ("peg2", (0.05, -0.1, 0.85), (0.02, 0.05, 0.0)),
    ):
        body_id = model.body_name2id(body)
        np.testing.assert_allclose(data.body_xpos[body_id], pos)
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body_id]
        assert len(geoms) == 2
        for geom in geoms:
            np.testing.assert_allclose(model.geom_size[geom], size)
    assert len(nut.nuts) == 1 and nut.nut.name == "RoundNut"
    assert data.body_xpos[model.body_name2id("table")][2] + 0.15 == pytest.approx(0.925)


def test_nut_placements(envs) -> None:
    env = envs["nut"]
    yaws = []
    for seed in SEEDS:
        fresh(env, seed)
        pos = object_pos(env, env.nut)
        assert -0.19 <= pos[0] <= -0.185 and -0.225 <= pos[1] <= -0.11
        quat = env.sim.data.body_xquat[env.nut_body_id]
        yaws.append(2 * np.arctan2(quat[3], quat[0]))
    assert np.ptp(np.mod(yaws, 2 * np.pi)) > 0.5  # random yaw


def test_nut_released_on_round_peg(envs) -> None:
    nut = fresh(envs["nut"])
    set_pose(nut, nut.nut.joints[0], (0.05, -0.1, 0.82))
    assert nut.labels() == {"nut_on_peg"}
    assert nut.staged_rewards() == (0.0, 0.0, 0.0, 0.0)
    assert nut.reward() == pytest.approx(5.0)
    set_pose(nut, nut.nut.joints[0], (0.05, -0.1, 0.86))  # above z 0.85: not on the peg
    assert "nut_on_peg" not in nut.labels()
    set_pose(nut, nut.nut.joints[0], (0.05, 0.1, 0.82))  # the square peg is the wrong one
    assert "nut_on_peg" not in nut.labels()


def test_nut_on_peg_requires_release(envs) -> None:
    nut = fresh(envs["nut"])
    with zero_gravity(nut):
        move_grip_site(nut, (0.05, -0.1, 0.95))
        move_grip_site(nut, (0.05, -0.1, 0.88))  # open fingers straddling the round peg's top
        set_pose(nut, nut.nut.joints[0], (0.05, -0.1, 0.845))
        assert np.linalg.norm(nut._grip_site_pos() - object_pos(nut, nut.nut)) < 0.042
        assert "nut_on_peg" not in nut.labels() and not nut._check_success()


def test_nut_reached_and_grasped(envs) -> None:
    nut = fresh(envs["nut"])
    eef = nut._grip_site_pos()
    set_pose(nut, nut.nut.joints[0], eef - [0.06 + 0.025, 0.0, 0.0])  # handle 2.5 cm from the grip site
    assert nut.labels() == {"nut_reached"}
    set_pose(nut, nut.nut.joints[0], eef - [0.06 + 0.035, 0.0, 0.0])
    assert nut.labels() == set()
    with zero_gravity(nut):
        set_pose(nut, nut.nut.joints[0], eef - [0.06, 0.0, 0.0])  # handle between the fingers
        close_gripper(nut)
        assert nut.labels() == {"nut_reached", "nut_grasped"}
        stages = nut.staged_rewards()
        z = object_pos(nut, nut.nut)[2]
        lift = 0.35 + 0.15 * (1 - np.tanh(15 * max(0.925 - z, 0.0)))
        xy = np.linalg.norm(object_pos(nut, nut.nut)[:2] - [0.05, -0.1])
        assert stages.grasp == 0.35 and stages.lift == pytest.approx(lift)
        assert stages.hover == pytest.approx(lift + 0.2 * (1 - np.tanh(10 * xy)))
        assert nut.reward() == pytest.approx(5 * stages.hover)
    np.testing.assert_allclose(nut.keypoints()["reach"][0], [0.05, -0.1, 0.95])


# ---------------------------------------------------------------------- Cleanup


def test_cleanup_arena_geometry(envs) -> None:
    cleanup = fresh(envs["cleanup"])
    model, data = cleanup.sim.model, cleanup.sim.data
    np.testing.assert_allclose(data.body_xpos[cleanup.bin_body_id], [-0.25, -0.175, 0.775])
    expected = {
        "bin_base": ((0.1, 0.15, 0.02), (-0.25, -0.175, 0.795)),
        "bin_wall_neg_y": ((0.11, 0.01, 0.05), (-0.25, -0.325, 0.825)),
        "bin_wall_pos_y": ((0.11, 0.01, 0.05), (-0.25, -0.025, 0.825)),
        "bin_wall_neg_x": ((0.01, 0.15, 0.05), (-0.35, -0.175, 0.825)),
        "bin_wall_pos_x": ((0.01, 0.15, 0.05), (-0.15, -0.175, 0.825)),
    }
    for name, (size, pos) in expected.items():
        geom = model.geom_name2id(name)
        np.testing.assert_allclose(model.geom_size[geom], size)
        np.testing.assert_allclose(data.geom_xpos[geom], pos, atol=1e-12)
        np.testing.assert_allclose(model.geom_friction[geom], [1.0, 0.005, 0.0001])
        assert model.geom_contype[geom] == 1
    # Interior between the walls' inner faces: 0.18 x 0.28 m; base top at z 0.815, walls to 0.875.
    inner = {
        name: data.geom_xpos[model.geom_name2id(f"bin_wall_{name}")]
        for name in ("neg_x", "pos_x", "neg_y", "pos_y")
    }
    assert (inner["pos_x"][0] - 0.01) - (inner["neg_x"][0] + 0.01) == pytest.approx(0.18)
    assert (inner["pos_y"][1] - 0.01) - (inner["neg_y"][1] + 0.01) == pytest.approx(0.28)
    base = model.geom_name2id("bin_base")
    assert data.geom_xpos[base][2] + model.geom_size[base][2] == pytest.approx(0.815)
    assert inner["pos_x"][2] + 0.05 == pytest.approx(0.875)
    patch = model.geom_name2id("storage_patch_vis")
    np.testing.assert_allclose(model.geom_size[patch], [0.2, 0.4, 0.026])
    np.testing.assert_allclose(data.geom_xpos[patch], [-0.275, 0.0, 0.775])
    assert model.geom_contype[patch] == 0 and model.geom_conaffinity[patch] == 0
    target = model.geom_name2id("storage_push_target_vis")
    np.testing.assert_allclose(data.geom_xpos[target][:2], [-0.225, 0.15])
    assert not cleanup.check_contact(cleanup.bin, "table_collision")  # fixed together: no contact


def test_cleanup_objects_and_placements(envs) -> None:
    env = envs["cleanup"]
    np.testing.assert_allclose(env.spam.size, [0.03, 0.0165, 0.02475])
    np.testing.assert_allclose(env.jello.size, [0.042, 0.051, 0.015])
    for obj in (env.spam, env.jello):
        body = env.sim.model.body_name2id(obj.root_body)
        volume = 8 * np.prod(obj.size)
        assert env.sim.model.body_mass[body] == pytest.approx(1000 * volume)
    for seed in SEEDS:
        fresh(env, seed)
        spam, jello = object_pos(env, env.spam), object_pos(env, env.jello)
        for pos in (spam, jello):
            assert -0.075 <= pos[0] <= 0.085 and -0.16 <= pos[1] <= 0.16
        assert np.linalg.norm(spam[:2] - jello[:2]) > env.spam.horizontal_radius + env.jello.horizontal_radius


def test_cleanup_spam_in_bin(envs) -> None:
    cleanup = fresh(envs["cleanup"])
    set_pose(cleanup, cleanup.spam.joints[0], (-0.25 + 0.05, -0.175 - 0.1, 0.815 + 0.02475))
    assert cleanup.labels() == {"spam_in_bin"}
    stages = cleanup.staged_rewards()
    assert stages.pnp == 1.0
    assert cleanup.reward() == pytest.approx(5 * (1.0 + stages.push))
    set_pose(cleanup, cleanup.spam.joints[0], (-0.25, -0.175, 0.86))  # over the bin, too high
    assert "spam_in_bin" not in cleanup.labels()
    # Not grasped: no lift or hover term, however close to the bin (MAPLE's).
    stages = cleanup.staged_rewards()
    assert stages.lift == stages.hover == 0.0 and stages.pnp == pytest.approx(stages.reach)
    set_pose(cleanup, cleanup.spam.joints[0], (-0.25 + 0.105, -0.175, 0.84))  # beyond the wall
    assert "spam_in_bin" not in cleanup.labels()


def test_cleanup_jello_pushed(envs) -> None:
    cleanup = fresh(envs["cleanup"])
    set_pose(cleanup, cleanup.jello.joints[0], (-0.225, 0.15, 0.816))
    assert cleanup.labels() == {"jello_pushed"}
    assert cleanup.staged_rewards().push == pytest.approx(1.0)
    set_pose(cleanup, cleanup.jello.joints[0], (-0.225 + 0.11, 0.15, 0.816))
    assert cleanup.labels() == set()
    assert cleanup.staged_rewards().push == pytest.approx(1 - np.tanh(5 * 0.11))
    set_pose(cleanup, cleanup.jello.joints[0], (-0.225 + 0.09, 0.15, 0.816))
    set_pose(cleanup, cleanup.spam.joints[0], (-0.25, -0.175, 0.84))
    assert cleanup.labels() == {"jello_pushed", "spam_in_bin"} and cleanup._check_success()
    assert cleanup.reward() == pytest.approx(5 * (2 - np.tanh(5 * 0.09)))


def test_cleanup_spam_grasped_stages(envs) -> None:
    cleanup = fresh(envs["cleanup"])
    with zero_gravity(cleanup):
        spam = grasp_between_the_fingers(cleanup, cleanup.spam)
        stages = cleanup.staged_rewards()
        lift = 0.35 + 0.15 * (1 - np.tanh(15 * max(0.925 - spam[2], 0.0)))
        hover = lift + 0.2 * (1 - np.tanh(10 * np.linalg.norm(spam[:2] - [-0.25, -0.175])))
        assert stages.grasp == 0.35 and stages.lift == pytest.approx(lift)
        assert stages.pnp == pytest.approx(hover)
    keypoints = cleanup.keypoints()
    np.testing.assert_allclose(keypoints["reach"][0], [-0.25, -0.175, 0.925])


# ---------------------------------------------------------------------- Peg Insertion

HOLE = np.array([-0.075, -0.30, 0.90])
ALONG_HOLE = yaw_quat(-np.pi / 2)  # the peg's +x along world -y, the hole axis


def test_peg_block_geometry(envs) -> None:
    peg = fresh(envs["peg"])
    model, data = peg.sim.model, peg.sim.data
    np.testing.assert_allclose(data.body_xpos[peg.block_body_id], HOLE)
    np.testing.assert_allclose(peg._hole_axis(), [0.0, -1.0, 0.0], atol=1e-12)
    lows, highs = [], []
    for name in ("block_side_neg_y", "block_side_pos_y", "block_bottom", "block_top"):
        geom = model.geom_name2id(name)
        rotation = data.geom_xmat[geom].reshape(3, 3)
        half = np.abs(rotation) @ model.geom_size[geom]
        lows.append(data.geom_xpos[geom] - half)
        highs.append(data.geom_xpos[geom] + half)
        np.testing.assert_allclose(model.geom_friction[geom], [1.0, 0.005, 0.0001])
    np.testing.assert_allclose(np.min(lows, axis=0), [-0.275, -0.38, 0.80], atol=1e-12)
    np.testing.assert_allclose(np.max(highs, axis=0), [0.125, -0.22, 1.00], atol=1e-12)
    # The hole: 6 x 6 cm around (x -0.075, z 0.90), through the whole block along y.
    lows, highs = np.array(lows), np.array(highs)
    assert np.max(highs[:, 0][highs[:, 0] < -0.075]) == pytest.approx(-0.105)
    assert np.min(lows[:, 0][lows[:, 0] > -0.1]) == pytest.approx(-0.045)
    assert np.max(highs[:, 2][highs[:, 2] < 0.9]) == pytest.approx(0.87)
    assert np.min(lows[:, 2][lows[:, 2] > 0.85]) == pytest.approx(0.93)


def test_peg_object(envs) -> None:
    peg = fresh(envs["peg"])
    model = peg.sim.model
    for name, size, pos in (
        ("peg_shaft", (0.075, 0.02, 0.02), (0, 0, 0)),
        ("peg_handle", (0.025, 0.02, 0.02), (-0.1, 0, 0)),
    ):
        geom = model.geom_name2id(name)
        np.testing.assert_allclose(model.geom_size[geom], size)
        np.testing.assert_allclose(model.geom_pos[geom], pos)
        np.testing.assert_allclose(model.geom_friction[geom], [0.95, 0.3, 0.2])
        assert model.geom_condim[geom] == 4
    assert model.body_mass[peg.peg_body_id] == pytest.approx(100 * 0.20 * 0.04 * 0.04)


def test_peg_placements(envs) -> None:
    env = envs["peg"]
    for seed in SEEDS:
        fresh(env, seed)
        pos = object_pos(env, env.peg)
        assert -0.155 <= pos[0] <= 0.005 and -0.08 <= pos[1] <= 0.08
        quat = env.sim.data.body_xquat[env.peg_body_id]
        yaw = np.rad2deg(2 * np.arctan2(quat[3], quat[0]))
        assert -157.5 <= yaw <= -22.5


@pytest.mark.parametrize("offset", [0.0, 0.009])
def test_peg_fits_the_hole_along_its_axis(envs, offset) -> None:
    peg = fresh(envs["peg"])
    for t in (-0.05, 0.0, 0.05):  # t = (c - p)·n: p = c - t n = c + (0, t, 0)
        set_pose(peg, peg.peg.joints[0], HOLE + np.array([offset, t, -offset]), ALONG_HOLE)
        assert not peg.check_contact(peg.peg, peg.block)
        alignment = peg.alignment()
        assert alignment.t == pytest.approx(t) and alignment.cos == pytest.approx(1.0)
        assert peg.labels() == {"peg_inserted"} and peg._check_success()
        assert peg.reward() == pytest.approx(5.0)


def test_peg_clearance_is_one_centimetre(envs) -> None:
    peg = fresh(envs["peg"])
    set_pose(peg, peg.peg.joints[0], HOLE + np.array([0.011, 0.0, 0.0]), ALONG_HOLE)
    assert peg.check_contact(peg.peg, peg.block)
    set_pose(peg, peg.peg.joints[0], HOLE + np.array([0.0, 0.0, 0.011]), ALONG_HOLE)
    assert peg.check_contact(peg.peg, peg.block)


def test_peg_in_front_of_the_hole_needs_the_grasp(envs) -> None:
    peg = fresh(envs["peg"])
    set_pose(peg, peg.peg.joints[0], HOLE + np.array([0.0, 0.2, 0.0]), ALONG_HOLE)  # 20 cm before the hole
    alignment = peg.alignment()
    assert alignment.t == pytest.approx(0.2) and alignment.d == pytest.approx(0.0, abs=1e-12)
    assert peg.labels() == set()
    assert peg.staged_rewards().align == 0.0


def test_peg_held_in_line_before_the_hole(envs) -> None:
    peg = fresh(envs["peg"])
    with zero_gravity(peg):
        move_grip_site(peg, HOLE + np.array([0.0, 0.3, 0.0]))  # the reach keypoint
        rotate_wrist(peg, np.pi / 2)  # fingers now close along x, across the peg
        handle = peg._grip_site_pos()
        set_pose(peg, peg.peg.joints[0], handle + np.array([0.0, -0.10, 0.0]), ALONG_HOLE)
        close_gripper(peg)
        assert peg.labels() == {"peg_grasped", "hole_reached"}
        a = peg.alignment()
        assert 0.15 < a.t < 0.25 and a.d < 0.02 and a.cos > 0.99
        cos_rew = 1 - np.tanh(3 * (1 - (a.cos + 1) / 2))
        axis_rew = 1 - np.tanh(15 * a.d)
        t_rew = (1 - np.tanh(7.5 * abs(a.t))) * cos_rew * axis_rew
        align = 0.15 + 0.70 * (cos_rew + axis_rew * cos_rew + 5 * t_rew) / 7
        stages = peg.staged_rewards()
        assert stages.grasp == 0.15 and stages.align == pytest.approx(align)
        assert peg.reward() == pytest.approx(5 * align)
    np.testing.assert_allclose(peg.keypoints()["reach"][0], [-0.075, 0.0, 0.90], atol=1e-12)


# ---------------------------------------------------------------------- physics: goal states settle


def hold_still(env, steps: int = 10) -> None:
    for _ in range(steps):
        env.step(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0]))


def test_dropped_goal_states_stay_goal_states(envs) -> None:
    cleanup = fresh(envs["cleanup"])
    set_pose(cleanup, cleanup.spam.joints[0], (-0.25, -0.175, 0.86))  # dropped into the bin
    hold_still(cleanup)
    assert object_pos(cleanup, cleanup.spam)[2] == pytest.approx(0.815 + 0.02475, abs=2e-3)
    assert "spam_in_bin" in cleanup.labels()

    nut = fresh(envs["nut"])
    set_pose(nut, nut.nut.joints[0], (0.05, -0.1, 0.88))  # dropped over the round peg
    hold_still(nut)
    assert object_pos(nut, nut.nut)[2] == pytest.approx(0.81, abs=2e-3)  # ring on the table
    assert nut.labels() == {"nut_on_peg"}

    peg = fresh(envs["peg"])
    set_pose(peg, peg.peg.joints[0], HOLE, ALONG_HOLE)  # falls 1 cm onto the hole's floor
    hold_still(peg)
    assert object_pos(peg, peg.peg)[2] == pytest.approx(0.87 + 0.02, abs=2e-3)
    assert peg.labels() == {"peg_inserted"}
