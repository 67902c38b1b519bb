"""Compositionality score, curve summaries, configuration validation and the figures."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from hytl_sb3.analysis.plots import plot_action_sketches, plot_attcat_heatmaps, plot_learning_curves
from hytl_sb3.config import apply_overrides, load_config_file, parse_overrides
from hytl_sb3.metrics import (
    compositionality_score,
    cut_at_success,
    levenshtein,
    sketch_similarity,
    steps_to_fraction_of_final,
)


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


def test_steps_to_ninety_percent() -> None:
    steps = np.arange(10) * 1000
    values = np.array([0, 1, 2, 5, 9, 10, 10, 10, 10, 10], dtype=float)
    assert steps_to_fraction_of_final(steps, values, 0.9, window=1) == 4000
    assert math.isnan(steps_to_fraction_of_final(np.array([]), np.array([])))


@dataclasses.dataclass(frozen=True)
class _Config:
    learning_rate: float = 3e-4
    batch_size: int = 256
    waypoints: bool = False
    net_arch: tuple[int, ...] = (256, 256)
    target: str | None = None


def test_overrides_are_validated_and_converted() -> None:
    config = apply_overrides(
        _Config(), parse_overrides(["learning_rate=1e-3", "batch-size=64", "waypoints=true"])
    )
    assert config == _Config(learning_rate=1e-3, batch_size=64, waypoints=True)
    assert apply_overrides(_Config(), {"net_arch": "64,64"}).net_arch == (64, 64)
    assert apply_overrides(_Config(), {"target": "none"}).target is None
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['lr'\].*valid options: batch_size"):
        apply_overrides(_Config(), {"lr": 1})
    with pytest.raises(ValueError, match="batch_size: expected an integer"):
        apply_overrides(_Config(), {"batch_size": "many"})
    with pytest.raises(ValueError, match="FIELD=VALUE"):
        parse_overrides(["batch_size"])


def test_config_files(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text("batch_size = 32\nnet_arch = [64, 64]\n")
    (tmp_path / "a.yaml").write_text("batch_size: 32\nwaypoints: yes\n")
    (tmp_path / "bad.toml").write_text("batch_size = \n")
    assert apply_overrides(_Config(), load_config_file(tmp_path / "a.toml")).net_arch == (64, 64)
    assert apply_overrides(_Config(), load_config_file(tmp_path / "a.yaml")).waypoints is True
    with pytest.raises(ValueError, match="does not parse"):
        load_config_file(tmp_path / "bad.toml")
    with pytest.raises(ValueError, match="does not exist"):
        load_config_file(tmp_path / "missing.toml")


def _image_shape(path: Path) -> tuple[int, ...]:
    assert path.stat().st_size > 1000
    return matplotlib.image.imread(path).shape


def test_figures_are_written(tmp_path: Path) -> None:
    sketches = [["grasp", "reach", "release"], ["grasp", "atomic", "push", "reach"]]
    height, width, _ = _image_shape(plot_action_sketches(sketches, tmp_path / "sketch.png"))
    assert width > height > 50
    x = np.linspace(0, 1e4, 20)
    curves = {"Lift": {"hytl": [(x, x / 1e4), (x, x / 2e4)], "maple": [(x, np.zeros_like(x))]}}
    assert _image_shape(plot_learning_curves(curves, tmp_path / "curves.png"))[1] > 300
    scores = np.array([[0.1, -0.5, 0.2], [0.0, 0.3, -0.1]])
    panels = {"early": scores, "final": -scores}
    assert (
        _image_shape(plot_attcat_heatmaps(panels, ["eventually", "and", "a"], tmp_path / "attcat.png"))[1]
        > 300
    )
