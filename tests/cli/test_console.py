"""What a user reads: evaluations as they happen, no robosuite noise, short logs off a terminal."""

from __future__ import annotations

import io
import logging
import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

from hytl_envs.logs import ROBOSUITE_LOGGER, quiet_robosuite, robosuite_is_quiet
from hytl_sb3.runs.callbacks import LowLevelProgressBar


@pytest.mark.slow
def test_a_training_log_reports_each_evaluation_without_robosuite_noise(
    tmp_path: Path, tiny: list[str]
) -> None:
    out = tmp_path / "run"
    command = [sys.executable, "-m", "hytl_sb3.cli.train", "--env", "HyTL-Lift-v0", "--algo", "maple"]
    command += ["--steps", "300", "--eval-every", "150", "--env-kwarg", "horizon=60"]  # short evaluations
    command += ["--out", str(out), *tiny[:-1]]  # with progress
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=True)
    evaluations = [line for line in result.stdout.splitlines() if line.startswith("Eval low_level_steps=")]
    assert len(evaluations) == 2 and "success_rate=" in evaluations[0] and "mean_return=" in evaluations[0]
    assert "[robosuite" not in result.stderr and "\r" not in result.stderr  # not a terminal: plain lines
    assert "low-level steps " in result.stderr and len(result.stderr) < 2000
    evaluate = [sys.executable, "-m", "hytl_sb3.cli.evaluate", str(out), "--episodes", "1"]
    evaluate += ["--out", str(tmp_path / "eval"), "--verbose"]
    verbose = subprocess.run(evaluate, capture_output=True, text=True, timeout=300, check=True)
    assert "[robosuite WARNING]" in verbose.stderr


def test_quiet_robosuite_keeps_errors() -> None:
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    try:
        quiet_robosuite(verbose=False)
        assert robosuite_is_quiet()
        assert not logger.filter(logging.makeLogRecord({"levelno": logging.WARNING, "msg": "macro file"}))
        assert logger.filter(logging.makeLogRecord({"levelno": logging.ERROR, "msg": "broken"}))
        quiet_robosuite(verbose=True)
        assert not robosuite_is_quiet() and logger.filter(logging.makeLogRecord({"levelno": logging.INFO}))
    finally:
        quiet_robosuite(verbose=False)


def test_off_a_terminal_the_progress_is_a_line_per_interval_with_the_recent_rate(monkeypatch) -> None:
    from hytl_sb3.runs import callbacks

    clock = types.SimpleNamespace(now=1000.0)
    monkeypatch.setattr(callbacks.time, "time", lambda: clock.now)
    counter = types.SimpleNamespace(
        budget=1000, low_level_steps=17, primitive_calls=0, episodes=0, success_rate=float("nan")
    )
    evaluation = types.SimpleNamespace(last_summary=None)
    stream = io.StringIO()
    bar = LowLevelProgressBar(counter, evaluation, stream=stream, log_fraction=0.05)  # type: ignore[arg-type]
    bar._on_training_start()
    for steps in range(24, 1001, 7):  # 7 steps a call, each second; 10x slower after half-way
        clock.now += 1.0 if steps < 500 else 10.0
        counter.low_level_steps = steps
        bar._on_step()
    lines = stream.getvalue().splitlines()
    # one line per 5 % (the last multiple, 1000, is not reached by 17 + 7k), none skipped
    assert len(lines) == 19, lines
    reached = [int(line.split()[2].split("/")[0]) for line in lines]
    assert [value // 50 for value in reached] == list(range(1, 20))
    assert lines[0].startswith("low-level steps 52/1000 (5%): episodes 0, success n/a")
    assert lines[0].endswith(", 7 steps/s recently") and lines[-1].endswith(", 1 steps/s recently")
    assert bar.bar is None and "\r" not in stream.getvalue()


def test_offscreen_rendering_imports_triton_before_any_gl_context(monkeypatch, tmp_path: Path) -> None:
    # With a CUDA build of torch, `import triton` after an EGL context exists segfaults: the
    # tools import it first when it is installed (here a stand-in module records the import).
    from hytl_sb3.cli.common import prepare_offscreen_rendering

    (tmp_path / "triton.py").write_text("IMPORTED = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "triton", raising=False)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    prepare_offscreen_rendering()
    assert sys.modules["triton"].IMPORTED and os.environ["MUJOCO_GL"] == "egl"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_bar_stays_whole_when_the_last_call_overruns_the_budget() -> None:
    counter = types.SimpleNamespace(
        budget=100, low_level_steps=0, primitive_calls=0, episodes=0, success_rate=float("nan")
    )
    stream = _Terminal()
    bar = LowLevelProgressBar(counter, types.SimpleNamespace(last_summary=None), stream=stream)  # type: ignore[arg-type]
    bar._on_training_start()
    for steps in (40, 90, 112):  # the last primitive call runs 12 steps past the budget
        counter.low_level_steps = steps
        bar._on_step()
    assert bar.bar is not None and bar.bar.n == bar.bar.total == 112
    bar.bar.refresh()
    last = stream.getvalue().split("\r")[-1]
    assert last.startswith("low-level steps: 100%|") and "112/112" in last, last
    bar._on_training_end()
