"""Compositionality score, curve summaries, configuration validation and the figures."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from hytl_sb3.analysis.plots import (
    PRIMITIVE_COLOURS,
    action_sketch_figure,
    attcat_figure,
    plot_action_sketches,
    plot_attcat_heatmaps,
    plot_curve_grid,
    step_tick,
)
from hytl_sb3.analysis.summaries import CURVE_COLUMNS, mean_on_evaluation_steps, summarise, write_tables
from hytl_sb3.config import build, load_config_file
from hytl_sb3.metrics import (
    compositionality_score,
    cut_at_success,
    levenshtein,
    sketch_similarity,
    steps_to_fraction_of_final,
)
from hytl_sb3.runs import RunError, RunFolder
from hytl_sb3.runs.evaluation import Episode, EvaluationResult
from hytl_sb3.runs.folder import Checkpoint
from hytl_sb3.sweep.summary import final_sketch


def test_levenshtein_counts_edits_and_never_matches_atomic() -> None:
    assert levenshtein(["reach", "grasp"], ["reach", "grasp"]) == 0
    assert levenshtein(["grasp", "reach"], ["grasp", "push", "reach"]) == 1
    assert levenshtein(["atomic"], ["atomic"]) == 1
    assert levenshtein([], ["grasp", "reach"]) == 2


def test_compositionality_score_by_hand() -> None:
    same = [["grasp", "reach", "release"]] * 3
    assert compositionality_score(same) == 1.0
    # pairs: (a,b) 1 - 1/3, (a,c) 1 - 3/3, (b,c) 1 - 3/3  -> mean 2/9
    sketches = [["grasp", "reach", "release"], ["grasp", "push", "release"], ["atomic", "atomic", "atomic"]]
    assert compositionality_score(sketches) == pytest.approx((2 / 3 + 0 + 0) / 3)
    assert sketch_similarity([], []) == 1.0
    assert math.isnan(compositionality_score([["grasp"]]))


def test_sketch_is_cut_at_first_success() -> None:
    assert cut_at_success(["grasp", "reach", "release"], [False, True, True]) == ["grasp", "reach"]
    assert cut_at_success(["grasp", "reach"], [False, False]) == ["grasp", "reach"]


def test_steps_to_ninety_percent_is_an_evaluation_step() -> None:
    steps = np.arange(10) * 1000 + 7
    values = np.array([0, 1, 2, 5, 9, 10, 10, 10, 10, 10], dtype=float)
    reached = steps_to_fraction_of_final(steps, values, 0.9, window=1)
    assert reached == 4007 and isinstance(reached, int)
    assert steps_to_fraction_of_final(steps, values, 0.9, window=3) == 6007  # smoothed: 5.3, 8, 9.7
    assert steps_to_fraction_of_final(np.array([]), np.array([])) is None


@pytest.mark.parametrize(
    "values",
    [[0.5, 0.5, 0.5], [0.9, 0.4, 0.1], [-1.0, -2.0, -3.0], [-0.3, -0.1, 0.0], [-0.9, -0.5, -0.2]],
)
def test_steps_to_ninety_percent_of_a_curve_that_never_rises_above_zero(values: list[float]) -> None:
    # falling, flat, or rising to a final value at or below 0: 90 % of it is no milestone
    assert steps_to_fraction_of_final(np.array([100, 200, 300]), np.array(values), window=1) is None


def test_steps_to_ninety_percent_is_blank_where_no_evaluation_succeeded() -> None:
    steps = np.arange(1, 11) * 5000
    rising = np.linspace(0.02, 0.2, 10)  # the shaped reward rises, the task is never solved
    never = [(steps, np.zeros(10))]
    once = [(steps, np.array([0, 0, 0, 0, 0, 0.1, 0, 0, 0, 0]))]
    rows = summarise({"Lift": {"hytl": [(steps, rising)], "maple": [(steps, rising)]}}, 1,
                     {"Lift": {"hytl": never, "maple": once}})  # fmt: skip
    assert rows[0]["method"] == "hytl" and rows[0]["steps_to_90pct"] is None
    assert rows[1]["steps_to_90pct"] == 45000  # 0.9 · 0.2 = 0.18, the ninth evaluation


def _episode(primitives: list[str], success_at: int | None) -> Episode:
    successes = [index == success_at for index in range(len(primitives))]
    return Episode(rewards=[0.0] * len(primitives), primitives=primitives, successes=successes)


def test_compositionality_counts_successful_episodes_only() -> None:
    failing = [_episode(["atomic"] * 5, None) for _ in range(3)]
    assert math.isnan(EvaluationResult(failing).summary()["compositionality"])
    one = EvaluationResult([*failing, _episode(["reach", "grasp"], 1)])
    assert one.successful_sketches == [["reach", "grasp"]]
    assert math.isnan(one.summary()["compositionality"])
    two = EvaluationResult([*one.episodes, _episode(["reach", "push", "grasp", "reach"], 2)])
    assert two.summary()["compositionality"] == pytest.approx(
        1 - 1 / 3
    )  # [reach grasp] vs [reach push grasp]
    assert two.episodes[-1].success_call == 3 and failing[0].success_call is None


def test_summary_steps_lie_on_the_evaluation_grid_and_are_blank_for_flat_curves(tmp_path: Path) -> None:
    rising = [np.array([0.0, 0.2, 0.5, 0.9, 1.0, 1.0])] * 2
    seeds = [
        (np.array([1000, 2003, 3001, 4012, 5004, 6001]), rising[0]),
        (np.arange(1, 7) * 1000 + 9, rising[1]),
    ]
    grid, mean = mean_on_evaluation_steps(seeds)
    # the steps of the seed that ends first, from the first step both seeds have reached
    assert grid.tolist() == [2003, 3001, 4012, 5004, 6001]
    assert mean.shape == grid.shape
    flat = [(np.arange(1, 7) * 1000, np.full(6, 0.3))]
    success = [(x, np.linspace(0, 1, 6)) for x, _ in seeds]
    rows = summarise({"Lift": {"hytl": seeds, "maple": flat}}, 1, {"Lift": {"hytl": success}})
    hytl, maple = rows
    assert hytl["steps_to_90pct"] == 4012 and isinstance(hytl["steps_to_90pct"], int)
    assert (hytl["final_mean"], hytl["success_mean"], hytl["y"]) == (1.0, 1.0, "normalized")
    assert maple["steps_to_90pct"] is None and math.isnan(maple["success_mean"])
    columns = (("method", lambda row: row["method"]), *CURVE_COLUMNS)
    csv_path, markdown_path = write_tables(rows, tmp_path / "t.csv", tmp_path / "t.md", columns)
    assert csv_path.read_text().splitlines()[2].endswith(",")  # maple: blank steps cell
    assert markdown_path.read_text().splitlines()[3] == "| maple | 0.300 ± 0.000 | – | – | – | – |"


def test_success_milestones_count_the_seeds_that_reach_each_level_and_when() -> None:
    steps = np.arange(1, 6) * 10_000
    success = [
        (steps + 3, np.array([0.0, 0.55, 0.4, 0.95, 0.9])),  # 0.5 at its 2nd evaluation, 0.9 at its 4th
        (steps + 7, np.array([0.0, 0.0, 0.5, 0.6, 0.85])),  # exactly 0.5 counts; 0.9 never
        (steps, np.zeros(5)),
    ]
    rewards = [(x, y) for x, y in success]
    (row,) = summarise({"Lift": {"hytl": rewards}}, 1, {"Lift": {"hytl": success}})
    assert (row["success_runs"], row["seeds_to_success_50"], row["seeds_to_success_90"]) == (3, 2, 1)
    assert row["steps_to_success_50"] == round((20_003 + 30_007) / 2)  # evaluation steps, not interpolated
    assert row["steps_to_success_90"] == 40_003
    columns = (("method", lambda row: row["method"]), *CURVE_COLUMNS)
    cells = [cell(row) for _, cell in columns]
    assert cells[-2:] == ["25005 (2/3)", "40003 (1/3)"]
    (never,) = summarise({"Lift": {"sac": rewards[2:]}}, 1, {"Lift": {"sac": success[2:]}})
    assert never["steps_to_success_50"] is None and CURVE_COLUMNS[-1][1](never) == "– (0/1)"


@dataclasses.dataclass(frozen=True)
class _Config:
    learning_rate: float = 3e-4
    batch_size: int = 256
    waypoints: bool = False
    net_arch: tuple[int, ...] = (256, 256)
    target: str | None = None


def test_overrides_are_validated_and_converted() -> None:
    config = build(_Config, {"learning_rate": "1e-3", "batch_size": "64", "waypoints": "true"})
    assert config == _Config(learning_rate=1e-3, batch_size=64, waypoints=True)
    assert build(_Config, {"net_arch": "64,64"}).net_arch == (64, 64)
    assert build(_Config, {"target": "none"}).target is None
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['lr'\].*valid options: batch_size"):
        build(_Config, {"lr": 1})
    with pytest.raises(ValueError, match="batch_size: expected an integer"):
        build(_Config, {"batch_size": "many"})


def test_config_files(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text("batch_size = 32\nnet_arch = [64, 64]\n")
    (tmp_path / "a.yaml").write_text("batch_size: 32\nwaypoints: yes\n")
    (tmp_path / "bad.toml").write_text("batch_size = \n")
    assert build(_Config, load_config_file(tmp_path / "a.toml")).net_arch == (64, 64)
    assert build(_Config, load_config_file(tmp_path / "a.yaml")).waypoints is True
    with pytest.raises(ValueError, match="does not parse"):
        load_config_file(tmp_path / "bad.toml")
    with pytest.raises(ValueError, match="does not exist"):
        load_config_file(tmp_path / "missing.toml")


def _image_shape(path: Path) -> tuple[int, ...]:
    assert path.stat().st_size > 1000
    return matplotlib.image.imread(path).shape


def test_step_ticks_are_short_so_300k_runs_do_not_crowd_the_axis() -> None:
    assert [step_tick(v) for v in (0, 500, 50_000, 150_000, 1_500_000, 2_000_000)] == [
        "0", "500", "50k", "150k", "1.5M", "2M",
    ]  # fmt: skip


def test_figures_are_written(tmp_path: Path) -> None:
    primitives = [["grasp", "reach", "release"], ["grasp", "atomic", "push", "reach"]]
    successes = [[False, False, True], [False] * 4]
    height, width, _ = _image_shape(plot_action_sketches(primitives, successes, tmp_path / "sketch.png"))
    assert width > height > 50
    x = np.linspace(0, 1e4, 20)
    curves = {"Lift": {"hytl": [(x, x / 1e4), (x, x / 2e4)], "maple": [(x, np.zeros_like(x))]}}
    assert _image_shape(plot_curve_grid({"normalized reward": curves}, tmp_path / "curves.png"))[1] > 300
    scores = np.array([[0.1, -0.5, 0.2], [0.0, 0.3, -0.1]])
    panels = {"early": scores, "final": -scores}
    assert (
        _image_shape(plot_attcat_heatmaps(panels, ["eventually", "and", "a"], tmp_path / "attcat.png"))[1]
        > 300
    )


def test_long_action_sketches_wrap_and_say_each_episode_outcome(tmp_path: Path) -> None:
    primitives = [["atomic"] * 150, ["reach", "grasp"] * 20, ["atomic"] * 150]
    successes = [[False] * 150, [False] * 36 + [True] * 4, [False] * 150]
    height, width, _ = _image_shape(plot_action_sketches(primitives, successes, tmp_path / "long.png"))
    assert width <= 1600 and height < 1000
    figure = action_sketch_figure(primitives, successes)
    legend = [text.get_text() for text in figure.legends[0].get_texts()]
    assert legend[:5] == list(PRIMITIVE_COLOURS) == ["atomic", "reach", "grasp", "push", "release"]
    texts = [text.get_text() for text in figure.axes[0].texts]
    assert "\u2713 success at call 37" in texts and texts.count("\u2717 no success in 150 calls") == 2
    assert "ep 0  1\u201350" in texts and "101\u2013150" in texts  # 150 calls wrap onto 3 lines
    plt.close(figure)
    with pytest.raises(ValueError, match="2 primitive sequences but 1 success"):
        action_sketch_figure(primitives[:2], successes[:1])


def test_attcat_heatmap_shows_raw_scores_and_marks_negligible_layers() -> None:
    scores = np.array([[0.02, -0.05, 0.01], [0.3, 0.1, -0.2], [1e-8, -3e-8, 2e-9]])
    figure = attcat_figure({"final model, step 12,000\nchooses reach": scores}, ["eventually", "and", "a"])
    axes = figure.axes[0]
    assert axes.images[0].get_clim() == (-0.3, 0.3)  # the raw scale, shared by every layer
    assert figure.axes[1].get_ylabel() == "AttCAT score (raw)"
    texts = [text.get_text() for text in axes.texts]
    assert "+0.02" in texts and "-0.2" in texts
    assert [text for text in texts if text.startswith("\u22480")] == ["\u22480 (largest |score| 3e-08)"]
    assert axes.get_title() == "final model, step 12,000\nchooses reach"
    plt.close(figure)


def test_run_folder_records_the_last_evaluations_sketches(tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    assert run.read_evaluation_sketches() is None
    run.write_evaluation_sketches(400, [["reach", "grasp"], ["grasp"]])
    assert run.read_evaluation_sketches() == (400, [["reach", "grasp"], ["grasp"]])
    assert final_sketch(run, {"low_level_steps": np.array([200.0, 400.0])}) == ["reach", "grasp"]
    assert final_sketch(run, {"low_level_steps": np.array([200.0, 600.0])}) is None  # not the last one
    run.write_evaluation_sketches(600, [])
    assert final_sketch(run, {"low_level_steps": np.array([600.0])}) is None  # no success
    run.evaluation_sketches_file.write_text('{"sketches": 3}')
    with pytest.raises(RunError, match="corrupt"):
        run.read_evaluation_sketches()
    assert run.checkpoint(12000).low_level_steps == 12000
    assert Checkpoint(tmp_path / "elsewhere").low_level_steps is None
