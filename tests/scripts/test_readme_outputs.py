"""The README's commands write their outputs where git ignores them (``runs/``, ``sweeps/``)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: The options of the README's commands that name a file or folder the command writes.
OUTPUT = re.compile(r"--(?:out|video) ([\w./*-]+)")


def test_every_output_of_a_readme_command_is_ignored_by_git() -> None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    outputs = sorted(
        {path for path in OUTPUT.findall((ROOT / "README.md").read_text()) if not path.startswith("/")}
    )
    assert "runs/stack.mp4" in outputs and len(outputs) >= 8
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *outputs], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    assert sorted(ignored) == outputs  # a demo that writes into the repository shows up in `git status`
