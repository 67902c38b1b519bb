"""Exported evaluations (``<env id>-<method>-seed<N>.csv``) read back as runs, and found among run folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hytl_sb3.analysis.summaries import collect_curves, collect_final_sketches, compositionality_fields
from hytl_sb3.runs import ExportedEvaluations, RunError, RunFolder, find_curve_sources
from hytl_sb3.runs.exported import exported_name, sketches_name

HEADER = "low_level_steps,primitive_calls,success_rate,mean_return,std_return,mean_step_reward\n"


def write_evaluations(path: Path, success: list[float]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [f"{10_000 * (i + 1)},{1000 * (i + 1)},{rate},1.0,0.5,0.1\n" for i, rate in enumerate(success)]
    path.write_text(HEADER + "".join(rows))
    return path


def write_run(path: Path, env_id: str, algo: str, seed: int, success: list[float]) -> RunFolder:
    path.mkdir(parents=True)
    (path / RunFolder.CONFIG).write_text(json.dumps({"env_id": env_id, "algo": algo, "seed": seed}))
    write_evaluations(path / RunFolder.EVALUATIONS, success)
    return RunFolder(path)


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("HyTL-Lift-v0-hytl-seed0.csv", ("HyTL-Lift-v0", "hytl", 0)),
        ("HyTL-Lift-v0-hytl-cpu-utd2-seed12.csv", ("HyTL-Lift-v0", "hytl-cpu-utd2", 12)),
        ("HyTL-NutAssembly-v0-maple-ltl2action-seed3.csv", ("HyTL-NutAssembly-v0", "maple-ltl2action", 3)),
    ],
)
def test_the_name_gives_task_method_and_seed(name: str, expected: tuple[str, str, int]) -> None:
    config = ExportedEvaluations.parse_name(name)
    assert config is not None and (config["env_id"], config["algo"], config["seed"]) == expected
    assert exported_name(config) == name


@pytest.mark.parametrize(
    "name", ["evaluations.csv", "summary.csv", "HyTL-Lift-v0-hytl.csv", "Lift-hytl-seed0.csv"]
)
def test_other_names_are_refused_with_the_expected_form(name: str) -> None:
    assert ExportedEvaluations.parse_name(name) is None
    with pytest.raises(RunError, match=r"<env id>-<method>-seed<N>\.csv"):
        ExportedEvaluations(Path(name))


def test_an_exported_file_reads_as_its_run(tmp_path: Path) -> None:
    run = write_run(tmp_path / "run", "HyTL-Lift-v0", "hytl", 2, [0.0, 0.5, 0.9])
    exported = ExportedEvaluations(
        write_evaluations(tmp_path / "HyTL-Lift-v0-hytl-seed2.csv", [0.0, 0.5, 0.9])
    )
    assert exported.read_config() == {"env_id": "HyTL-Lift-v0", "algo": "hytl", "seed": 2}
    from_run, from_file = run.read_evaluations(), exported.read_evaluations()
    assert set(from_run) == set(from_file)
    for key in from_run:
        np.testing.assert_array_equal(from_run[key], from_file[key])
    curves = collect_curves([exported], ("success_rate",))
    ((steps, success),) = curves["success_rate"]["HyTL-Lift-v0"]["hytl"]
    assert steps.tolist() == [10_000, 20_000, 30_000] and success.tolist() == [0.0, 0.5, 0.9]
    with pytest.raises(RunError, match="is missing"):
        ExportedEvaluations(tmp_path / "HyTL-Lift-v0-hytl-seed9.csv").read_evaluations()


def test_folders_are_searched_for_runs_and_for_exported_files_outside_them(tmp_path: Path) -> None:
    write_run(tmp_path / "sweep" / "seed_0", "HyTL-Lift-v0", "maple", 0, [0.1])
    # a run's own evaluations.csv, and an exported-looking file inside a run folder, are the run's
    write_evaluations(tmp_path / "sweep" / "seed_0" / "HyTL-Lift-v0-maple-seed0.csv", [0.1])
    write_evaluations(tmp_path / "docs" / "HyTL-Lift-v0-hytl-seed0.csv", [0.2])
    write_evaluations(tmp_path / "docs" / "HyTL-Lift-v0-hytl-seed1.csv", [0.3])
    (tmp_path / "docs" / "summary.csv").write_text("not a run\n")
    single = write_evaluations(tmp_path / "HyTL-Stack-v0-hytl-seed0.csv", [0.0])
    sources = find_curve_sources(
        [tmp_path / "sweep", tmp_path / "docs", single, tmp_path / "docs" / "summary.csv"]
    )
    assert [str(Path(str(source)).relative_to(tmp_path)) for source in sources] == [
        "sweep/seed_0",
        "docs/HyTL-Lift-v0-hytl-seed0.csv",
        "docs/HyTL-Lift-v0-hytl-seed1.csv",
        "HyTL-Stack-v0-hytl-seed0.csv",
    ]
    assert isinstance(sources[0], RunFolder) and all(isinstance(s, ExportedEvaluations) for s in sources[1:])


def test_a_seed_given_both_as_a_run_and_as_its_export_is_refused(tmp_path: Path) -> None:
    run = write_run(tmp_path / "run", "HyTL-Lift-v0", "hytl", 0, [0.5])
    exported = write_evaluations(tmp_path / "csv" / "HyTL-Lift-v0-hytl-seed0.csv", [0.5])
    with pytest.raises(RunError, match="are both HyTL-Lift-v0-hytl-seed0; pass only one of them"):
        find_curve_sources([run.path, exported])
    # the same file twice is one source
    assert len(find_curve_sources([exported, exported, tmp_path / "csv"])) == 1


def write_sketches(exported: Path, low_level_steps: int, sketches: list[list[str]]) -> Path:
    path = exported.with_name(sketches_name(exported))
    path.write_text(json.dumps({"low_level_steps": low_level_steps, "sketches": sketches}))
    return path


def test_compositionality_across_seeds_reads_the_sketches_beside_the_exports(tmp_path: Path) -> None:
    seeds = [
        write_evaluations(tmp_path / f"HyTL-Lift-v0-hytl-seed{seed}.csv", [0.5, 1.0]) for seed in range(4)
    ]
    write_sketches(seeds[0], 20_000, [["grasp", "reach"], ["atomic"]])  # the first one counts
    write_sketches(seeds[1], 20_000, [["grasp", "reach", "reach"]])
    write_sketches(seeds[2], 10_000, [["push"]])  # of an earlier evaluation than the last: none
    # seeds[3] has no sketches file: none either
    exports = [ExportedEvaluations(path) for path in seeds]
    assert exports[0].read_evaluation_sketches() == (20_000, [["grasp", "reach"], ["atomic"]])
    assert exports[3].read_evaluation_sketches() is None
    sketches = collect_final_sketches(exports)
    assert sketches == {("HyTL-Lift-v0", "hytl"): [["grasp", "reach"], ["grasp", "reach", "reach"]]}
    fields = compositionality_fields(sketches[("HyTL-Lift-v0", "hytl")])
    assert fields == {"compositionality": pytest.approx(1 - 1 / 3), "compositionality_seeds": 2}
    assert np.isnan(compositionality_fields([["grasp"]])["compositionality"])  # one seed: undefined
    write_sketches(seeds[3], 20_000, [])  # its last evaluation had no success: none
    assert collect_final_sketches(exports[3:]) == {}
    seeds[3].with_name(sketches_name(seeds[3])).write_text('{"sketches": "grasp"}')
    with pytest.raises(RunError, match=r"seed3\.sketches\.json is corrupt"):
        exports[3].read_evaluation_sketches()
