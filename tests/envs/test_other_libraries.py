"""What other RL libraries need of the envs: flat ids, typed info values, quiet imports.

The tests that run RL Baselines3 Zoo and torchrl themselves are marked ``integrations``
(``tests/integrations/``); these need neither.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from hytl_envs.actions import flatten_action
from hytl_envs.env import INFO_DTYPES
from hytl_envs.registration import ENV_IDS, FLAT_ENV_IDS, flat_id
from hytl_envs.wrappers import FlattenHybridAction

#: The dtype of each ``info`` array of a vector env (the text keys, ``ltl`` and ``primitive``, aside).
VECTOR_INFO_DTYPES = {key: dtype for key, dtype in INFO_DTYPES.items() if dtype is not str}


@pytest.fixture(scope="module", params=sorted(FLAT_ENV_IDS))
def flat_env(request):
    env = gymnasium.make(request.param)
    yield env
    env.close()


def test_every_task_has_a_flat_id() -> None:
    assert sorted(FLAT_ENV_IDS.values()) == sorted(ENV_IDS)
    assert (
        flat_id("HyTL-Lift-v0") == "HyTL-Lift-Flat-v0" and FLAT_ENV_IDS["HyTL-Lift-Flat-v0"] == "HyTL-Lift-v0"
    )
    for flat, hybrid in FLAT_ENV_IDS.items():
        spec = gymnasium.spec(flat)
        assert spec.entry_point == gymnasium.spec(hybrid).entry_point
        assert spec.kwargs == {"action_space": "flat"} and spec.additional_wrappers == ()


def test_flat_ids_are_flat_all_the_way_down(flat_env) -> None:
    """Libraries that read ``env.unwrapped`` (Tianshou) see the action space ``make`` returned."""
    box = gymnasium.spaces.Box(-1, 1, (13,), np.float32)
    assert flat_env.action_space == box and flat_env.unwrapped.action_space == box
    assert flat_env.observation_space == flat_env.unwrapped.observation_space  # the task's own
    assert flat_env.unwrapped.spec.id == flat_env.spec.id and flat_env.spec.kwargs["action_space"] == "flat"


def test_flat_id_passes_gymnasium_and_sb3_checkers(flat_env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning either: the env itself has the Box action
        sb3_check_env(flat_env, warn=True)
        gymnasium_check_env(flat_env.unwrapped, skip_render_check=True)


def test_flat_id_steps_as_the_wrapped_hybrid_task_and_remakes_from_its_spec() -> None:
    flat = gymnasium.make("HyTL-Lift-Flat-v0", horizon=30)
    by_hand = FlattenHybridAction(gymnasium.make("HyTL-Lift-v0", horizon=30))
    again = gymnasium.make(flat.spec)
    assert again.spec == flat.spec and again.unwrapped.horizon == 30
    action = flat.unwrapped.encode_action("reach", target=(0.0, 0.1, 0.95))
    for env in (flat, by_hand, again):
        env.reset(seed=4)
    results = [env.step(flatten_action(action)) for env in (flat, by_hand, again)]
    for obs, reward, *_ in results[1:]:
        np.testing.assert_array_equal(obs["state"], results[0][0]["state"])
        assert reward == results[0][1]
    # random flat actions, scores and out-of-range parameters included: the same episode
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, (6, 13)).astype(np.float32)
    for action in actions:
        first, second = flat.step(action), by_hand.step(action)
        np.testing.assert_array_equal(first[0]["state"], second[0]["state"])
        assert first[1:4] == second[1:4] and first[4]["primitive"] == second[4]["primitive"]
        if first[2] or first[3]:
            break
    for env in (flat, by_hand, again):
        env.close()


def test_a_flat_env_refuses_a_hybrid_action_naming_the_flat_space() -> None:
    env = gymnasium.make("HyTL-Lift-Flat-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("expected an action in Box(-1.0, 1.0, (13,), float32)")):
        env.unwrapped.step(env.unwrapped.encode_action("release"))
    with pytest.raises(ValueError, match="FlattenHybridAction needs an action space Tuple"):
        FlattenHybridAction(env)
    env.close()


def test_sb3_checker_fails_on_the_hybrid_id_and_the_docs_point_to_the_flat_one() -> None:
    env = gymnasium.make("HyTL-Lift-v0")
    with pytest.raises(ValueError, match="inhomogeneous shape"):
        sb3_check_env(env, warn=False)
    env.close()
    for entry_point in ENV_IDS.values():
        docstring = load_env_creator(entry_point).__doc__
        assert "HyTL-<Task>-Flat-v0" in docstring and "check_env" in docstring


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_infos_keep_their_dtypes(mode) -> None:
    # horizon 3: a sub-env resets within the steps, so reset and step infos are merged together
    vector_env = gymnasium.make_vec("HyTL-Lift-Flat-v0", num_envs=2, vectorization_mode=mode, horizon=3)
    try:
        _, reset_infos = vector_env.reset(seed=0)
        vector_env.action_space.seed(0)
        step_infos = [vector_env.step(vector_env.action_space.sample())[4] for _ in range(3)]
    finally:
        vector_env.close()
    keys = {*VECTOR_INFO_DTYPES, "ltl", "primitive"}
    for infos in [reset_infos, *step_infos]:
        assert set(infos) == keys | {f"_{key}" for key in keys}  # and each key's mask
        for key, dtype in VECTOR_INFO_DTYPES.items():
            assert infos[key].dtype == dtype and len(infos[key]) == 2, (key, infos[key].dtype)
        assert infos["label_vector"].shape == (2, 2) and infos["eef_pos"].shape == (2, 3)
        assert isinstance(np.mean(infos["is_success"]), np.floating)  # an object array gives a bool


def test_vector_info_has_low_level_steps_when_every_sub_env_resets() -> None:
    # one sub-env: every autoreset step is a step at which all sub-envs reset
    vector_env = gymnasium.make_vec("HyTL-Lift-v0", num_envs=1, vectorization_mode="sync", horizon=3)
    vector_env.reset(seed=0)
    release = (np.array([4]), np.zeros((1, 8), np.float32))  # 10 low-level steps: ends the episode
    _, _, _, truncated, infos = vector_env.step(release)
    assert truncated[0] and infos["low_level_steps"][0] == 10
    _, _, _, _, infos = vector_env.step(release)  # the autoreset step
    assert infos["low_level_steps"][0] == 0 and infos["_low_level_steps"][0]
    vector_env.close()


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, **env},
        timeout=300,
    )


QUIET_CHECK = "import gymnasium, hytl_envs; gymnasium.make('HyTL-Lift-v0').close()"


def test_importing_and_making_print_nothing_by_default() -> None:
    result = run_python(QUIET_CHECK, HYTL_VERBOSE="")
    assert "robosuite" not in result.stderr and result.stdout == ""


def test_hytl_verbose_shows_robosuite_messages() -> None:
    result = run_python(QUIET_CHECK, HYTL_VERBOSE="1")
    assert "[robosuite WARNING]" in result.stderr and "[robosuite INFO]" in result.stderr


@pytest.mark.slow
def test_sb3_sac_ends_its_target_at_the_time_limit_of_a_timed_flat_env() -> None:
    """SB3's own way of not bootstrapping through a time limit, on the flat id with the time in
    its state: ``gymnasium.make(id, time_feature=True)`` and ``handle_timeout_termination=False``."""
    from stable_baselines3 import SAC

    env = gymnasium.make("HyTL-Lift-Flat-v0", time_feature=True)
    model = SAC(
        "MultiInputPolicy",
        env,
        learning_starts=40,
        batch_size=16,
        buffer_size=200,
        policy_kwargs={"net_arch": [16]},
        replay_buffer_kwargs={"handle_timeout_termination": False},
        seed=0,
    )
    model.learn(60)
    buffer = model.replay_buffer
    stored = buffer.pos
    time_left = buffer.observations["state"][:stored, 0, -1]
    next_time_left = buffer.next_observations["state"][:stored, 0, -1]
    ends = buffer.dones[:stored, 0] > 0
    # Every episode of random calls runs to the time limit: stored as an end, its next state's
    # time left 0, and the time left falls call by call in between.
    assert ends.any() and np.all(next_time_left[ends] == 0.0) and np.all(next_time_left[~ends] > 0.0)
    assert np.all(next_time_left[~ends] < time_left[~ends])
    env.close()
