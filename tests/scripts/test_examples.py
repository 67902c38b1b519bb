"""The documented examples: HyTL envs under SB3's PPO, sb3-contrib's TQC and a Gymnasium vector loop."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"examples_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_ppo_trains_on_the_flattened_env() -> None:
    model = load("sb3_ppo").main(steps=64, n_steps=32)
    assert model.num_timesteps >= 64
    assert np.isfinite(model.logger.name_to_value["train/value_loss"])


def test_tqc_trains_on_the_flattened_env() -> None:
    model = load("sb3_contrib_tqc").main(steps=40, learning_starts=20)
    assert model.num_timesteps == 40
    assert model.replay_buffer.observations["ltl"].dtype == np.int16
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])


def test_gymnasium_vector_loop_counts_low_level_steps() -> None:
    summary = load("gymnasium_vector_loop").main(envs=2, calls=12)
    assert summary["low_level_steps"] >= 2 * 12
