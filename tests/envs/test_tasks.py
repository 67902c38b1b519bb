"""The four paper tasks as HyTL envs: registration, interface, labels through the env.

The contract every registered id keeps (check_env, determinism, truncation, custom ltl) is in
``test_env_contract.py``; the robosuite models' geometry, rewards and labels in
``test_task_models.py``. Here: what the env layer adds on top of the models.
"""

from __future__ import annotations

import importlib
import re

import gymnasium
import numpy as np
import pytest

import hytl_envs  # noqa: F401
from hytl_envs.ltl import TRUE, parse
from hytl_envs.registration import ENV_IDS
from hytl_envs.scripted import wanted_propositions

TASKS = {
    # id: (propositions, default formula, state dimension)
    "HyTL-Stack-v0": (("cube_grasped", "cube_stacked"), "F(cube_grasped & F cube_stacked)", 34),
    "HyTL-NutAssembly-v0": (
        ("nut_reached", "nut_grasped", "nut_on_peg"),
        "F(nut_reached & F(nut_grasped & F nut_on_peg))",
        25,
    ),
    "HyTL-Cleanup-v0": (("jello_pushed", "spam_in_bin"), "F jello_pushed & F spam_in_bin", 25),
    "HyTL-PegInsertion-v0": (
        ("peg_grasped", "hole_reached", "peg_inserted"),
        "F(peg_grasped & F(hole_reached & F peg_inserted))",
        27,
    ),
}
DOC_SECTIONS = (
    "## Description",
    "## Action Space",
    "## Observation Space",
    "## Rewards",
    "## Starting State",
    "## Episode End",
    "## Info",
    "## Arguments",
    "## Task specification",
    "## Differences from MAPLE",
    "## Version History",
)


@pytest.fixture(scope="module")
def envs():
    built = {env_id: gymnasium.make(env_id, seed=0).unwrapped for env_id in TASKS}
    yield built
    for env in built.values():
        env.close()


def entry_point_class(env_id):
    module, name = ENV_IDS[env_id].split(":")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize("env_id", sorted(TASKS))
def test_registered_with_a_gymnasium_docstring(env_id):
    cls = entry_point_class(env_id)
    assert gymnasium.spec(env_id).entry_point == ENV_IDS[env_id]
    positions = [cls.__doc__.index(section) for section in DOC_SECTIONS]
    assert positions == sorted(positions)  # every section, in the template's order


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_the_docstring_declares_the_state_size_of_the_env(env_id):
    # The docs' task pages list the state entries from the docstring, checked to add up to this.
    declared = re.search(r"state=Box\((\d+),\)", " ".join(entry_point_class(env_id).__doc__.split()))
    env = gymnasium.make(env_id).unwrapped
    try:
        assert declared is not None and env.observation_space["state"].shape == (int(declared.group(1)),)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", sorted(TASKS))
def test_interface_matches_the_spec(envs, env_id):
    env = envs[env_id]
    propositions, formula, state_dim = TASKS[env_id]
    assert env.propositions == propositions
    assert env.formula == parse(formula)
    assert env.observation_space["state"].shape == (state_dim,)
    obs, info = env.reset(seed=3)
    assert env.label_names(info["label_vector"]) == set() and info["ltl"] == formula
    model = env.sim_env
    for name, points in model.keypoints().items():
        np.testing.assert_allclose(env.keypoints()[name], points)
    np.testing.assert_allclose(obs["state"][11:], model.object_observation(), atol=1e-6)


def test_task_primitive_settings(envs):
    nut, peg = envs["HyTL-NutAssembly-v0"], envs["HyTL-PegInsertion-v0"]
    assert nut.primitive_config.affordance_thresholds["grasp"] == (0.06, 0.06, 0.06)
    assert peg.primitive_config.goal_high == (0.15, 0.30, 1.00)
    assert peg.discrete_entropy_factor == 0.375
    assert envs["HyTL-Stack-v0"].primitive_config.goal_high == (0.15, 0.30, 1.15)
    assert envs["HyTL-Cleanup-v0"].discrete_entropy_factor is None


def place(env, obj, pos, yaw=0.0):
    """Set an object's free joint (a hand-set state) and recompute the kinematics."""
    quat = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    env.sim_env.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([pos, quat]))
    env.sim_env.sim.forward()


def test_stack_cube_on_cube_progresses_after_the_grasp():
    env = gymnasium.make("HyTL-Stack-v0", ltl="F cube_stacked", seed=0).unwrapped
    try:
        env.reset(seed=0)
        model = env.sim_env
        b = model.sim.data.body_xpos[model.cubeB_body_id].copy()
        place(env, model.cubeA, b + np.array([0.0, 0.0, 0.045 - 0.001]))
        assert env.labels() == {"cube_stacked"}  # released on B
        _, reward, terminated, _, info = env.step(env.encode_action("atomic"))
        assert env.label_names(info["label_vector"]) == {"cube_stacked"}
        assert not terminated and info["is_success"]
        assert info["r_env"] == pytest.approx(7.5, abs=0.01)
        assert reward == pytest.approx(info["r_env"] + info["r_aff"] + info["r_phi"])
    finally:
        env.close()


@pytest.mark.parametrize(
    ("ltl", "first", "after_first"),
    [
        ("F(spam_in_bin & F jello_pushed)", "spam_in_bin", "F jello_pushed"),
        ("F(jello_pushed & F spam_in_bin)", "spam_in_bin", "F(jello_pushed & F spam_in_bin)"),
        ("F jello_pushed & F spam_in_bin", "spam_in_bin", "F jello_pushed"),
        ("!spam_in_bin U jello_pushed", "spam_in_bin", "false"),
    ],
)
def test_cleanup_custom_order(ltl, first, after_first):
    env = gymnasium.make("HyTL-Cleanup-v0", ltl=ltl, seed=0).unwrapped
    try:
        env.reset(seed=1)
        place(env, env.sim_env.spam, np.array([-0.25, -0.175, 0.84]))  # in the bin
        obs, _, terminated, _, info = env.step(env.encode_action("atomic"))
        labels = env.label_names(info["label_vector"])
        assert first in labels and "jello_pushed" not in labels
        assert info["ltl"] == after_first
        assert terminated == (after_first == "false")
        np.testing.assert_array_equal(obs["ltl"], env.vocabulary.encode(parse(after_first), 32))
        if not terminated:
            place(env, env.sim_env.jello, np.array([-0.225, 0.15, 0.816]))
            _, _, terminated, _, info = env.step(env.encode_action("atomic"))
            assert env.label_names(info["label_vector"]) >= {"jello_pushed"}
            # the spam is still in the bin: every order is now satisfied
            assert parse(info["ltl"]) == TRUE and not terminated and info["is_success"]
    finally:
        env.close()


def test_peg_in_the_hole_is_inserted_without_the_grasp(envs):
    env = envs["HyTL-PegInsertion-v0"]
    env.reset(seed=0)
    model = env.sim_env
    place(env, model.peg, np.array([-0.075, -0.30, 0.90]), yaw=-np.pi / 2)  # centred in the hole
    assert env.labels() == {"peg_inserted"}
    cos, t, d = env._observation()["state"][24:27]
    assert cos == pytest.approx(1.0, abs=1e-4) and abs(t) < 1e-3 and d < 1e-3
    place(env, model.peg, np.array([-0.075, -0.10, 0.90]), yaw=-np.pi / 2)  # 20 cm before it
    assert env.labels() == set()  # in line, but hole_reached needs the grasp


def test_nut_on_peg_released(envs):
    env = envs["HyTL-NutAssembly-v0"]
    env.reset(seed=0)
    place(env, env.sim_env.nut, np.array([0.05, -0.1, 0.82]))
    assert env.labels() == {"nut_on_peg"}
    place(env, env.sim_env.nut, np.array([0.05, 0.1, 0.82]))  # the square peg
    assert env.labels() == set()


@pytest.mark.parametrize(
    ("formula", "wanted"),
    [
        ("F(a & F b)", ["a"]),
        ("F b", ["b"]),
        ("F a & F b", ["a", "b"]),
        ("F(b & F a)", ["b"]),
        ("!a U b", ["b"]),
        ("true", []),
    ],
)
def test_wanted_propositions(formula, wanted):
    assert wanted_propositions(parse(formula), ("a", "b")) == wanted
