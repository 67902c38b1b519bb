"""The README's table of the tasks is the registry's (:data:`hytl_envs.tasks.TASKS`); the full
pages, generated from the code, are in ``docs/environments``. The main job's table of what to
expect is its committed runs'."""

from __future__ import annotations

import csv
import re
from pathlib import Path

from hytl_envs.tasks import TASKS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: A row of the README's task table: | `id` | `p`, `q` | `formula` |
ROW = re.compile(r"^\| `(HyTL-[\w-]+)` \| (.+?) \| `(.+)` \|$", re.MULTILINE)


def test_the_readme_lists_every_task_with_its_propositions_and_default_formula() -> None:
    rows = {
        env_id: (tuple(re.findall(r"`(\w+)`", propositions)), formula)
        for env_id, propositions, formula in ROW.findall(README.read_text())
    }
    assert rows == {env_id: (task.propositions, task.default_ltl) for env_id, task in TASKS.items()}


def test_the_main_jobs_table_of_what_to_expect_is_the_committed_runs() -> None:
    """The getting-started table quotes the evaluations of the main job's committed CSVs, seed by
    seed at every step it names, so it cannot drift from the runs it describes."""
    page = (ROOT / "docs" / "getting-started.md").read_text()
    section = page[page.index("## The main job") :]
    header = re.search(r"^\| low-level steps \|(.+)\|$", section, re.MULTILINE)
    row = re.search(r"^\| evaluation success, seeds 0, 1, 2, 3, 4 \|(.+)\|$", section, re.MULTILINE)
    assert header and row
    steps = [int(cell.strip().removesuffix("k")) * 1000 for cell in header.group(1).split("|")]
    quoted = [[float(value) for value in cell.split(",")] for cell in row.group(1).split("|")]
    for seed in range(5):
        path = ROOT / "docs" / "learning" / "lift-main-job-wp" / f"HyTL-Lift-v0-hytl-seed{seed}.csv"
        with path.open() as file:
            rows = list(csv.DictReader(file))
        by_step = {round(int(r["low_level_steps"]), -4): float(r["success_rate"]) for r in rows}
        assert [values[seed] for values in quoted] == [by_step[step] for step in steps], seed
