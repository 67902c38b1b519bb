"""``scripts/bench_learning.py --report``: the benchmark's figure and table from run folders."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import matplotlib.image

SCRIPT = Path(__file__).parents[2] / "scripts" / "bench_learning.py"
FIELDS = ["low_level_steps", "primitive_calls", "success_rate", "mean_return", "mean_step_reward"]


def _run_folder(path: Path, success: list[float], elapsed: float) -> None:
    path.mkdir(parents=True)
    with (path / "evaluations.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(FIELDS)
        for index, rate in enumerate(success, start=1):
            writer.writerow([5000 * index, 500 * index, rate, 100 * rate, 5.0 * rate])
    (path / "logs" / "session_0").mkdir(parents=True)
    (path / "logs" / "session_0" / "progress.csv").write_text(
        f"time/time_elapsed\n{elapsed / 2}\n{elapsed}\n"
    )


def test_report_tables_every_run_folder_with_its_variant(tmp_path: Path) -> None:
    task = tmp_path / "runs" / "HyTL-Lift-v0"
    _run_folder(task / "hytl-seed0", [0.0, 0.6, 0.9, 1.0], elapsed=600)
    _run_folder(task / "hytl-seed1", [0.0, 0.0, 0.5, 0.7], elapsed=1200)
    _run_folder(task / "hytl-no-guidance-seed0", [0.2, 1.0, 1.0, 1.0], elapsed=60)
    docs = tmp_path / "docs"
    subprocess.run(
        [sys.executable, str(SCRIPT), "--report", "--tasks", "HyTL-Lift-v0", "--out", str(tmp_path / "runs"),
         "--docs", str(docs)],
        check=True,
    )  # fmt: skip
    table = (docs / "learning_results.md").read_text().splitlines()
    rows = {line.split(" | ")[1]: line for line in table[2:]}
    assert set(rows) == {"hytl", "hytl-no-guidance"}
    assert (
        "| 0, 1 | 20000, 20000 | 0.6, 0.9, 1.0; 0.0, 0.5, 0.7 | 10000, 15000 | 15000, not reached |"
        in rows["hytl"]
    )
    assert "| 1.00, 0.70 | 10 min, 20 min |" in rows["hytl"]  # mean_step_reward / 5, time_elapsed
    assert (docs / "HyTL-Lift-v0-hytl-no-guidance-seed0.csv").read_text() == (
        task / "hytl-no-guidance-seed0" / "evaluations.csv"
    ).read_text()
    image = matplotlib.image.imread(docs / "learning_curves.png")
    assert image.shape[0] > 200 and image.shape[1] > 200 and image.std() > 0.01  # drawn, not blank
