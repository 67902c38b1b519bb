"""The packages' layers: no module imports a layer above its own (read from the source, not run).

The layers are the drawing of ``docs/architecture.md``, lowest first; a module may import its own
layer and those below. The package roots (``hytl_sb3``, ``hytl_envs``) are not ranked: any import
of a submodule runs them anyway, and they only re-export.
"""

from __future__ import annotations

import ast
import fnmatch
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: hytl_sb3's layers, lowest first, by subpackage or module (``runs`` covers ``runs.*``).
SB3_LAYERS = (
    ("config", "metrics", "rl_zoo"),
    ("task_representation",),
    ("waypoint_planning",),
    ("hybrid_sac",),
    ("presets",),
    ("runs",),
    ("analysis",),
    ("sweep",),
    ("cli",),
)
#: hytl_envs's layers, lowest first, by module path below ``hytl_envs``: a name covers its
#: submodules (``simulation`` covers ``simulation.arm``), a pattern the modules it matches, and
#: the longest match wins (``tasks`` is the package of TaskSpec and TASKS, ``tasks.*`` a task).
ENVS_LAYERS = (
    ("ltl", "primitives", "validation", "logs"),
    ("tasks", "tasks.common", "tasks.docstring", "simulation", "actions", "wrappers", "registration"),
    ("env",),
    ("tasks.*", "scripted", "video", "console"),
)
LAYERS = {"hytl_sb3": SB3_LAYERS, "hytl_envs": ENVS_LAYERS}


def _modules(package: str) -> Iterator[tuple[str, Path]]:
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        yield ".".join(parts[:-1] if parts[-1] == "__init__" else parts), path


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            if node.module in ("hytl_sb3", "hytl_envs"):  # `from hytl_sb3 import X` imports hytl_sb3.X
                names.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def _rank(module: str, package: str) -> int | None:
    """The layer of ``module`` in ``package`` (``None`` for the package root or another package)."""
    parts = module.split(".")
    if parts[0] != package or len(parts) < 2:
        return None
    path = ".".join(parts[1:])
    best: tuple[int, int] | None = None  # (length of the match, layer)
    for rank, layer in enumerate(LAYERS[package]):
        for name in layer:
            if "*" in name:
                matched = fnmatch.fnmatch(path, name)
            else:
                matched = path == name or path.startswith(f"{name}.")
            if matched and (best is None or len(name.replace("*", "")) > best[0]):
                best = (len(name.replace("*", "")), rank)
    if best is None:
        raise AssertionError(f"{module} is in no layer of {package}: place it in the architecture")
    return best[1]


@pytest.mark.parametrize("module,path", list(_modules("hytl_sb3")), ids=lambda value: str(value))
def test_hytl_sb3_never_imports_upward(module: str, path: Path) -> None:
    _check_layers(module, path, "hytl_sb3")


@pytest.mark.parametrize("module,path", list(_modules("hytl_envs")), ids=lambda value: str(value))
def test_hytl_envs_never_imports_upward(module: str, path: Path) -> None:
    _check_layers(module, path, "hytl_envs")


def _check_layers(module: str, path: Path, package: str) -> None:
    own = _rank(module, package)
    if own is None:  # the package's __init__ re-exports
        return
    for imported in _imports(path):
        rank = _rank(imported, package)
        assert rank is None or rank <= own, f"{module} (layer {own}) imports {imported} (layer {rank})"


def test_the_layers_are_those_of_the_drawing() -> None:
    """Spot checks of the ranks, so that a wrong table cannot pass by ranking everything alike."""
    envs = {name: _rank(f"hytl_envs.{name}", "hytl_envs") for name in (
        "ltl.progression", "primitives", "tasks", "tasks.common", "simulation.arm", "env", "tasks.lift",
        "scripted", "video",
    )}  # fmt: skip
    assert envs == {
        "ltl.progression": 0,
        "primitives": 0,
        "tasks": 1,
        "tasks.common": 1,
        "simulation.arm": 1,
        "env": 2,
        "tasks.lift": 3,
        "scripted": 3,
        "video": 3,
    }
    assert _rank("hytl_envs", "hytl_envs") is None and _rank("hytl_sb3.cli.train", "hytl_sb3") == 8
    with pytest.raises(AssertionError, match="in no layer"):
        _rank("hytl_envs.new_module", "hytl_envs")


@pytest.mark.parametrize("module,path", list(_modules("hytl_envs")), ids=lambda value: str(value))
def test_hytl_envs_imports_no_learning_library(module: str, path: Path) -> None:
    for imported in _imports(path):
        top = imported.split(".")[0]
        assert top not in ("hytl_sb3", "torch", "stable_baselines3", "sb3_contrib"), (
            f"{module} imports {imported}"
        )
        if module.startswith("hytl_envs.ltl"):
            assert top != "robosuite" and not (
                imported.startswith("hytl_envs") and not imported.startswith("hytl_envs.ltl")
            ), f"the LTL layer ({module}) imports {imported}"
