"""Import a script or an example that is a file, not a module of the installed packages, or
read the code of a docs page.

``tests/`` is on ``sys.path`` because its ``conftest.py`` is (pytest's default import mode), so a
test module imports this as ``from file_modules import load_file``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType


def load_file(path: Path, name: str) -> ModuleType:
    """Execute ``path`` as a module called ``name`` (registered in ``sys.modules``, so that
    dataclasses and pickling inside it find their module) and return it."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path} as a module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def markdown_blocks(path: Path, language: str = "python") -> list[str]:
    """The fenced ``language`` blocks of a Markdown page, in page order: a page's code as a test
    runs it, so that a docs page and its test cannot drift apart."""
    blocks, block, inside = [], [], False
    for line in path.read_text().splitlines():
        if not inside and line.strip() == f"```{language}":
            inside, block = True, []
        elif inside and line.strip() == "```":
            inside = False
            blocks.append("\n".join(block) + "\n")
        elif inside:
            block.append(line)
    if inside:
        raise ValueError(f"{path}: a ```{language} block is not closed")
    return blocks


def load_code(code: str, directory: Path, name: str) -> ModuleType:
    """Run ``code`` as the module ``name`` from a file in ``directory`` (:func:`load_file`: its
    classes pickle, as a script's do)."""
    path = directory / f"{name}.py"
    path.write_text(code)
    return load_file(path, name)
