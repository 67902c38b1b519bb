"""The packages' layers: no module imports a layer above its own (read from the source, not run)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: hytl_sb3's layers, lowest first (see the README's "Architecture"); a module may import its
#: own layer and those below.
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


def _rank(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "hytl_sb3" or len(parts) < 2:
        return None
    for rank, layer in enumerate(SB3_LAYERS):
        if parts[1] in layer:
            return rank
    raise AssertionError(f"{module} is in no layer of SB3_LAYERS: place it in the architecture")


@pytest.mark.parametrize("module,path", list(_modules("hytl_sb3")), ids=lambda value: str(value))
def test_hytl_sb3_never_imports_upward(module: str, path: Path) -> None:
    own = _rank(module)
    if own is None:  # the package's __init__ re-exports HybridSAC
        return
    for imported in _imports(path):
        rank = _rank(imported)
        assert rank is None or rank <= own, f"{module} (layer {own}) imports {imported} (layer {rank})"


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
