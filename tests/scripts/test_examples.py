"""The documented examples: HyTL envs under SB3's PPO, sb3-contrib's TQC, a Gymnasium vector loop
(and torchrl, in ``tests/integrations``), each on a small budget."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import torch
from file_modules import load_file

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
#: Every example and the test module that runs it.
TESTED_IN = {
    "sb3_ppo": "tests/scripts/test_examples.py",
    "sb3_contrib_tqc": "tests/scripts/test_examples.py",
    "gymnasium_vector_loop": "tests/scripts/test_examples.py",
    "torchrl_rollout": "tests/integrations/test_torchrl.py",
}


def load(name: str) -> ModuleType:
    return load_file(EXAMPLES / f"{name}.py", f"examples_{name}")


@pytest.fixture
def thread_settings(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The torch thread counts the code under test sets (without changing this process's)."""
    settings: list[int] = []
    monkeypatch.setattr(torch, "set_num_threads", settings.append)
    return settings


def test_every_example_is_run_by_a_test() -> None:
    assert {path.stem for path in EXAMPLES.glob("*.py")} == set(TESTED_IN)
    root = EXAMPLES.parent
    for name, test_module in TESTED_IN.items():
        assert f'load("{name}")' in (root / test_module).read_text(), name


@pytest.mark.slow
def test_ppo_trains_on_the_flat_id(thread_settings: list[int]) -> None:
    model = load("sb3_ppo").main(steps=64, n_steps=32)
    assert thread_settings == [1]
    assert model.num_timesteps >= 64
    assert model.get_env().get_attr("spec")[0].id == "HyTL-Lift-Flat-v0"
    assert np.isfinite(model.logger.name_to_value["train/value_loss"])


@pytest.mark.slow
def test_tqc_trains_on_the_flat_id(thread_settings: list[int]) -> None:
    model = load("sb3_contrib_tqc").main(steps=40, learning_starts=20)
    assert thread_settings == [1]
    assert model.num_timesteps == 40
    assert model.replay_buffer.observations["ltl"].dtype == np.int16
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])


@pytest.mark.parametrize(("envs", "calls"), [(1, 50), (2, 12)])
def test_gymnasium_vector_loop_counts_low_level_steps(envs: int, calls: int) -> None:
    # with one env, every autoreset is a step at which all sub-envs reset
    summary = load("gymnasium_vector_loop").main(envs=envs, calls=calls)
    assert summary["low_level_steps"] >= envs * (calls - summary["episodes"])
    if envs == 1:
        assert summary["episodes"] >= 1
