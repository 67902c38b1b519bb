"""Checkpoints: round trip, nothing unpickled, every kind of damage detected, rotation, fallback."""

from __future__ import annotations

import io
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC

from hytl_sb3.runs import RunError, RunFolder
from hytl_sb3.runs.checkpoints import (
    CheckpointError,
    _content_checksum,
    checkpoint_for,
    load_checkpoint,
    newest_intact,
    remove_staging,
    restore_training_state,
    save_checkpoint,
    sha256,
    training_state,
    validate_checkpoint,
)

RUN_ID = "run-a"


def _sac(seed: int = 0) -> SAC:
    return SAC("MlpPolicy", "Pendulum-v1", learning_starts=20, batch_size=16, buffer_size=500, seed=seed)


@pytest.fixture(scope="module")
def model() -> SAC:
    model = _sac()
    model.learn(60)
    return model


def _save(model: SAC, run: Path, steps: int, **kwargs) -> object:
    return save_checkpoint(
        model, run, steps, {"counters": {"low_level_steps": steps}}, run_id=RUN_ID, **kwargs
    )


def _rewrite_state(checkpoint, **changes) -> None:
    """Edit a checkpoint's state.json as an attacker would: checksums recomputed."""
    state = json.loads(checkpoint.state.read_text())
    state.update(changes)
    state["files"] = {name: sha256(checkpoint.path / name) for name in state["files"]}
    state["checksum"] = _content_checksum(state)
    checkpoint.state.write_text(json.dumps(state))


class _Payload:
    """Unpickling this creates a marker file: proof that code from a file ran."""

    marker: Path

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _malicious_pickle(marker: Path) -> bytes:
    payload = _Payload()
    _Payload.marker = marker
    return pickle.dumps(payload)


def test_round_trip_restores_weights_buffer_and_counters(model: SAC, tmp_path: Path) -> None:
    _save(model, tmp_path, 1000)
    checkpoint = _save(model, tmp_path, 2000)
    found, state = newest_intact(tmp_path, RUN_ID)
    assert found == checkpoint
    assert state["run_id"] == RUN_ID and state["model"]["num_timesteps"] == 60
    loaded = _sac(seed=1)
    load_checkpoint(loaded, checkpoint, state)
    assert loaded.num_timesteps == 60 and loaded._n_updates == model._n_updates
    assert loaded.replay_buffer.size() == model.replay_buffer.size() == 60
    np.testing.assert_array_equal(loaded.replay_buffer.observations, model.replay_buffer.observations)
    assert checkpoint.replay_buffer.stat().st_size < 60 * 4 * 20 + 5000  # the filled rows only
    obs = np.zeros(3, dtype=np.float32)
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    assert th.equal(loaded.log_ent_coef, model.log_ent_coef)
    # the files are plain tensors and arrays: readable without unpickling anything
    th.load(checkpoint.weights, weights_only=True)
    np.load(checkpoint.replay_buffer, allow_pickle=False).close()


def test_the_models_low_level_step_count_is_restored_or_taken_from_an_older_checkpoints_steps(
    model: SAC, tmp_path: Path
) -> None:
    older = _save(model, tmp_path, 500)  # this SAC does not count low-level steps: as older HybridSACs
    loaded = _sac(seed=1)
    loaded.num_low_level_steps = 0  # as HybridSAC's
    load_checkpoint(loaded, older, validate_checkpoint(older.path, RUN_ID))
    assert loaded.num_low_level_steps == 500
    loaded.num_low_level_steps = 800
    newer = _save(loaded, tmp_path, 800)
    state = validate_checkpoint(newer.path, RUN_ID)
    assert state["model"]["num_low_level_steps"] == 800
    fresh = _sac(seed=2)
    fresh.num_low_level_steps = 0
    load_checkpoint(fresh, newer, state)
    assert fresh.num_low_level_steps == 800


def test_a_crafted_pickle_never_runs(model: SAC, tmp_path: Path) -> None:
    checkpoint = _save(model, tmp_path, 10)
    marker = tmp_path / "code-ran"
    checkpoint.weights.write_bytes(_malicious_pickle(marker))
    buffer = io.BytesIO()
    np.savez(buffer, __meta__=np.zeros(3, dtype=np.int64), observations=np.array([_Payload()], dtype=object))
    checkpoint.replay_buffer.write_bytes(buffer.getvalue())
    _rewrite_state(checkpoint)  # checksums that match the hostile files
    state = validate_checkpoint(checkpoint.path, RUN_ID)
    with pytest.raises(CheckpointError, match="does not hold this model's weights"):
        load_checkpoint(_sac(), checkpoint, state)
    _save(model, tmp_path, 20)
    fresh = _sac()
    hostile = RunFolder(tmp_path).checkpoint(10)
    hostile.weights.write_bytes((RunFolder(tmp_path).checkpoint(20).weights).read_bytes())
    _rewrite_state(hostile)
    with pytest.raises(CheckpointError, match="not a replay buffer archive"):
        load_checkpoint(fresh, hostile, validate_checkpoint(hostile.path, RUN_ID))
    assert not marker.exists()


@pytest.mark.parametrize(
    "damage,reason",
    [
        (lambda c: c.weights.write_bytes(c.weights.read_bytes()[:-7]), "SHA-256 does not match"),
        (lambda c: _flip_byte(c.replay_buffer), "SHA-256 does not match"),
        (lambda c: c.replay_buffer.unlink(), "is missing replay_buffer.npz"),
        (lambda c: _edit_state_text(c, '"milestone": false', '"milestone": true'), "checksum"),
        (lambda c: c.state.write_bytes(b"\x00\xff garbage"), "is corrupt"),
        (lambda c: _rewrite_state(c, run_id="someone-else"), "belongs to another run"),
        (lambda c: _rewrite_state(c, low_level_steps=10**15), "not a count"),
        (lambda c: _rewrite_state(c, counters={"low_level_steps": -4}), "not a count"),
        (lambda c: _rewrite_state(c, model={"_current_progress_remaining": "soon"}), "not a finite number"),
        (lambda c: _rewrite_state(c, model={"num_low_level_steps": 7}), "disagrees with its step count"),
        (lambda c: _rewrite_state(c, format="hytl-checkpoint/1"), "foreign checkpoint"),
        (lambda c: _rewrite_state(c, format="someone-else"), "foreign checkpoint"),
    ],
)
def test_damage_is_detected_and_the_older_checkpoint_is_used(
    model: SAC, tmp_path: Path, damage, reason
) -> None:
    older = _save(model, tmp_path, 100)
    newest = _save(model, tmp_path, 200)
    damage(newest)
    skipped: list[tuple[str, str]] = []
    found, _ = newest_intact(tmp_path, RUN_ID, on_skip=lambda c, error: skipped.append((c.name, str(error))))
    assert found == older
    assert [name for name, _ in skipped] == ["step_000000200"] and reason in skipped[0][1]


def _edit_state_text(checkpoint, old: str, new: str) -> None:
    """Edit a checkpoint's state.json by hand (its checksum left as it was)."""
    checkpoint.state.write_text(checkpoint.state.read_text().replace(old, new))


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def test_files_from_another_run_or_an_older_step_are_detected(model: SAC, tmp_path: Path) -> None:
    run_a, run_b = tmp_path / "a", tmp_path / "b"
    older = _save(model, run_a, 100)
    newest = _save(model, run_a, 200)
    shutil.copy(older.state, newest.state)  # the state of an older step
    with pytest.raises(CheckpointError, match="not those of step_000000200"):
        validate_checkpoint(newest.path, RUN_ID)
    other = save_checkpoint(_sac(seed=5), run_b, 200, {}, run_id=RUN_ID)
    _save(model, run_a, 300)
    shutil.copy(other.weights, RunFolder(run_a).checkpoint(300).weights)  # another run's model
    with pytest.raises(CheckpointError, match="SHA-256 does not match"):
        validate_checkpoint(RunFolder(run_a).checkpoint(300).path, RUN_ID)
    shutil.copytree(other.path, RunFolder(run_a).checkpoint(400).path)  # another run's checkpoint
    with pytest.raises(CheckpointError, match=r"not those of|belongs to another run"):
        validate_checkpoint(RunFolder(run_a).checkpoint(400).path, "run-b")


def test_a_buffer_with_nan_is_refused_and_the_older_checkpoint_loaded(model: SAC, tmp_path: Path) -> None:
    older = _save(model, tmp_path, 100)
    newest = _save(model, tmp_path, 200)
    with np.load(newest.replay_buffer, allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays["rewards"][3] = np.nan
    with newest.replay_buffer.open("wb") as handle:
        np.savez(handle, **arrays)
    _rewrite_state(newest)
    fresh = _sac()
    skipped = []
    found, _ = newest_intact(
        tmp_path,
        RUN_ID,
        on_skip=lambda c, error: skipped.append(str(error)),
        load=lambda c, state: load_checkpoint(fresh, c, state),
    )
    assert found == older and "NaN" in skipped[0]
    assert np.isfinite(fresh.replay_buffer.rewards).all()


def test_rotation_keeps_the_newest_intact_ones_and_milestones(model: SAC, tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    with pytest.raises(RunError, match="at least 1"):
        save_checkpoint(model, run, 1, {}, keep=0)
    _save(model, tmp_path, 1, keep=2, milestone=True)
    for steps in (2, 3):
        _save(model, tmp_path, steps, keep=2)
    _flip_byte(run.checkpoint(3).weights)
    _save(model, tmp_path, 4, keep=2)
    # 4 and 2 are the two newest intact ones; 3 is damaged and does not count; 1 is a milestone
    assert [c.name for c in run.checkpoints()] == [
        "step_000000001",
        "step_000000002",
        "step_000000003",
        "step_000000004",
    ]
    _save(model, tmp_path, 5, keep=2)
    assert [c.name for c in run.checkpoints()] == ["step_000000001", "step_000000004", "step_000000005"]


def test_an_older_milestone_keeps_its_weights_without_its_buffer(model: SAC, tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    _save(model, tmp_path, 1, keep=1, milestone=True)
    assert run.checkpoint(1).replay_buffer.is_file()  # the newest: a run resumes from it
    _save(model, tmp_path, 2, keep=1)
    milestone = run.checkpoint(1)
    assert not milestone.replay_buffer.exists() and milestone.weights.is_file()
    state = validate_checkpoint(milestone.path, RUN_ID)  # still intact: its state lists the weights only
    assert set(state["files"]) == {"weights.pth"} and state["milestone"] is True
    fresh = _sac(seed=5)
    load_checkpoint(fresh, milestone, state, replay_buffer=False)  # what hytl-eval and hytl-explain do
    assert fresh.num_timesteps == model.num_timesteps
    with pytest.raises(CheckpointError, match="has no replay buffer"):
        load_checkpoint(fresh, milestone, state)  # resuming from it is refused, and said
    _rewrite_state(run.checkpoint(2), milestone=True)
    _flip_byte(run.checkpoint(2).state)  # a damaged milestone keeps its buffer and its bad checksum
    _save(model, tmp_path, 3, keep=1)
    assert run.checkpoint(2).replay_buffer.is_file()
    with pytest.raises(CheckpointError, match=r"checksum|corrupt"):
        validate_checkpoint(run.checkpoint(2).path, RUN_ID)


def test_a_checkpoint_is_named_by_its_name_its_step_count_or_a_round_step_count(
    model: SAC, tmp_path: Path
) -> None:
    run = RunFolder(tmp_path)
    for steps in (5003, 10012, 15001):
        _save(model, tmp_path, steps, keep=5)
    for name in ("step_000010012", "10012", " step_000010012", str(run.checkpoint(10012).path)):
        assert checkpoint_for(run, name, interval=5000).name == "step_000010012", name
    # a round count names the checkpoint written once the run reached it, within one interval
    assert checkpoint_for(run, "10000", interval=5000).name == "step_000010012"
    assert checkpoint_for(run, "5000", interval=5000).name == "step_000005003"
    for missing in ("20000", "step_000010000", "7", "latest"):
        with pytest.raises(RunError) as error:
            checkpoint_for(run, missing, interval=5000 if missing != "7" else 10)
        assert "step_000005003, step_000010012, step_000015001" in str(error.value)


def test_a_missing_or_escaping_pointer_falls_back_to_a_scan(model: SAC, tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    with pytest.raises(CheckpointError, match="has no checkpoint"):
        newest_intact(run)[0]
    _save(model, tmp_path, 100)
    newest = _save(model, tmp_path, 200)
    for pointer in ('{"checkpoint": "../../elsewhere"}', "{not json", None):
        if pointer is None:
            run.latest_pointer.unlink()
        else:
            run.latest_pointer.write_text(pointer)
        assert newest_intact(run, RUN_ID)[0] == newest


def test_leftovers_of_a_killed_write_are_removed(model: SAC, tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    _save(model, tmp_path, 100)
    (run.checkpoints_dir / ".step_000000200.partial").mkdir()
    (tmp_path / ".tmp_final_model.zip").write_bytes(b"half")
    (tmp_path / ".tmp_config.json").write_text("{")
    assert newest_intact(run)[0].name == "step_000000100"
    assert len(remove_staging(run)) == 3
    assert sorted(path.name for path in run.checkpoints_dir.iterdir()) == ["latest.json", "step_000000100"]


def test_saving_twice_at_the_same_step_keeps_the_checkpoint(model: SAC, tmp_path: Path) -> None:
    first = _save(model, tmp_path, 300)
    written = first.weights.stat().st_mtime_ns
    assert _save(model, tmp_path, 300) == first
    assert first.weights.stat().st_mtime_ns == written  # not deleted and rewritten


def _foreign_weights(checkpoint, edit) -> None:
    """Replace a checkpoint's weights by an edited copy of them (checksums recomputed)."""
    payload = th.load(checkpoint.weights, weights_only=True)
    edit(payload)
    th.save(payload, checkpoint.weights)
    _rewrite_state(checkpoint)


@pytest.mark.parametrize(
    "edit,reason",
    [
        (lambda p: p.pop("variables"), "not a table of parameters and variables"),
        (lambda p: p["parameters"].pop("critic.optimizer"), "it holds"),
        (lambda p: p["parameters"]["policy"].popitem(), "policy: other tensors than the model's"),
        (
            lambda p: p["parameters"]["policy"].update(
                {k: th.zeros(7) for k in list(p["parameters"]["policy"])[:1]}
            ),
            "is not a tensor of shape",
        ),
        (lambda p: p["parameters"]["actor.optimizer"]["param_groups"][0]["params"].pop(), "parameter groups"),
        (lambda p: p["variables"].update(log_ent_coef=th.zeros(3)), "log_ent_coef is not a tensor of shape"),
        (lambda p: p.update(parameters=[1, 2]), "are not tables"),
    ],
)
def test_weights_that_do_not_fit_are_damage_and_the_older_checkpoint_is_used(
    model: SAC, tmp_path: Path, edit, reason
) -> None:
    older = _save(model, tmp_path, 100)
    newest = _save(model, tmp_path, 200)
    _foreign_weights(newest, edit)
    skipped = []
    fresh = _sac()
    found, _ = newest_intact(
        tmp_path,
        RUN_ID,
        on_skip=lambda c, error: skipped.append(str(error)),
        load=lambda c, state: load_checkpoint(fresh, c, state),
    )
    assert found == older
    assert len(skipped) == 1 and "does not hold this model's weights" in skipped[0] and reason in skipped[0]


def test_a_bug_while_loading_propagates_and_no_checkpoint_is_skipped(
    model: SAC, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _save(model, tmp_path, 100)
    _save(model, tmp_path, 200)

    def broken(self, *args, **kwargs):
        raise AttributeError("a bug in set_parameters")

    monkeypatch.setattr(SAC, "set_parameters", broken)
    skipped = []
    fresh = _sac()
    with pytest.raises(AttributeError, match="a bug in set_parameters"):
        newest_intact(
            tmp_path,
            RUN_ID,
            on_skip=lambda c, error: skipped.append(c.name),
            load=lambda c, state: load_checkpoint(fresh, c, state),
        )
    assert skipped == []


@pytest.mark.slow
def test_the_waypoint_planners_baseline_window_survives_a_resume(make_env) -> None:
    from stable_baselines3.common.logger import configure

    from hytl_sb3.presets import make_model

    small = {"net_arch": (16, 16), "batch_size": 16, "learning_starts": 10, "n_waypoints": 2}
    small["transformer_kwargs"] = {"d_model": 8, "n_heads": 2, "n_layers": 1, "dim_feedforward": 16}
    model = make_model("hytl", make_env(), seed=0, low_level_steps_per_gradient_step=None, **small)
    model.set_logger(configure(None, []))
    model.learn(40)  # one-call episodes: the planner trains on each and its baseline window fills
    rollout = model._waypoint_rollout
    assert len(rollout.statistics()["planner_returns"]) >= 20
    state = training_state(model)
    resumed = make_model("hytl", make_env(), seed=1, low_level_steps_per_gradient_step=None, **small)
    restore_training_state(resumed, json.loads(json.dumps(state)))
    assert resumed._waypoint_rollout.statistics() == rollout.statistics()
    assert resumed._waypoint_rollout.return_baseline == pytest.approx(rollout.return_baseline)
    assert rollout.return_baseline != 0.0  # a fresh window's baseline, which a resume used to start from
