"""The declared Python range is the one CI tests: every version it admits runs this suite."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from packaging.specifiers import SpecifierSet

PYPROJECT = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())


def test_requires_python_admits_only_the_tested_version() -> None:
    declared = SpecifierSet(PYPROJECT["project"]["requires-python"])
    tested = f"{sys.version_info.major}.{sys.version_info.minor}"
    admitted = [f"3.{minor}" for minor in range(8, 16) if declared.contains(f"3.{minor}.0")]
    assert admitted == [tested]
    assert f"Programming Language :: Python :: {tested}" in PYPROJECT["project"]["classifiers"]
    assert PYPROJECT["tool"]["ruff"]["target-version"] == f"py3{sys.version_info.minor}"


def test_the_config_reader_runs_on_the_declared_version(tmp_path: Path) -> None:
    from hytl_sb3.cli.train import resolve

    config = tmp_path / "run.toml"
    config.write_text('env = "HyTL-Stack-v0"\nsteps = 1234\n')
    options, _, _ = resolve(["--config", str(config), "--out", str(tmp_path / "run")])
    assert (options.env, options.steps) == ("HyTL-Stack-v0", 1234)
