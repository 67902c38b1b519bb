"""torchrl on the flat ids (marked ``integrations``: ``pip install -e ".[torchrl]"``, then
``pytest -m integrations``)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest
from file_modules import load_file

pytestmark = pytest.mark.integrations

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name: str) -> ModuleType:
    return load_file(EXAMPLES / f"{name}.py", f"examples_{name}")


def test_gym_env_on_a_flat_id_passes_check_env_specs_and_reads_typed_info() -> None:
    import torch
    from torchrl.envs import GymEnv, check_env_specs

    check_env_specs(GymEnv("HyTL-Stack-Flat-v0"), seed=0)  # no info reader
    summary = load("torchrl_rollout").main(calls=12)  # check_env_specs with the info reader, then a rollout
    assert 1 <= summary["calls"] <= 12
    assert summary["low_level_steps"] >= summary["calls"]
    assert torch.get_num_threads() == 1
