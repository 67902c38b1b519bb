"""hytl-sweep on a two-node Ray cluster (``ray.cluster_utils.Cluster``, on this machine) losing a node.

Two trials of one CPU each on a head and a worker node of one CPU each, so each node runs one. Once
the worker's trial has written its first checkpoint the worker node is removed: its Ray worker
dies, its training process receives SIGTERM (``PR_SET_PDEATHSIG``), checkpoints and exits. With a
retry left, Ray resubmits the lost task, which runs on a replacement node and resumes from that
checkpoint (waiting for the old training process to let go of the run folder's lock); without one, the trial fails with Ray's ``NodeDiedError`` while the other finishes.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hytl_sb3.runs.checkpoints import newest_intact

pytestmark = pytest.mark.ray  # a real Ray: see pyproject.toml's markers

GRID = """
methods = ["maple"]
tasks = ["HyTL-Lift-v0"]
seeds = 2
cpus_per_trial = 1

[train]
steps = 3000                   # long enough that the node goes (seconds) while its trial trains
eval_every = 3000
checkpoint_every = 100
eval_episodes = 1
learning_starts = 10
batch_size = 32
buffer_size = 5000
net_arch = [32, 32]
"""
TRIALS = [f"HyTL-Lift-v0/maple/seed_{seed}" for seed in (0, 1)]


def _parent(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def training_processes(sweep_dir: Path) -> dict[int, str]:
    """``python -m hytl_sb3.runs SPEC.json`` processes of this sweep folder: pid → trial name."""
    found = {}
    for entry in Path("/proc").iterdir():
        try:
            command = (entry / "cmdline").read_bytes().decode(errors="replace").rstrip("\0").split("\0")
        except OSError:  # not a process, or gone
            continue
        if "hytl_sb3.runs" in command and command[-1].startswith(str(sweep_dir)):
            found[int(entry.name)] = Path(command[-1]).stem.replace("__", "/")
    return found


def node_of(pid: int, raylets: dict[int, Any]) -> Any:
    """The cluster node whose raylet is an ancestor of ``pid`` (a Ray worker's child), or ``None``."""
    ancestor = pid
    while ancestor > 1:
        if ancestor in raylets:
            return raylets[ancestor]
        try:
            ancestor = _parent(ancestor)
        except OSError:  # gone meanwhile
            return None
    return None


@pytest.fixture
def cluster() -> Iterator[Any]:
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 1, "include_dashboard": False},
        enable_token_auth=False,
    )
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        yield cluster
    finally:
        cluster.shutdown()


def _raylets(cluster: Any) -> dict[int, Any]:
    return {node.all_processes["raylet"][0].process.pid: node for node in cluster.list_all_nodes()}


def lose_a_node(cluster: Any, tmp_path: Path, retries: int, replace: bool) -> dict[str, Any]:
    """Run the grid on ``cluster``; remove its worker node once that node's trial has checkpointed.

    :param replace: add a node at once (the retry may start while the removed node's training
        process still writes its checkpoint)
    :return: the sweep's ``output`` and exit ``code``, the ``lost`` trial and the low-level steps of
        its checkpoint when its node went (``checkpointed``), and the ``nodes_used`` by the trials
    """
    (tmp_path / "grid.toml").write_text(GRID)
    out = tmp_path / "sweep"
    (worker,) = cluster.worker_nodes
    command = [sys.executable, "-m", "hytl_sb3.cli.sweep", str(tmp_path / "grid.toml"), "--out", str(out)]
    sweep = subprocess.Popen(
        [*command, "--address", cluster.address, "--retries", str(retries)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        raylets, nodes_used = _raylets(cluster), set()
        lost: tuple[int, str] | None = None  # the training process on the worker, and its trial
        deadline = time.time() + 120
        while lost is None:
            assert sweep.poll() is None, sweep.communicate()[0]
            assert time.time() < deadline, "no checkpoint on the worker node within 120 s"
            for pid, name in training_processes(out).items():
                node = node_of(pid, raylets)
                if node is not None:
                    nodes_used.add(node)
                if node is worker and (out / name / "checkpoints" / "latest.json").is_file():
                    lost = pid, name
            time.sleep(0.2)
        checkpointed = newest_intact(out / lost[1])[1]["low_level_steps"]
        cluster.remove_node(worker)
        if replace:  # the head's one CPU is taken by the other trial: a retry waits for this node
            cluster.add_node(num_cpus=1)
        deadline = time.time() + 30
        while Path(f"/proc/{lost[0]}").exists():  # SIGTERM from its dead parent: checkpoint, exit
            assert time.time() < deadline, "the removed node's training process outlived it by 30 s"
            time.sleep(0.1)
        output, _ = sweep.communicate(timeout=150)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
        leftover = training_processes(out)
        for pid in leftover:
            os.kill(pid, signal.SIGKILL)
    assert not leftover, f"training processes left running: {leftover}"
    assert nodes_used == {cluster.head_node, worker}, "the trials did not run on both nodes"
    log = (out / "logs" / f"{lost[1].replace('/', '__')}.log").read_text()
    assert "SIGTERM received, checkpointing" in log  # the training process outlived its node by a checkpoint
    return {
        "out": out,
        "output": output,
        "code": sweep.returncode,
        "lost": lost[1],
        "log": log,
        "checkpointed": checkpointed,
    }


def _trials(out: Path) -> dict[str, dict[str, str]]:
    return {row["trial"]: row for row in csv.DictReader((out / "trials.csv").open())}


def test_trial_on_a_removed_node_is_retried_from_its_checkpoint(cluster: Any, tmp_path: Path) -> None:
    sweep = lose_a_node(cluster, tmp_path, retries=1, replace=True)
    out, lost = sweep["out"], sweep["lost"]
    assert sweep["code"] == 0, sweep["output"]
    assert "the node it was running on is dead" in sweep["output"]  # Ray's own account of the retry
    assert "(resumable): " in sweep["log"].split("SIGTERM received, checkpointing")[1]
    resumed = json.loads((out / lost / "config.json").read_text())["resumed"]
    assert len(resumed) == 1 and resumed[0]["from_low_level_steps"] >= sweep["checkpointed"] > 0
    for name in TRIALS:
        assert (out / name / "final_model.zip").is_file()
        assert newest_intact(out / name)[1]["low_level_steps"] >= 3000
    (row,) = csv.DictReader((out / "summary.csv").open())
    assert (row["runs_finished"], row["runs"]) == ("2", "2")
    assert row["steps_to_90pct"] == "" or int(row["steps_to_90pct"]) > 0  # blank: the curve never rose
    assert {(name, row["status"], row["error"]) for name, row in _trials(out).items()} == {
        (name, "finished", "") for name in TRIALS
    }


def test_trial_whose_node_dies_without_retries_left_fails_with_rays_reason(
    cluster: Any, tmp_path: Path
) -> None:
    sweep = lose_a_node(cluster, tmp_path, retries=0, replace=False)
    out, lost = sweep["out"], sweep["lost"]
    assert sweep["code"] == 1, sweep["output"]
    trials = _trials(out)
    assert trials[lost]["status"] == "failed"
    assert trials[lost]["error"].startswith(
        "NodeDiedError: Task failed because the node it was running on is dead or unavailable."
    )
    assert f"{lost} FAILED: NodeDiedError: Task failed because" in sweep["output"]
    assert int(trials[lost]["low_level_steps"]) >= sweep["checkpointed"]  # where a rerun resumes
    (finished,) = set(TRIALS) - {lost}
    assert (trials[finished]["status"], trials[finished]["error"]) == ("finished", "")
