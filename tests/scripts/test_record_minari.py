"""``scripts/record_minari.py`` without Minari (its recordings: ``tests/integrations/test_minari.py``)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest
from file_modules import load_file

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "record_minari.py"


def test_default_dataset_ids_name_the_task_and_the_action() -> None:
    module = load_file(SCRIPT, "scripts_record_minari")
    assert module.default_dataset_id("HyTL-Lift-v0") == "hytl/lift/scripted-v0"
    assert module.default_dataset_id("HyTL-NutAssembly-v0") == "hytl/nut-assembly/scripted-v0"
    assert module.default_dataset_id("HyTL-PegInsertion-Flat-v0") == "hytl/peg-insertion/scripted-flat-v0"
    assert (ROOT / module.RECIPE).is_file()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "name either a task (ENV_ID) or a run (--run RUN_DIR)"),
        (["HyTL-Lift-v0", "--run", "runs/x"], "name either a task (ENV_ID) or a run (--run RUN_DIR)"),
        (["HyTL-Lift-v0", "--checkpoint", "100"], "--checkpoint is a checkpoint of --run RUN_DIR"),
        (["--run", "runs/x", "--ltl", "F cube_lifted"], "--ltl is for the scripted policy"),
        (["HyTL-Lift-v0", "--ltl", "F nut_on_peg"], "--ltl: nut_on_peg is not a proposition of HyTL-Lift-v0"),
    ],
)
def test_a_bad_choice_of_source_is_one_line(
    argv: list[str], message: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), *argv])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_path(str(SCRIPT), run_name="__main__")
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.startswith(f"error: {message}") and error.count("\n") == 1, error


def test_without_minari_one_line_points_to_the_recipe(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)  # import minari raises ImportError
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), "HyTL-Lift-v0", "--episodes", "1"])
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_path(str(SCRIPT), run_name="__main__")
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.startswith("error: Minari is not installed here") and "docs/recipes/minari.md" in error
    assert error.count("\n") == 1
