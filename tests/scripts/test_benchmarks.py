"""Every benchmark script, run on a tiny budget: it finishes, did the work it timed, and its
figures are plausible (positive, finite, ratios that agree with the rates they divide)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from file_modules import load_file

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
NUMBER = r"([0-9]+(?:\.[0-9]+)?)"


def run_script(name: str, *argv: str) -> str:
    result = subprocess.run(
        [sys.executable, str(SCRIPTS / name), *argv], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


def figures(pattern: str, text: str) -> list[float]:
    match = re.search(pattern, text)
    assert match is not None, f"{pattern!r} not in:\n{text}"
    return [float(value) for value in match.groups()]


def load_script(name: str) -> ModuleType:
    return load_file(SCRIPTS / f"{name}.py", f"scripts_{name}")


def test_bench_ltl_times_the_progression_it_checks() -> None:
    out = run_script("bench_ltl.py", "--conjuncts", "40", "--rounds", "2")
    median, fastest = figures(rf"median {NUMBER} s, fastest {NUMBER} s over 2 rounds", out)
    assert 0 < fastest <= median < 5
    assert figures(rf"formula size {NUMBER} -> {NUMBER} tokens", out) == [239, 179]  # 40 · 6 − 1, 20 advanced


@pytest.mark.slow
def test_bench_train_takes_every_gradient_step_it_times() -> None:
    out = run_script(
        "bench_train.py", "--steps", "2", "--rounds", "1", "--batch-size", "16", "--transitions", "64"
    )
    assert "n_updates advanced by 2" in out
    rates = {
        name: figures(rf"{label}\s*:\s*{NUMBER} gradient steps/s", out)[0]
        for name, label in (("hytl", "hytl preset"), ("maple", "maple preset"), ("sac", "plain SB3 SAC"))
    }
    # Real gradient steps at batch 16 on tiny data: tens to thousands per second, never the
    # 10^5 of a call that took none.
    assert all(0 < rate < 20_000 for rate in rates.values()), rates
    ratio = figures(rf"ratio hytl/sac\s*:\s*{NUMBER}", out)[0]
    assert ratio == pytest.approx(rates["hytl"] / rates["sac"], rel=0.05)
    assert 0.1 < figures(rf"1e6 transitions .*: {NUMBER} GB", out)[0] < 1.0


def test_bench_train_fails_loudly_when_a_model_takes_no_step() -> None:
    bench_train = load_script("bench_train")
    from stable_baselines3.common.logger import configure

    from hytl_sb3.presets import make_model

    model = make_model("maple", bench_train.LiftShapedEnv(), buffer_size=64, batch_size=16, seed=0)
    model.set_logger(configure(None, []))
    bench_train.fill(model.replay_buffer, 64, __import__("numpy").random.default_rng(0))
    # With the presets' update ratio and no low-level steps collected, train() takes no step.
    with pytest.raises(bench_train.NoWorkDone, match="took 0 gradient steps"):
        bench_train.train_checked(model, 3, 16)


@pytest.mark.slow
def test_bench_predict_prints_hytl_beside_maple() -> None:
    out = run_script("bench_predict.py", "--calls", "3", "--rounds", "1", "--episodes", "1", "--threads", "1")
    hytl, maple, ratio = figures(
        rf"predict \(1 obs\), hytl vs maple: hytl {NUMBER} ms, maple {NUMBER} ms, ratio {NUMBER}", out
    )
    assert 0 < hytl < 1000 and 0 < maple < 1000 and ratio == pytest.approx(hytl / maple, rel=0.05)
    # the last table: one column per thread count, the same medians
    assert "medians by torch threads:   1 thread" in out
    assert figures(rf"hytl \(ms\):\s+{NUMBER}\n", out) == [hytl]
    assert figures(rf"hytl / maple:\s+{NUMBER}\n", out) == [ratio]
    # the baseline encodes the formula at every call, the cache once
    assert "encoder calls per round: 3 vs 1" in out.splitlines()[2]
    assert "outputs identical with and without the cache: yes" in out


@pytest.mark.slow
def test_bench_physics_steps_all_three_sides() -> None:
    out = run_script("bench_physics.py", "--steps", "5", "--repeats", "1")
    stock, fast, raw = (
        figures(rf"{label}\s*:\s*{NUMBER} steps/s", out)[0]
        for label in ("stock env.step", "FastController", "raw mj_step")
    )
    assert min(stock, fast, raw) > 0
    assert figures(rf"fast / stock\s*:\s*{NUMBER}x", out)[0] == pytest.approx(fast / stock, rel=0.05)


@pytest.mark.slow
def test_bench_env_steps_the_hytl_and_stock_envs() -> None:
    out = run_script(
        "bench_env.py", "--steps", "10", "--resets", "1", "--tasks", "HyTL-Lift-v0", "--vec-seconds", "0"
    )
    row = figures(rf"HyTL-Lift-v0\s+50\s+{NUMBER}\s+{NUMBER}\s+{NUMBER}\s+{NUMBER}x", out)
    hytl, stock, raw, ratio = row
    assert min(hytl, stock, raw) > 0 and ratio == pytest.approx(hytl / stock, rel=0.05)


@pytest.mark.slow
def test_bench_env_with_no_task_runs_the_vector_comparison_alone() -> None:
    out = run_script("bench_env.py", "--tasks", "--vec-seconds", "0.4", "--workers", "1")
    assert "task " not in out and "low-level control steps/s" not in out  # no empty table
    assert re.search(rf"one env {NUMBER}, SubprocVecEnv\(1\) {NUMBER}", out), out
    nothing = subprocess.run(
        [sys.executable, str(SCRIPTS / "bench_env.py"), "--tasks", "--vec-seconds", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert nothing.returncode == 2 and nothing.stderr.startswith("error: nothing to benchmark")


@pytest.mark.slow
def test_fingerprint_is_reproducible_and_sees_a_change_of_behaviour(monkeypatch) -> None:
    fingerprint = load_script("fingerprint")
    first = fingerprint.fingerprint("maple", "cpu", 45, 2)
    assert first == fingerprint.fingerprint("maple", "cpu", 45, 2)
    assert re.fullmatch(r"maple [0-9a-f]{16} [0-9a-f]{16} 45 \d+ [0-9a-f]{16} \(0\.97, 0\.25\)", first)
    # One more primitive call learned is a different fingerprint (at least the stored rows differ).
    assert fingerprint.fingerprint("maple", "cpu", 46, 2).split()[1:3] != first.split()[1:3]
