"""The README's table of the tasks is the registry's (:data:`hytl_envs.tasks.TASKS`); the full
pages, generated from the code, are in ``docs/environments``."""

from __future__ import annotations

import re
from pathlib import Path

from hytl_envs.tasks import TASKS

README = Path(__file__).resolve().parents[1] / "README.md"
#: A row of the README's task table: | `id` | `p`, `q` | `formula` |
ROW = re.compile(r"^\| `(HyTL-[\w-]+)` \| (.+?) \| `(.+)` \|$", re.MULTILINE)


def test_the_readme_lists_every_task_with_its_propositions_and_default_formula() -> None:
    rows = {
        env_id: (tuple(re.findall(r"`(\w+)`", propositions)), formula)
        for env_id, propositions, formula in ROW.findall(README.read_text())
    }
    assert rows == {env_id: (task.propositions, task.default_ltl) for env_id, task in TASKS.items()}
