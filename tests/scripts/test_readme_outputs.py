"""The commands of the README and of the documentation pages write where git ignores them
(``runs/``, ``sweeps/``), or redraw a file the documentation itself holds (a figure of
``docs/learning``): none leaves an untracked file in the repository for ``git status`` to show."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: The options of the commands that name a file or folder the command writes.
OUTPUT = re.compile(r"--(?:out|video|csv-dir) ([\w./*-]+)")
#: A placeholder in a command's description (``--video FILE.mp4``, ``--csv-dir DIR``).
PLACEHOLDER = re.compile(r"[A-Z_]+(\.\w+)?")


def documented_outputs(page: Path) -> set[str]:
    """The repository paths a page's commands write (absolute and home paths are left out)."""
    paths = OUTPUT.findall(page.read_text())
    return {path for path in paths if not path.startswith("/") and not PLACEHOLDER.fullmatch(path)}


def git(*args: str) -> list[str]:
    """The paths git prints (``check-ignore`` exits 1 when it prints none)."""
    done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode in (0, 1), done.stderr
    return done.stdout.split()


@pytest.fixture(scope="module")
def pages() -> list[Path]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_the_pages_are_read(pages: list[Path]) -> None:
    readme, docs = documented_outputs(pages[0]), set().union(*map(documented_outputs, pages[1:]))
    assert {"runs/lift-hytl", "runs/lift-hytl/eval", "runs/stack.mp4"} <= readme
    assert {"runs/stack-hytl-0/eval/ep.mp4", "sweeps/paper", "docs/learning/lift_comparison.png"} <= docs
    assert "FILE.mp4" not in docs and "DIR" not in docs  # placeholders are no paths


def test_every_output_of_a_documented_command_is_ignored_or_a_file_of_the_docs(pages: list[Path]) -> None:
    outputs = sorted(set().union(*map(documented_outputs, pages)))
    ignored = set(git("check-ignore", "--no-index", *outputs)) if outputs else set()
    redrawn = sorted(path for path in outputs if path not in ignored and path.startswith("docs/"))
    tracked = git("ls-files", "--", *redrawn) if redrawn else []
    # a figure is redrawn in place; a CSV folder (hytl-plot --csv-dir) is tracked through its files
    untracked = [path for path in redrawn if not any(f == path or f.startswith(f"{path}/") for f in tracked)]
    stray = [path for path in outputs if path not in ignored and not path.startswith("docs/")]
    assert stray == []  # a command that writes into the repository shows up in `git status`
    assert untracked == []  # a redraw into docs/ replaces a file the docs hold, never adds one
