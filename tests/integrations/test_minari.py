"""Minari datasets of the scripted policies (marked ``integrations``; Minari needs numpy 2, so
these run in the venv of ``docs/recipes/minari.md``, where they are skipped without Minari)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import gymnasium
import numpy as np
import pytest
from file_modules import load_file

from hytl_envs.env import INFO_DTYPES, INFO_KEYS

pytestmark = pytest.mark.integrations
minari = pytest.importorskip("minari")

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "record_minari.py"
#: The dtype of every recorded ``info`` array but the text ones (``ltl``, ``primitive``).
INFO_DTYPES = {key: dtype for key, dtype in INFO_DTYPES.items() if dtype is not str}


@pytest.fixture()
def record_minari(tmp_path, monkeypatch) -> ModuleType:
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    return load_file(SCRIPT, "scripts_record_minari")


def replay(env: gymnasium.Env, seed: int, actions) -> tuple[np.ndarray, np.ndarray]:
    """The states and rewards of ``env`` from ``reset(seed=seed)`` through ``actions``."""
    observation, _ = env.reset(seed=seed)
    states, rewards = [observation["state"]], []
    for action in actions:
        observation, reward, *_ = env.step(action)
        states.append(observation["state"])
        rewards.append(reward)
    return np.array(states), np.array(rewards)


@pytest.mark.filterwarnings("ignore:`author_email` is set to None")
def test_hybrid_dataset_keeps_infos_seeds_and_the_env(record_minari) -> None:
    record_minari.record("HyTL-Lift-v0", 2, first_seed=7, env_kwargs={"horizon": 30})
    dataset = minari.load_dataset("hytl/lift/scripted-v0")
    assert dataset.total_episodes == 2
    seeds = [metadata["seed"] for metadata in dataset.storage.get_episode_metadata([0, 1])]
    assert seeds == [7, 8]

    env = dataset.recover_environment()
    try:
        assert env.spec.id == "HyTL-Lift-v0" and env.unwrapped.horizon == 30
        assert env.action_space == dataset.action_space and env.observation_space == dataset.observation_space
        for seed, episode in zip(seeds, dataset.iterate_episodes(), strict=True):
            calls = len(episode.rewards)
            assert set(episode.infos) == set(INFO_KEYS)
            for key, dtype in INFO_DTYPES.items():
                assert episode.infos[key].dtype == dtype and len(episode.infos[key]) == calls + 1, key
            assert episode.infos["label_vector"].shape == (calls + 1, len(env.unwrapped.propositions))
            assert episode.infos["primitive"][0] == b""  # the reset's row
            assert episode.infos["is_success"][-1]  # the script lifts the cube
            assert episode.truncations[-1] and not episode.terminations.any()
            # The recovered env, reset with the stored seed, replays the recorded actions exactly.
            actions = list(zip(episode.actions[0].tolist(), episode.actions[1], strict=True))
            states, rewards = replay(env, seed, actions)
            np.testing.assert_array_equal(states, episode.observations["state"])
            np.testing.assert_array_equal(rewards, episode.rewards)
            np.testing.assert_array_equal(
                episode.infos["r_env"][1:] + episode.infos["r_aff"][1:] + episode.infos["r_phi"][1:], rewards
            )
    finally:
        env.close()


@pytest.mark.filterwarnings("ignore:`author_email` is set to None")
def test_flat_dataset_records_the_flat_action_and_refuses_a_taken_id(record_minari) -> None:
    record_minari.record("HyTL-Lift-Flat-v0", 1, env_kwargs={"horizon": 20})
    dataset = minari.load_dataset("hytl/lift/scripted-flat-v0")
    episode = next(dataset.iterate_episodes())
    assert dataset.action_space == gymnasium.spaces.Box(-1, 1, (13,), np.float32)
    assert episode.actions.shape == (len(episode.rewards), 13)
    env = dataset.recover_environment(eval_env=True)
    try:
        assert env.action_space == dataset.action_space
        states, rewards = replay(env, 0, episode.actions)
        np.testing.assert_array_equal(states, episode.observations["state"])
        np.testing.assert_array_equal(rewards, episode.rewards)
    finally:
        env.close()
    with pytest.raises(ValueError, match="exists already"):
        record_minari.record("HyTL-Lift-Flat-v0", 1)


@pytest.mark.filterwarnings("ignore:`author_email` is set to None")
def test_a_trained_run_is_recorded_on_its_own_env(record_minari, tmp_path, tiny) -> None:
    from hytl_sb3.cli.train import train

    run = tmp_path / "lift-maple"
    options = ["--env", "HyTL-Lift-v0", "--algo", "maple", "--steps", "40", "--eval-every", "40"]
    train([*options, "--env-kwarg", "horizon=20", "--out", str(run), *tiny])
    record_minari.record_run(run, 2)
    dataset = minari.load_dataset("hytl/lift/maple-v0")
    seeds = [metadata["seed"] for metadata in dataset.storage.get_episode_metadata([0, 1])]
    assert seeds == [1_000_000, 1_000_001]  # hytl-eval's fresh seeds of a run of seed 0
    assert "maple policy of the hytl-train run lift-maple" in dataset.storage.metadata["description"]
    env = dataset.recover_environment()  # the flat action of the run, and its env kwargs
    try:
        assert env.action_space == dataset.action_space == gymnasium.spaces.Box(-1, 1, (13,), np.float32)
        assert env.unwrapped.horizon == 20
        for seed, episode in zip(seeds, dataset.iterate_episodes(), strict=True):
            states, rewards = replay(env, seed, episode.actions)
            np.testing.assert_array_equal(states, episode.observations["state"])
            np.testing.assert_array_equal(rewards, episode.rewards)
    finally:
        env.close()


def recipe_block() -> str:
    """The Python block of ``docs/recipes/minari.md`` that follows its ``<!-- tested: ... -->`` line."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "recipes" / "minari.md").read_text()
    after_marker = page.split("<!-- tested: tests/integrations/test_minari.py runs this block -->\n", 1)[1]
    assert after_marker.startswith("```python\n")
    return after_marker.removeprefix("```python\n").split("\n```\n", 1)[0]


@pytest.mark.filterwarnings("ignore:`author_email` is set to None")
def test_the_recipe_reads_a_recorded_dataset(record_minari, capsys) -> None:
    record_minari.record("HyTL-Lift-v0", 2, env_kwargs={"horizon": 30})
    exec(compile(recipe_block(), "docs/recipes/minari.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["episode 0", "episode 1"]
    assert all("success True" in line and "formula true" in line for line in lines), lines
