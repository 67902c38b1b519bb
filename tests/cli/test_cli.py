"""End-to-end tests of hytl-train, hytl-eval, hytl-explain and hytl-plot on HyTL-Lift-v0 (tiny budgets)."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from hytl_envs.primitives import PRIMITIVE_NAMES
from hytl_sb3.cli import evaluate, explain, plot
from hytl_sb3.cli.common import UsageError
from hytl_sb3.cli.train import train
from hytl_sb3.runs import RunError, RunFolder
from hytl_sb3.runs.checkpoints import newest_intact

#: A short Lift run of the maple preset.
LIFT_SHORT = ["--env", "HyTL-Lift-v0", "--algo", "maple", "--steps", "40", "--eval-every", "40"]


def _train(tmp: Path, algo: str, seed: int, tiny: list[str], steps: int = 200) -> Path:
    out = tmp / f"{algo}-{seed}"
    arguments = ["--env", "HyTL-Lift-v0", "--algo", algo, "--steps", str(steps), "--seed", str(seed)]
    arguments += ["--env-kwarg", "horizon=60"]  # evaluation episodes of 60 low-level steps, not 150
    train([*arguments, "--out", str(out), "--eval-every", "100", "--checkpoint-every", "100", *tiny])
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, tiny: list[str]) -> dict[tuple[str, int], Path]:
    tmp = tmp_path_factory.mktemp("runs")
    return {(algo, seed): _train(tmp, algo, seed, tiny) for algo in ("hytl", "maple") for seed in (0, 1)}


def _image_size(path: Path) -> tuple[int, int]:
    assert path.stat().st_size > 2000
    image = matplotlib.image.imread(path)
    assert image.std() > 0.01  # not a blank picture
    return image.shape[1], image.shape[0]


def test_train_writes_the_run_folder(runs: dict[tuple[str, int], Path]) -> None:
    run = runs[("hytl", 0)]
    config = json.loads((run / "config.json").read_text())
    assert config["env_id"] == "HyTL-Lift-v0" and config["algo"] == "hytl" and config["seed"] == 0
    assert config["preset"]["batch_size"] == 32 and config["preset"]["use_waypoints"] is True
    assert {"stable-baselines3", "robosuite", "mujoco", "torch", "hytl"} <= set(config["versions"])
    assert (run / "final_model.zip").is_file()
    state = newest_intact(run)[1]
    assert state["counters"]["low_level_steps"] >= 200
    assert 0 < state["counters"]["primitive_calls"] <= state["counters"]["low_level_steps"]

    with (run / "logs" / "session_0" / "progress.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    keys = set(rows[0])
    expected = {
        "rollout/success_rate",
        "rollout/ep_rew_mean",
        "rollout/ep_low_level_steps_mean",
        "rollout/calls_atomic",
        "time/low_level_steps",
        "time/primitive_calls",
        "train/critic_loss",
        "train/actor_loss",
        "train/ent_coef_discrete",
        "train/ent_coef_continuous",
        "train/planner_loss",
        "rollout/r_way",
        "eval/success_rate",
        "eval/mean_step_reward",
    }
    assert expected <= keys
    assert list((run / "logs" / "session_0").glob("events.out.tfevents.*"))
    evaluations = list(csv.DictReader((run / "evaluations.csv").open()))
    assert [int(row["low_level_steps"]) >= 100 for row in evaluations] == [True] * len(evaluations)
    assert len(evaluations) >= 2


def test_train_refuses_bad_options_at_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hytl_sb3.cli.train import main

    cases = [
        (["--env", "HyTL-Nope-v0", "--algo", "hytl", "--steps", "10"], "valid ids: HyTL-Lift-v0"),
        (["--env", "HyTL-Lift-v0", "--algo", "dqn", "--steps", "10"], "valid presets: sac, maple"),
        (
            ["--env", "HyTL-Lift-v0", "--algo", "hytl", "--steps", "10", "--learnin-rate", "1"],
            "--learning-rate",
        ),
        (
            ["--env", "HyTL-Lift-v0", "--algo", "hytl", "--steps", "10", "--batch-size", "big"],
            "expected an integer",
        ),
    ]
    for arguments, fragment in cases:
        started = time.perf_counter()
        with pytest.raises(SystemExit) as exit_info:
            main([*arguments, "--out", str(tmp_path / "never")])
        assert exit_info.value.code == 2
        assert fragment in capsys.readouterr().err
        assert time.perf_counter() - started < 2.0  # fails before building anything
    assert not (tmp_path / "never").exists()


@pytest.mark.slow
def test_interrupted_run_keeps_its_checkpoint_and_resumes(tmp_path: Path, tiny: list[str]) -> None:
    out = tmp_path / "interrupted"
    command = [sys.executable, "-m", "hytl_sb3.cli.train", "--env", "HyTL-Lift-v0", "--algo", "maple"]
    command += ["--steps", "100000", "--seed", "3", "--out", str(out), "--checkpoint-every", "60"]
    command += ["--eval-every", "100000", *tiny]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (out / "checkpoints" / "latest.json").exists():
            assert process.poll() is None, process.communicate()
            assert time.time() < deadline, "no checkpoint within 120 s"
            time.sleep(0.2)
        time.sleep(1.0)
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "continue with: hytl-train --resume" in stderr
    interrupted_state = newest_intact(out)[1]
    interrupted = interrupted_state["counters"]
    assert 0 < interrupted["low_level_steps"] < 100000
    assert not (out / "final_model.zip").exists()

    budget = interrupted["low_level_steps"] + 120
    train(["--resume", str(out), "--steps", str(budget), "--no-progress"])
    resumed_state = newest_intact(out)[1]
    resumed = resumed_state["counters"]
    # SB3's own step count and the replay buffer continue too (not restarted from zero)
    assert resumed_state["model"]["num_timesteps"] == interrupted_state["model"]["num_timesteps"] + (
        resumed["primitive_calls"] - interrupted["primitive_calls"]
    )
    with np.load(newest_intact(out)[0].replay_buffer, allow_pickle=False) as buffer:
        assert len(buffer["rewards"]) == resumed["primitive_calls"]  # no transition lost
    assert resumed["low_level_steps"] >= budget
    assert resumed["primitive_calls"] > interrupted["primitive_calls"]
    assert resumed["episodes"] >= interrupted["episodes"]
    assert (out / "logs" / "session_1" / "progress.csv").is_file()
    assert (out / "final_model.zip").is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["steps"] == budget and config["seed"] == 3


def test_resume_of_a_foreign_folder_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hytl_sb3.cli.train import main

    with pytest.raises(SystemExit):
        main(["--resume", str(tmp_path)])
    assert "is not a run folder of hytl-train" in capsys.readouterr().err
    (tmp_path / "config.json").write_text("{}")
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "latest.json").write_text('{"checkpoint": "step_000000001"}')
    (tmp_path / "checkpoints" / "step_000000001").mkdir()
    with pytest.raises(SystemExit):
        main(["--resume", str(tmp_path)])
    assert "cannot resume" in capsys.readouterr().err


def _first_checkpoint_steps(run: Path) -> str:
    return str(int(min(path.name for path in (run / "checkpoints").glob("step_*")).split("_")[1]))


def test_eval_writes_json_and_sketch(runs: dict[tuple[str, int], Path], tmp_path: Path) -> None:
    early = _first_checkpoint_steps(runs[("hytl", 0)])
    report = evaluate.run(
        [str(runs[("hytl", 0)]), "--episodes", "2", "--out", str(tmp_path), "--checkpoint", early]
    )
    written = json.loads((tmp_path / "eval.json").read_text())
    assert written["episodes"] == 2 == len(written["episodes_detail"])
    for key in ("success_rate", "mean_return", "mean_low_level_steps", "compositionality"):
        assert key in written
    successful = [episode["sketch"] for episode in written["episodes_detail"] if episode["success"]]
    if len(successful) < 2:  # compositionality compares successful episodes only
        assert written["compositionality"] is None and np.isnan(report["compositionality"])  # null in JSON
    else:
        assert 0.0 <= written["compositionality"] <= 1.0
    assert written["episodes_detail"][0]["waypoints"] is not None  # hytl plans waypoints
    assert report["model"].endswith(f"step_{int(early):09d}")
    width, height = _image_size(tmp_path / "action_sketch.png")
    assert width > height
    assert written["deterministic"] is True


def test_eval_samples_the_policy_with_stochastic_and_repeats_with_its_seed(
    runs: dict[tuple[str, int], Path], tmp_path: Path
) -> None:
    run = str(runs[("maple", 0)])
    deterministic = evaluate.run([run, "--episodes", "2", "--out", str(tmp_path / "d")])
    first = evaluate.run([run, "--episodes", "2", "--out", str(tmp_path / "s1"), "--stochastic"])
    again = evaluate.run([run, "--episodes", "2", "--out", str(tmp_path / "s2"), "--stochastic"])
    assert json.loads((tmp_path / "s1" / "eval.json").read_text())["deterministic"] is False

    def calls(report: dict) -> list[list[str]]:
        return [episode["primitives"] for episode in report["episodes_detail"]]

    def returns(report: dict) -> list[float]:
        return [episode["return"] for episode in report["episodes_detail"]]

    assert calls(first) == calls(again) and returns(first) == returns(again)  # seeded draws
    assert returns(first) != returns(deterministic)  # sampled parameters move the arm elsewhere


def test_explain_writes_the_heatmap(runs: dict[tuple[str, int], Path], tmp_path: Path) -> None:
    out = tmp_path / "attcat.png"
    early = _first_checkpoint_steps(runs[("hytl", 0)])
    results = explain.run([str(runs[("hytl", 0)]), "--out", str(out), "--early-checkpoint", early])
    assert set(results) == {"early", "final"}
    assert results["early"]["low_level_steps"] == int(early)
    final_steps = newest_intact(runs[("hytl", 0)])[1]["low_level_steps"]
    assert json.loads(out.with_suffix(".json").read_text())["final"]["low_level_steps"] == final_steps
    assert explain.panel_title("final", results["final"]).startswith(f"final model, step {final_steps:,}\n")
    assert results["final"]["tokens"] == ["eventually", "and", "cube_grasped", "eventually", "cube_lifted"]
    assert results["final"]["scores"].shape == (1, 5)
    width, height = _image_size(out)
    assert width > 400 and height > 100
    with pytest.raises(ValueError, match="without the LTL Transformer"):
        explain.run([str(runs[("maple", 0)]), "--out", str(tmp_path / "x.png")])


def test_plot_draws_two_presets_and_two_seeds(runs: dict[tuple[str, int], Path], tmp_path: Path) -> None:
    out = tmp_path / "figure.png"
    rows = plot.run([*(str(path) for path in runs.values()), "--out", str(out)])
    assert {(row["method"], row["runs"]) for row in rows} == {("hytl", 2), ("maple", 2)}
    assert all(row["task"] == "HyTL-Lift-v0" for row in rows)
    _image_size(out)
    assert "| HyTL-Lift-v0 | hytl | 2 |" in out.with_suffix(".md").read_text()
    assert "compositionality across seeds" in out.with_suffix(".md").read_text()
    table = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert {"success_mean", "success_std", "y", "compositionality", "compositionality_seeds"} <= set(table[0])
    evaluated = {
        step for path in runs.values() for step in RunFolder(path).read_evaluations()["low_level_steps"]
    }
    for row in table:  # an evaluation's step, or blank where the curve never rises
        assert row["steps_to_90pct"] == "" or int(row["steps_to_90pct"]) in evaluated
    raw = plot.run([*(str(path) for path in runs.values()), "--out", str(tmp_path / "raw.png"), "--y", "raw"])
    assert {row["y"] for row in raw} == {"raw"}
    assert "final mean reward per primitive call" in (tmp_path / "raw.md").read_text()
    # a folder holding runs (a sweep folder, say) is searched for them; files in it are passed over
    parent = next(iter(runs.values())).parent
    (parent / "summary.csv").write_text("not a run\n")
    again = plot.run([str(parent), str(parent / "summary.csv"), "--out", str(tmp_path / "again.png")])
    assert [row["method"] for row in again] == [row["method"] for row in rows]
    assert (tmp_path / "again.md").read_text() == out.with_suffix(".md").read_text()
    # the per-run curves, named as docs/learning names them
    plot.run(
        [
            *(str(path) for path in runs.values()),
            "--out",
            str(tmp_path / "c.png"),
            "--csv-dir",
            str(tmp_path / "csv"),
        ]
    )
    names = sorted(path.name for path in (tmp_path / "csv").iterdir())
    assert names == [
        f"HyTL-Lift-v0-{algo}-seed{seed}{suffix}"
        for algo in ("hytl", "maple")
        for seed in (0, 1)
        for suffix in (".csv", ".sketches.json")
    ]
    sketches = RunFolder(runs[("hytl", 0)]).evaluation_sketches_file
    assert (tmp_path / "csv" / "HyTL-Lift-v0-hytl-seed0.sketches.json").read_bytes() == sketches.read_bytes()
    source = RunFolder(runs[("maple", 1)]).evaluations_file
    assert (tmp_path / "csv" / "HyTL-Lift-v0-maple-seed1.csv").read_bytes() == source.read_bytes()
    # the exported files are inputs too: without the run folders, the same curves and table
    from_csv = tmp_path / "from_csv.png"
    plot.run([str(tmp_path / "csv"), "--out", str(from_csv), "--csv-dir", str(tmp_path / "csv")])
    assert from_csv.with_suffix(".md").read_text() == out.with_suffix(".md").read_text()
    copy = tmp_path / "copy"
    shutil.copytree(runs[("hytl", 0)], copy)
    with pytest.raises(UsageError, match="are both HyTL-Lift-v0-hytl-seed0; pass only one"):
        plot.run(
            [
                str(runs[("hytl", 0)]),
                str(copy),
                "--out",
                str(tmp_path / "d.png"),
                "--csv-dir",
                str(tmp_path / "x"),
            ]
        )


def test_q_bias_compares_the_critic_with_the_return_that_followed(runs, tmp_path, capsys) -> None:
    from file_modules import load_file

    q_bias = load_file(Path(__file__).parents[2] / "scripts" / "q_bias.py", "q_bias")
    rewards = np.array([[1.0, 0.0], [2.0, 5.0], [3.0, 1.0]])  # two env columns; rows in stored order
    dones = np.array([[0, 0], [1, 0], [0, 1]])
    returns, ended = q_bias.returns_that_followed(rewards, dones, gamma=0.5)
    np.testing.assert_allclose(returns, [[2.0, 2.75], [2.0, 5.5], [3.0, 1.0]])
    assert ended.tolist() == [[True, True], [True, True], [False, True]]  # the last row's episode goes on
    # Column 0's first episode is cut by a time limit: its last 2 calls' rate (1.5) held forever,
    # discounted by the calls to the cut; column 1's episode terminated, so it has no tail.
    timeouts = np.array([[0, 0], [1, 0], [0, 0]])
    tails = q_bias.time_limit_tails(rewards, dones, timeouts, gamma=0.5, tail_calls=2)
    np.testing.assert_allclose(tails, [[0.25 * 3.0, 0.0], [0.5 * 3.0, 0.0], [0.0, 0.0]])

    run = runs[("maple", 0)]
    result = q_bias.q_bias(run, None, transitions=5)
    assert result["transitions"] == 5 and np.isfinite([result["q"], result["return"], result["gap"]]).all()
    assert result["gap"] == pytest.approx(result["q"] - result["return"])
    assert result["gap_with_tail"] == pytest.approx(result["q"] - result["return_with_tail"])
    assert 0.0 <= result["time_limit_share"] <= 1.0
    parts = result["by_primitive"]
    assert set(parts) <= {"reach", "grasp", "push", "release", "atomic"}
    assert sum(part["share"] for part in parts.values()) == pytest.approx(1.0)
    assert sum(part["share"] * part["q"] for part in parts.values()) == pytest.approx(result["q"], rel=1e-5)
    assert result["bootstrap_time_limits"] is True  # SB3's default: the tail applies
    table = tmp_path / "tables" / "q_bias.csv"  # its folder is made
    for _ in range(2):  # appended: one header, then a row per call
        assert q_bias.main([str(run), "--transitions", "5", "--csv", str(table)]) == 0
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 2 and rows[0]["run"] == str(run) and rows[0]["checkpoint"] == result["checkpoint"]
    assert float(rows[0]["q"]) == pytest.approx(result["q"], abs=1e-3)
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    early = _first_checkpoint_steps(copy)
    (copy / "checkpoints" / f"step_{int(early):09d}" / "replay_buffer.npz").unlink()
    assert q_bias.main([str(copy), "--checkpoint", early]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "replay_buffer.npz" in err and err.count("\n") == 1


def test_probe_grasp_aim_tells_the_inputs_that_move_the_aim(runs, tmp_path, capsys) -> None:
    import torch as th
    from file_modules import load_file

    from hytl_sb3.runs.envs import make_vec_env
    from hytl_sb3.runs.models import load_run_model, read_run

    probe = load_file(Path(__file__).parents[2] / "scripts" / "probe_grasp_aim.py", "probe_grasp_aim")
    hytl, maple = runs[("hytl", 0)], runs[("maple", 0)]
    result = probe.probe_run(maple, None, None, rows=10)
    assert result["states"] == 10 and 0.0 <= result["inside_share"] <= 1.0
    assert result["moved"]["ltl"] == 0.0  # maple does not read the formula
    assert result["moved"]["objects"] > 0.0 and "waypoint_r2" not in result

    early = _first_checkpoint_steps(hytl)
    newest = probe.probe_run(hytl, None, None, rows=10)
    older = probe.probe_run(hytl, None, early, rows=10)
    assert newest["moved"]["waypoint"] > 0.0  # hytl reads its waypoint
    assert older["checkpoint"] == newest["checkpoint"] and older["weights"] == f"step_{int(early):09d}"
    assert older["median_error"].tolist() != newest["median_error"].tolist()
    # Two runs on the same states: maple's networks on hytl's states (the waypoint dropped), not
    # the other way round (maple's states have no waypoint).
    crossed = probe.probe_run(maple, None, None, rows=10, states_of=hytl)
    assert crossed["checkpoint"] == newest["checkpoint"] and "waypoint" not in crossed["moved"]
    with pytest.raises(RunError, match="lack waypoint"):
        probe.probe_run(hytl, None, None, rows=10, states_of=maple)

    # R²: a waypoint that is the object's position tells all of it, a shuffled one nothing.
    options, preset, run_id = read_run(RunFolder(hytl))[1:]
    env = make_vec_env(options.env, preset, 1, None, dict(options.env_kwargs), "dummy")
    policy = load_run_model(RunFolder(hytl), env, recorded=(options, preset, run_id))[0].policy
    env.close()
    state = th.rand(200, *policy.observation_space["state"].shape)
    observations = {
        "state": state,
        "ltl": th.as_tensor(np.tile(policy.observation_space["ltl"].sample(), (200, 1))),
        "waypoint": state[:, probe.FIRST_OBJECT_POS].clone(),
    }
    np.testing.assert_allclose(probe.probe_aim(policy, observations)["waypoint_r2"], 1.0, atol=1e-9)
    observations["waypoint"] = observations["waypoint"][th.randperm(200)]
    assert (probe.probe_aim(policy, observations)["waypoint_r2"] < 0.2).all()

    # The groups of states: the first call (time left 1, with a time feature), then the others by
    # whether the first object rests; each group's choice shares are those of the mode of π_k.
    observations["state"][:100, probe.FIRST_OBJECT_POS.start + 2] = 0.82  # resting
    observations["state"][100:, probe.FIRST_OBJECT_POS.start + 2] = 0.95  # lifted
    observations["state"][:, -1] = 0.5
    observations["state"][:20, -1] = 1.0  # the first call of an episode, the object resting
    groups = probe.probe_aim(policy, observations, lifted_z=0.84, time_feature=True)["groups"]
    assert [groups[name]["share"] for name in probe.GROUPS] == [0.1, 0.4, 0.5]
    without_time = probe.probe_aim(policy, observations, lifted_z=0.84)["groups"]
    assert [without_time[name]["share"] for name in probe.GROUPS] == [0.0, 0.5, 0.5]
    assert without_time["first"]["choice"] == {} and np.isnan(without_time["first"]["q_gap"])
    allowed = [
        name for name, ok in zip(PRIMITIVE_NAMES, policy.actor.allowed_mask.tolist(), strict=True) if ok
    ]
    with th.no_grad():
        features = policy.extract_features(observations, policy.features_extractor)
        mode = policy.actor.heads(features)[0].masked_fill(~policy.actor.allowed_mask, -1e9).argmax(1)
    for name, rows in (("first", slice(0, 20)), ("resting", slice(20, 100)), ("lifted", slice(100, 200))):
        assert list(groups[name]["choice"]) == allowed
        expected = {k: float((mode[rows] == PRIMITIVE_NAMES.index(k)).float().mean()) for k in allowed}
        assert groups[name]["choice"] == pytest.approx(expected)
    nothing_lifted = probe.probe_aim(policy, observations, lifted_z=10.0)
    assert nothing_lifted["groups"]["resting"]["inside_share"] == nothing_lifted["inside_share"]

    copy = tmp_path / "run"
    shutil.copytree(hytl, copy)
    (copy / "checkpoints" / f"step_{int(early):09d}" / "replay_buffer.npz").unlink(missing_ok=True)
    assert probe.main([str(copy), "--checkpoint", early]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "replay_buffer.npz" in err and err.count("\n") == 1
    table = tmp_path / "tables" / "aim.csv"  # its folder is made
    series = ["--weights", early, newest["weights"], "--csv", str(table)]
    assert probe.main([str(hytl), "--rows", "10", *series]) == 0
    out = capsys.readouterr().out
    assert out.count("inside the grasp box") == 2 and "from the waypoint" in out and "Q(grasp, aim)" in out
    with table.open() as handle:
        rows = list(csv.DictReader(handle))
    assert [row["weights"] for row in rows] == [f"step_{int(early):09d}", newest["weights"]]
    assert {"inside_share", "moved_by_waypoint_cm", "moved_by_objects_cm", "q_gap"} <= set(rows[0])


def test_console_scripts_are_installed(capsys: pytest.CaptureFixture[str]) -> None:
    # Every script is on PATH and its entry point prints its usage; one of them is also run as a
    # process (each start imports torch and robosuite: seconds, so not all four).
    scripts = {entry.name: entry for entry in importlib.metadata.entry_points(group="console_scripts")}
    for name in ("hytl-train", "hytl-eval", "hytl-explain", "hytl-plot"):
        assert shutil.which(name), f"{name} is not on PATH"
        with pytest.raises(SystemExit) as exit_info:
            scripts[name].load()(["--help"])
        assert exit_info.value.code == 0 and f"usage: {name}" in capsys.readouterr().out
    result = subprocess.run(["hytl-eval", "--help"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and "usage: hytl-eval" in result.stdout, result.stderr


@pytest.mark.slow
def test_eval_renders_a_captioned_gif_at_the_control_rate(tmp_path: Path, tiny: list[str]) -> None:
    from PIL import Image

    out = tmp_path / "short"  # 12-step episodes keep the rendering short
    train(
        [
            *LIFT_SHORT,
            "--out",
            str(out),
            "--env-kwarg",
            "horizon=12",
            "--env-kwarg",
            "render_size=[96, 96]",
            *tiny,
        ]
    )
    video = tmp_path / "episode.gif"
    evaluate.run([str(out), "--episodes", "1", "--out", str(tmp_path / "eval"), "--video", str(video)])
    with Image.open(video) as image:  # the render, scaled up to 256 wide, above its caption band
        assert image.size[0] == 256 and image.size[1] > 256
        steps = json.loads((tmp_path / "eval" / "eval.json").read_text())["episodes_detail"][0][
            "low_level_steps"
        ]
        # a frame per low-level step and the reset's; not the vector env's reset after the episode
        assert image.n_frames == steps + 1
        assert image.info["duration"] == 100  # 10 fps
    with pytest.raises(UsageError, match=r"ffmpeg|gif"):
        evaluate.run(
            [str(out), "--episodes", "1", "--out", str(tmp_path / "e"), "--video", str(tmp_path / "x.avi")]
        )
    # --frames renders without a video: the chosen steps of each episode, a row per episode.
    report = evaluate.run(
        [
            str(out),
            "--episodes",
            "2",
            "--out",
            str(tmp_path / "f"),
            "--frames",
            "0,1,-1",
            "--frame-width",
            "96",
        ]
    )
    with Image.open(tmp_path / "f" / "frames.png") as image:
        width, height = image.size
    assert width == 3 * 96 + 2 * 4 and height > 2 * 96
    assert len(report["episodes_detail"]) == 2 and not list((tmp_path / "f").glob("*.gif"))
    with pytest.raises(SystemExit):
        evaluate.run([str(out), "--out", str(tmp_path / "g"), "--frames", "0,last"])
    with pytest.raises(UsageError, match="at least 64 pixels"):
        evaluate.run([str(out), "--out", str(tmp_path / "g"), "--frames", "0", "--frame-width", "8"])


def test_config_file_sets_options_and_preset_fields(tmp_path: Path) -> None:
    from hytl_sb3.cli.common import UsageError
    from hytl_sb3.cli.train import resolve

    (tmp_path / "run.toml").write_text("steps = 500\nseed = 4\nbatch_size = 64\nnet_arch = [32, 32]\n")
    (tmp_path / "run.yaml").write_text("algo: maple\nlearning_rate: 0.001\n")
    options, overrides, _ = resolve(
        ["--env", "HyTL-Lift-v0", "--algo", "hytl", "--config", str(tmp_path / "run.toml")]
    )
    assert (options.steps, options.seed) == (500, 4)
    assert overrides == {"batch_size": 64, "net_arch": [32, 32]}
    options, overrides, _ = resolve(
        ["--env", "HyTL-Lift-v0", "--config", str(tmp_path / "run.yaml"), "--learning-rate", "0.01"]
    )
    assert options.algo == "maple"
    assert overrides == {"learning_rate": "0.01"}  # the command line wins
    (tmp_path / "bad.yaml").write_text("batch_sise: 64\n")
    with pytest.raises(UsageError, match=r"unknown option.*--batch-sise.*valid options:.*--batch-size"):
        resolve(["--env", "HyTL-Lift-v0", "--config", str(tmp_path / "bad.yaml")])


def test_env_kwargs_are_read_by_the_types_the_env_declares() -> None:
    from hytl_sb3.cli.train import resolve

    given = {
        "terminate_on_success": ("true", True),
        "fast": ("no", False),
        "horizon": ("60", 60),
        "reward_phi": ("1e3", 1000.0),
        "render_size": ("[240, 320]", (240, 320)),
        "seed": ("none", None),
        "robot": ("Panda", "Panda"),
        "ltl": ("F cube_grasped", "F cube_grasped"),
    }
    arguments = ["--env", "HyTL-Lift-v0", "--algo", "maple", "--steps", "60"]
    for name, (text, _) in given.items():
        arguments += ["--env-kwarg", f"{name}={text}"]
    options, _, _ = resolve(arguments)
    assert options.env_kwargs == {name: value for name, (_, value) in given.items()}
    for name, value in options.env_kwargs.items():
        assert type(value) is type(given[name][1]), name
    options, _, _ = resolve([*arguments[:6], "--env-kwarg", "render_size=48,64"])
    assert options.env_kwargs == {"render_size": (48, 64)}


@pytest.mark.parametrize(
    ("kwarg", "message"),
    [
        (
            "terminate_on_success=maybe",
            "--env-kwarg terminate_on_success: expected true or false, got 'maybe'",
        ),
        ("fast=2", "--env-kwarg fast: expected true or false, got '2'"),
        ("reward_phi=abc", "--env-kwarg reward_phi: expected a number, got 'abc'"),
        ("horizon=1.5", "--env-kwarg horizon: expected an integer, got '1.5'"),
        ("action_space=box", "--env-kwarg action_space: 'box' is not one of ['hybrid', 'flat']"),
        ("ltll=F a", "--env-kwarg: HyTL-Lift-v0 takes no argument 'ltll'; valid: ltl, reward_phi,"),
    ],
)
def test_a_wrongly_typed_env_kwarg_is_one_error_line_and_exit_2(
    kwarg: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hytl_sb3.cli.train import main

    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main([*LIFT_SHORT, "--out", str(out), "--env-kwarg", kwarg])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {message}") and err.count("\n") == 1, err
    assert not out.exists()


def test_profile_sets_learning_fields_under_the_command_line(tmp_path: Path, tiny: list[str]) -> None:
    from hytl_sb3.presets import PROFILES

    out = tmp_path / "cpu"
    arguments = ["--env", "HyTL-Lift-v0", "--algo", "maple", "--profile", "cpu", "--steps", "150"]
    train([*arguments, "--out", str(out), "--eval-every", "150", *tiny])
    config = json.loads((out / "config.json").read_text())
    assert config["profile"] == "cpu"
    preset = config["preset"]
    assert preset["batch_size"] == 32  # the command line wins over the profile
    for name in ("low_level_steps_per_gradient_step", "entropy_switch_steps", "learning_rate", "tau"):
        assert preset[name] == PROFILES["cpu"][name], name
    with pytest.raises(SystemExit):
        train([*arguments[:-4], "--profile", "laptop", "--steps", "150", "--out", str(tmp_path / "x")])


@pytest.mark.slow
def test_two_subprocess_envs_train_a_real_task_and_resume(tmp_path: Path, tiny: list[str]) -> None:
    # Asking a SubprocVecEnv worker for an attribute its env lacks kills the worker: make_model
    # and HybridSAC.load must ask the real envs only for what they have.
    out = tmp_path / "stack"
    arguments = ["--env", "HyTL-Stack-v0", "--algo", "hytl", "--n-envs", "2", "--vec-env", "subproc"]
    arguments += ["--env-kwarg", "horizon=60"]  # short episodes: several end, evaluations are quick
    train([*arguments, "--steps", "200", "--out", str(out), "--eval-every", "200", *tiny])
    assert newest_intact(out)[1]["counters"]["low_level_steps"] >= 200
    train(["--resume", str(out), "--steps", "400", "--no-progress"])
    state = newest_intact(out)[1]
    assert state["counters"]["low_level_steps"] >= 400 and state["counters"]["episodes"] >= 2
    assert json.loads((out / "config.json").read_text())["n_envs"] == 2


def test_resume_refuses_configuration_changes_and_drops_later_evaluations(tmp_path: Path) -> None:
    from hytl_sb3.cli.common import UsageError
    from hytl_sb3.runs import RunFolder

    with pytest.raises(UsageError, match=r"drop --seed, --batch-size"):
        train(["--resume", str(tmp_path), "--seed", "2", "--batch-size", "64"])
    evaluations = tmp_path / "evaluations.csv"
    evaluations.write_text("low_level_steps,success_rate\n100,0.0\n200,0.5\n300,1.0\n")
    RunFolder(tmp_path).truncate_evaluations(200)
    assert evaluations.read_text().splitlines() == ["low_level_steps,success_rate", "100,0.0", "200,0.5"]
