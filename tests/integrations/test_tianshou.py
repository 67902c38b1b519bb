"""Tianshou 2.0 on the flat ids, and the recipes of ``docs/recipes/tianshou.md`` as the page shows
them (marked ``integrations``: ``pip install -e ".[tianshou]"``, then ``pytest -m integrations``)."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest
from file_modules import load_code, markdown_blocks

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.wrappers import FlattenHybridAction

pytestmark = pytest.mark.integrations
ts = pytest.importorskip("tianshou")

PAGE = Path(__file__).resolve().parents[2] / "docs" / "recipes" / "tianshou.md"
BOX = gymnasium.spaces.Box(-1, 1, (13,), np.float32)


def flat_env() -> gymnasium.Env:
    return gymnasium.wrappers.FlattenObservation(gymnasium.make("HyTL-Lift-Flat-v0"))


def test_a_vector_env_of_a_flat_id_collects_random_steps() -> None:
    """The failing case of Tianshou 2.0.1 before the flat ids were flat down to ``unwrapped``."""
    from tianshou.algorithm.algorithm_base import RandomActionPolicy
    from tianshou.data import Collector, CollectStats, VectorReplayBuffer

    envs = ts.env.DummyVectorEnv([flat_env] * 2)
    envs.seed(0)
    assert envs.action_space == [BOX, BOX]  # read from env.unwrapped
    buffer = VectorReplayBuffer(1000, len(envs))
    collector = Collector[CollectStats](RandomActionPolicy(BOX), envs, buffer)
    collector.reset()
    stats = collector.collect(n_step=100, random=True)
    assert stats.n_collected_steps == 100 and stats.n_collected_episodes >= 1
    collected = buffer[buffer.sample_indices(0)]  # every stored step
    assert collected.act.shape == (100, 13) and np.all(np.abs(collected.act) <= 1)
    assert collected.obs.shape == (100, 53)
    assert np.all(collected.info["low_level_steps"] >= 1)
    envs.close()


def test_a_hand_flattened_hybrid_env_shows_tianshou_its_tuple() -> None:
    """Why the recipe takes the flat ids: Tianshou looks through the wrappers."""
    envs = ts.env.DummyVectorEnv([lambda: FlattenHybridAction(gymnasium.make("HyTL-Lift-v0"))])
    assert isinstance(envs.action_space[0], gymnasium.spaces.Tuple)
    envs.close()


def test_the_step_by_step_sac_recipe_trains_and_reads_the_infos(
    one_torch_thread: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    step_by_step, _ = markdown_blocks(PAGE)
    recipe = load_code(step_by_step, tmp_path, "tianshou_sac_recipe")
    assert recipe.space_info.observation_info.obs_shape == (53,)
    assert recipe.warm_up.n_collected_steps == 100
    assert recipe.result.train_step == 100 and recipe.result.update_step >= 1
    assert recipe.result.test_episode >= 1 and np.isfinite(recipe.result.best_reward)
    buffer = recipe.train_collector.buffer
    collected = buffer[buffer.sample_indices(0)]
    assert len(collected) == 200  # the warm-up's 100 steps and the epoch's 100
    for key in ("is_success", "low_level_steps", "r_env", "r_aff", "r_phi"):
        assert len(collected.info[key]) == 200, key
    np.testing.assert_allclose(
        collected.rew, collected.info["r_env"] + collected.info["r_aff"] + collected.info["r_phi"]
    )
    assert "random episodes, then" in capsys.readouterr().out


def test_the_high_level_sac_recipe_runs_an_experiment(
    one_torch_thread: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _, high_level = markdown_blocks(PAGE)
    monkeypatch.chdir(tmp_path)  # the experiment's folder, runs/tianshou
    recipe = load_code(high_level, tmp_path, "tianshou_experiment_recipe")
    result = recipe.outcome.trainer_result
    assert result is not None and result.train_step == 100 and result.update_step >= 1
    [policy] = (tmp_path / "runs" / "tianshou").glob("SACExperiment_*/exp_seed=0/policy.pt")
    assert policy.stat().st_size > 0
