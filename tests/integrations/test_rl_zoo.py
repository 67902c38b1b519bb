"""RL Baselines3 Zoo on the flat ids with the shipped hyperparameters (marked ``integrations``:
``pip install -e ".[rl-zoo]"``, then ``pytest -m integrations``; the RL Zoo block of
``docs/recipes/rl-zoo.md``, which CI runs too, trains SAC)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integrations


def test_rl_zoo_trains_tqc_and_saves_a_model_that_loads(tmp_path: Path) -> None:
    from sb3_contrib import TQC

    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "tqc", "--env", "HyTL-Lift-Flat-v0"]
    command += ["--gym-packages", "hytl_envs", "--conf-file", "hytl_sb3.rl_zoo.tqc", "-n", "60"]
    command += ["--hyperparams", "learning_starts:20", "batch_size:32", "--num-threads", "1", "--seed", "0"]
    command += ["--log-folder", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, check=True)
    assert "[robosuite" not in result.stderr + result.stdout
    saved = tmp_path / "tqc" / "HyTL-Lift-Flat-v0_1" / "HyTL-Lift-Flat-v0.zip"
    model = TQC.load(saved)
    assert model.num_timesteps == 60 and model.batch_size == 32
    assert model.action_space.shape == (13,)
    assert model._n_updates >= 40  # gradient steps after its 20-call warm-up
    monitor = (saved.parent / "0.monitor.csv").read_text().splitlines()
    assert monitor[1] == "r,l,t" and len(monitor) > 2  # finished episodes, recorded by RL Zoo's Monitor
