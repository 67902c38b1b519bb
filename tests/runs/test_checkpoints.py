"""Atomic checkpoints: round trip, interrupted writes, corrupt and foreign checkpoints."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import SAC

from hytl_sb3.runs.checkpoints import (
    CheckpointError,
    latest_checkpoint,
    load_replay_buffer,
    read_state,
    save_checkpoint,
)


@pytest.fixture(scope="module")
def model() -> SAC:
    model = SAC("MlpPolicy", "Pendulum-v1", learning_starts=20, batch_size=16, buffer_size=500, seed=0)
    model.learn(60)
    return model


def test_round_trip_restores_model_buffer_and_state(model: SAC, tmp_path: Path) -> None:
    save_checkpoint(model, tmp_path, 1000, {"episodes": 3})
    folder = save_checkpoint(model, tmp_path, 2000, {"episodes": 7})
    assert latest_checkpoint(tmp_path) == folder
    assert read_state(folder)["episodes"] == 7
    loaded = SAC.load(folder.model)
    load_replay_buffer(loaded, folder.replay_buffer)
    assert loaded.replay_buffer.size() == model.replay_buffer.size() == 60
    assert loaded.replay_buffer.buffer_size == 500
    np.testing.assert_array_equal(loaded.replay_buffer.observations, model.replay_buffer.observations)
    # only the filled rows are written: 60 of the 500 preallocated
    assert (folder.replay_buffer).stat().st_size < 60 * 4 * 20 + 5000
    obs = np.zeros(3, dtype=np.float32)
    np.testing.assert_allclose(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


def test_old_checkpoints_are_pruned_and_partial_ones_ignored(model: SAC, tmp_path: Path) -> None:
    for steps in (1, 2, 3):
        save_checkpoint(model, tmp_path, steps, {}, keep=2)
    names = sorted(path.name for path in (tmp_path / "checkpoints").glob("step_*"))
    assert names == ["step_000000002", "step_000000003"]
    # a write interrupted before the rename leaves only a hidden partial folder behind
    (tmp_path / "checkpoints" / ".step_000000004.partial").mkdir()
    assert latest_checkpoint(tmp_path).name == "step_000000003"


def test_missing_corrupt_and_foreign_checkpoints_are_clear_errors(model: SAC, tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="has no checkpoint"):
        latest_checkpoint(tmp_path)
    folder = save_checkpoint(model, tmp_path, 10, {})
    (folder.model).write_bytes(b"not a zip")
    with pytest.raises(CheckpointError, match="corrupt"):
        latest_checkpoint(tmp_path)
    with zipfile.ZipFile(folder.model, "w") as archive:
        archive.writestr("weights.bin", b"0")
    with pytest.raises(CheckpointError, match="not a Stable-Baselines3 model"):
        latest_checkpoint(tmp_path)
    folder.state.write_text(json.dumps({"format": "someone-else"}))
    with pytest.raises(CheckpointError, match="foreign checkpoint"):
        latest_checkpoint(tmp_path)


def test_a_damaged_newest_checkpoint_falls_back_to_the_previous_one(model: SAC, tmp_path: Path) -> None:
    older = save_checkpoint(model, tmp_path, 100, {"episodes": 1})
    newest = save_checkpoint(model, tmp_path, 200, {"episodes": 2})
    newest.model.write_bytes(b"cut short")
    assert latest_checkpoint(tmp_path) == older
    (tmp_path / "checkpoints" / "latest.json").write_text("{not json")
    assert latest_checkpoint(tmp_path) == older


def test_saving_twice_at_the_same_step_keeps_the_checkpoint(model: SAC, tmp_path: Path) -> None:
    first = save_checkpoint(model, tmp_path, 300, {"episodes": 3})
    written = first.model.stat().st_mtime_ns
    assert save_checkpoint(model, tmp_path, 300, {"episodes": 3}) == first
    assert first.model.stat().st_mtime_ns == written  # not deleted and rewritten
