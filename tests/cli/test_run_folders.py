"""Run folders the tools can trust: one writer, no code from a file, clear errors, nothing lost."""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.base_class import BaseAlgorithm

from hytl_sb3.cli import evaluate
from hytl_sb3.cli.train import main as train_main
from hytl_sb3.cli.train import train
from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.runs import RunFolder
from hytl_sb3.runs.checkpoints import checkpoint_for, validate_checkpoint

LIFT = ["--env", "HyTL-Lift-v0", "--algo", "maple", "--seed", "0"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory, tiny: list[str]) -> Path:
    """A finished run with checkpoints every 60 steps, a milestone every 200, the newest 2 kept."""
    out = tmp_path_factory.mktemp("trusted") / "lift"
    options = ["--steps", "400", "--eval-every", "400", "--checkpoint-every", "60", "--keep-every", "200"]
    train([*LIFT, *options, "--out", str(out), *tiny])
    return out


def _error(capsys: pytest.CaptureFixture[str], *argv: str, tool=train_main) -> str:
    with pytest.raises(SystemExit) as exit_info:
        tool(list(argv))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err  # one line, no traceback
    return err


def test_every_checkpoint_holds_every_transition_and_milestones_stay(finished: Path) -> None:
    run = RunFolder(finished)
    names = [checkpoint.name for checkpoint in run.checkpoints()]
    steps = [int(name.split("_")[1]) for name in names]
    assert any(200 <= step < 260 for step in steps) and steps[-1] >= 400  # a milestone, the final one
    resumable = run.checkpoints()[-2:]  # the newest --keep-checkpoints; the milestone has weights only
    assert all(not checkpoint.replay_buffer.exists() for checkpoint in run.checkpoints()[:-2])
    for checkpoint in resumable:
        counters = validate_checkpoint(checkpoint.path)["counters"]
        with np.load(checkpoint.replay_buffer, allow_pickle=False) as buffer:
            assert len(buffer["rewards"]) == counters["primitive_calls"], checkpoint.name
    assert json.loads(run.config_file.read_text())["run_id"]


def test_resuming_a_missing_folder_is_one_line_and_creates_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "does-not-exist"
    err = _error(capsys, "--resume", str(missing))
    assert err.startswith(f"error: cannot resume: '{missing}' is not a run folder of hytl-train")
    assert not missing.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    _error(capsys, "--resume", str(empty))
    assert list(empty.iterdir()) == []  # no lock file left behind


def test_resuming_a_finished_run_says_it_is_complete_and_how_to_extend_it(
    finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def files() -> dict[Path, int]:  # all but the lock, which names the last holder
        return {p: p.stat().st_mtime_ns for p in finished.rglob("*") if p.is_file() and p.name != ".lock"}

    before = files()
    train(["--resume", str(finished)])
    out = capsys.readouterr().out
    assert f"hytl-train: {finished} is complete: " in out and "budget of 400" in out
    assert f"hytl-train --resume {finished} --steps 800" in out
    assert files() == before  # no new session, checkpoint or configuration


def test_a_resume_names_its_checkpoint_and_step(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "extended"
    shutil.copytree(finished, run)
    newest = RunFolder(run).checkpoints()[-1]
    train(["--resume", str(run), "--steps", str(newest.low_level_steps + 20), "--no-progress"])
    line = (
        f"hytl-train: resuming {run} from checkpoint {newest.name} "
        f"(low-level step {newest.low_level_steps} of a budget of {newest.low_level_steps + 20})"
    )
    assert line in capsys.readouterr().out.splitlines()


@pytest.mark.slow
def test_by_default_a_milestone_is_kept_at_every_tenth_of_the_budget(tmp_path: Path, tiny: list[str]) -> None:
    out = tmp_path / "defaults"
    train([*LIFT, "--steps", "300", "--eval-every", "300", "--out", str(out), *tiny])  # default checkpoints
    steps = [checkpoint.low_level_steps for checkpoint in RunFolder(out).checkpoints()]
    assert len(steps) == 10 and all(30 * k <= step < 30 * k + 30 for k, step in enumerate(steps, 1))
    # hytl-explain --early-checkpoint 150 on this run: the checkpoint written once it reached 150
    assert checkpoint_for(RunFolder(out), "150", interval=30).low_level_steps == steps[4]


def test_a_second_writer_exits_at_once_naming_the_holder(
    finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from hytl_sb3.runs import RunFolder\n"
         f"with RunFolder({str(finished)!r}).lock():\n    print('locked', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        err = _error(capsys, "--resume", str(finished), "--steps", "500")
        assert f"PID {holder.pid}" in err and "another process" in err
        err = _error(capsys, *LIFT, "--steps", "100", "--out", str(finished), "--overwrite")
        assert f"PID {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()
    newest = RunFolder(finished).checkpoints()[-1]
    assert validate_checkpoint(newest.path)["counters"]["low_level_steps"] < 500


def test_tools_never_read_the_zip_files(finished: Path, tmp_path: Path) -> None:
    run = tmp_path / "copied"
    shutil.copytree(finished, run)
    marker = tmp_path / "code-ran"
    hostile = base64.b64encode(pickle.dumps(_TouchOnUnpickle(marker))).decode()
    with zipfile.ZipFile(run / "final_model.zip", "w") as archive:  # SB3's data entry, cloudpickled
        archive.writestr("data", json.dumps({"policy_class": {":serialized:": hostile}}))
    with pytest.raises(Exception):  # noqa: B017 (the file is hostile: SB3's loader runs it)
        HybridSAC.load(run / "final_model.zip")
    assert marker.exists()  # so the file would run code if a tool loaded it
    marker.unlink()
    report = evaluate.run([str(run), "--episodes", "1", "--out", str(tmp_path / "eval")])
    assert report["model"].endswith(RunFolder(run).checkpoints()[-1].name)
    assert not marker.exists()


class _TouchOnUnpickle:
    """Unpickling it creates a file: proof that code from a file ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_damaged_newest_checkpoint_is_skipped_and_said(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "damaged"
    shutil.copytree(finished, run)
    newest, older = RunFolder(run).checkpoints()[-1], RunFolder(run).checkpoints()[-2]
    data = bytearray(newest.weights.read_bytes())
    data[100] ^= 0xFF
    newest.weights.write_bytes(bytes(data))
    report = evaluate.run([str(run), "--episodes", "1", "--out", str(tmp_path / "eval")])
    assert report["model"].endswith(older.name)
    err = capsys.readouterr().err
    assert f"hytl-eval: skipped checkpoint {newest.name}: " in err and "SHA-256" in err


def test_a_bug_while_loading_shows_its_traceback_and_no_checkpoint_is_called_damaged(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    run = tmp_path / "intact"
    shutil.copytree(finished, run)
    config = (run / "config.json").read_bytes()

    def broken(self, *args, **kwargs):
        raise AttributeError("injected into set_parameters")

    monkeypatch.setattr(BaseAlgorithm, "set_parameters", broken)
    for tool, argv in (
        (evaluate.main, [str(run), "--episodes", "1", "--out", str(tmp_path / "eval")]),
        (train_main, ["--resume", str(run), "--steps", "800"]),
    ):
        # Raised out of the console entry point, which prints it with its traceback (exit status 1).
        with pytest.raises(AttributeError, match="injected into set_parameters"):
            tool(argv)
        err = capsys.readouterr().err
        assert "skipped checkpoint" not in err and "does not hold" not in err and "error:" not in err
    assert (run / "config.json").read_bytes() == config
    assert len(RunFolder(run).checkpoints()) == len(RunFolder(finished).checkpoints())


@pytest.mark.slow
def test_the_console_entry_point_prints_a_bug_with_its_traceback(finished: Path, tmp_path: Path) -> None:
    code = (
        "import sys; from stable_baselines3.common.base_class import BaseAlgorithm\n"
        "def broken(self, *args, **kwargs): raise AttributeError('injected into set_parameters')\n"
        "BaseAlgorithm.set_parameters = broken\n"
        "from hytl_sb3.cli.evaluate import main; main(sys.argv[1:])"
    )
    argv = [str(finished), "--episodes", "1", "--out", str(tmp_path / "eval")]
    result = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True)
    assert result.returncode == 1, result.stderr
    assert "Traceback (most recent call last)" in result.stderr
    assert result.stderr.rstrip().endswith("AttributeError: injected into set_parameters")
    assert "skipped checkpoint" not in result.stderr and "does not hold" not in result.stderr


@pytest.mark.parametrize(
    "content,message",
    [
        (b"\x89PNG\r\n\x00\xff", "config.json is corrupt"),
        (b"[1, 2, 3]", "no table of options"),
        (
            b'{"env_id": "HyTL-Lift-v0", "run_id": "x", "algo": "maple", "n_envs": "two"}',
            "n_envs: expected an integer",
        ),
        (b'{"env_id": "this:HyTL-Lift-v0", "run_id": "x", "algo": "maple", "steps": 10}', "unknown env id"),
        (b'{"env_id": "HyTL-Lift-v0", "run_id": "x", "algo": "maple", "steps": 10}', "no preset table"),
        (b'{"env_id": "HyTL-Lift-v0", "algo": "maple", "steps": 500}', "config.json has no run_id"),
    ],
)
def test_a_malformed_config_is_one_line_and_left_as_it_was(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, message: str
) -> None:
    run = tmp_path / "bad"
    shutil.copytree(finished, run)
    (run / "config.json").write_bytes(content)
    assert message in _error(capsys, "--resume", str(run), "--steps", "800")
    assert (run / "config.json").read_bytes() == content
    assert message in _error(
        capsys, str(run), "--episodes", "1", "--out", str(tmp_path / "e"), tool=evaluate.main
    )
    assert "this" not in sys.modules  # gymnasium never imported a module named by the file


@pytest.mark.slow
def test_a_failed_set_up_leaves_nothing_and_overwrite_replaces_a_run_without_checkpoint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], tiny: list[str]
) -> None:
    out = tmp_path / "setup"
    for kwarg, message in (
        ("reward_phi=.nan", "cannot make HyTL-Lift-v0"),
        ("not_an_argument=1", "HyTL-Lift-v0 takes no argument 'not_an_argument'; valid: ltl, reward_phi,"),
    ):
        err = _error(capsys, *LIFT, "--steps", "60", "--out", str(out), "--env-kwarg", kwarg, *tiny)
        assert message in err
        assert not out.exists()
    train([*LIFT, "--steps", "60", "--out", str(out), "--env-kwarg", "reward_phi=1e3", *tiny])
    assert json.loads((out / "config.json").read_text())["env_kwargs"] == {"reward_phi": 1000.0}
    assert "already holds a run" in _error(capsys, *LIFT, "--steps", "60", "--out", str(out), *tiny)
    assert "holds checkpoints" in _error(
        capsys, *LIFT, "--steps", "60", "--out", str(out), "--overwrite", *tiny
    )
    shutil.rmtree(out / "checkpoints")
    train([*LIFT, "--steps", "60", "--seed", "1", "--out", str(out), "--overwrite", *tiny])
    assert json.loads((out / "config.json").read_text())["seed"] == 1


def test_counts_below_one_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], tiny: list[str]
) -> None:
    for option in ("--keep-checkpoints", "--keep-every", "--checkpoint-every"):
        err = _error(capsys, *LIFT, "--steps", "60", "--out", str(tmp_path / "x"), option, "-1", *tiny)
        assert f"{option} must be positive, got -1" in err
    assert not (tmp_path / "x").exists()
