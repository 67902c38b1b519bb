"""A trial's attempt, without Ray: it waits for the run folder's lock a previous attempt still holds."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from hytl_sb3.runs import RunFolder
from hytl_sb3.sweep.trial import wait_for_run_lock


def test_attempt_waits_until_the_previous_training_process_lets_go_of_the_run(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "run")
    held, release = threading.Event(), threading.Event()

    def previous_attempt() -> None:  # a training process still writing its checkpoint
        with run.lock():
            held.set()
            release.wait(5)

    holder = threading.Thread(target=previous_attempt)
    holder.start()
    assert held.wait(5)
    threading.Timer(0.6, release.set).start()
    started = time.monotonic()
    wait_for_run_lock(run, timeout=10)
    waited = time.monotonic() - started
    holder.join()
    assert 0.5 < waited < 3


def test_attempt_does_not_wait_for_a_run_nobody_holds(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "new_run")
    started = time.monotonic()
    wait_for_run_lock(run, timeout=10)
    assert time.monotonic() - started < 0.1
    assert not run.path.exists()  # a new trial's folder is left for its training process to create


def test_attempt_gives_up_on_a_holder_that_does_not_let_go(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "run")
    with run.lock():
        started = time.monotonic()
        wait_for_run_lock(run, timeout=0.3)
        assert 0.3 <= time.monotonic() - started < 2
