"""``--demos N``: scripted episodes stored as the model would have stored them, before training."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from hytl_sb3.cli.train import train
from hytl_sb3.presets import make_model
from hytl_sb3.runs.demos import add_demonstrations
from hytl_sb3.runs.folder import RunError
from hytl_sb3.task_representation import WAYPOINT_KEY

SMALL = {
    "net_arch": (32, 32),
    "batch_size": 32,
    "buffer_size": 2_000,
    "transformer_kwargs": {"d_model": 16, "n_heads": 2, "n_layers": 1, "dim_feedforward": 32},
}

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_a_lift_demonstration_is_stored_as_hytl_would_store_it() -> None:
    model = make_model("hytl", "HyTL-Lift-v0", seed=0, **SMALL)
    demos = add_demonstrations(model, "HyTL-Lift-v0", 1)
    buffer = model.replay_buffer
    assert demos.episodes == 1 and demos.successes == 1  # the scripted Lift policy lifts the cube
    assert buffer.pos == demos.transitions > 3
    assert model.num_timesteps == 0 and model._n_updates == 0  # prior data is not training
    actions = buffer.actions[: buffer.pos, 0]
    scores = actions[:, : model.num_primitives]
    assert set(np.unique(scores)) == {-1.0, 1.0} and (scores == 1.0).sum(axis=1).tolist() == [1] * buffer.pos
    assert {int(k) for k in scores.argmax(axis=1)} >= {2}  # it grasps
    assert np.abs(actions).max() <= 1.0
    # Waypoints: the plan's current waypoint with every observation, the guidance term in the reward.
    waypoints = buffer.observations[WAYPOINT_KEY][: buffer.pos, 0]
    assert np.isfinite(waypoints).all() and np.abs(waypoints).sum() > 0
    assert buffer.dones[buffer.pos - 1, 0] == 1.0 and buffer.dones[: buffer.pos - 1, 0].sum() == 0
    assert buffer.timeouts[buffer.pos - 1, 0] == 1.0  # MAPLE's episodes end on their budget


def test_the_slots_of_two_training_envs_are_filled_in_turn(make_env) -> None:
    import gymnasium
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hytl_sb3.presets import flatten_env

    venv = DummyVecEnv([lambda: flatten_env(gymnasium.make("HyTL-Lift-v0"), None)] * 2)
    model = make_model("maple", venv, seed=0, **SMALL)
    demos = add_demonstrations(model, "HyTL-Lift-v0", 1)
    assert model.replay_buffer.pos == -(-demos.transitions // 2)
    assert WAYPOINT_KEY not in model.replay_buffer.observations  # maple plans no waypoints


def test_a_method_without_the_scripted_primitives_is_refused() -> None:
    model = make_model("sac", "HyTL-Lift-v0", seed=0, **SMALL)
    with pytest.raises(ValueError, match="demonstrations need the full primitive set"):
        add_demonstrations(model, "HyTL-Lift-v0", 1)


@pytest.mark.slow
def test_hytl_train_demos(tmp_path: Path, tiny: list[str], capsys) -> None:
    out = tmp_path / "demos"
    arguments = ["--env", "HyTL-Lift-v0", "--algo", "maple", "--steps", "150", "--eval-every", "150"]
    train([*arguments, "--demos", "1", "--prior-batch-fraction", "0.5", "--out", str(out), *tiny])
    config = json.loads((out / "config.json").read_text())
    assert config["demos"] == 1 and config["preset"]["prior_batch_fraction"] == 0.5
    printed = capsys.readouterr().out
    assert "transitions of 1 scripted episodes (1 successful" in printed
    transitions = int(re.search(r"hytl-train: (\d+) transitions of 1 scripted", printed).group(1))
    (checkpoint,) = sorted((out / "checkpoints").glob("step_*"))[-1:]
    with np.load(checkpoint / "replay_buffer.npz") as archive:
        assert archive["__meta__"][3] == transitions  # the demonstration rows, marked as prior data
    with pytest.raises(RunError, match=r"--demos: .*full primitive set"):
        train(["--env", "HyTL-Lift-v0", "--algo", "sac", "--steps", "150", "--demos", "1",
               "--out", str(tmp_path / "sac"), *tiny])  # fmt: skip
    assert not (tmp_path / "sac").exists()  # a refused set-up leaves no folder
