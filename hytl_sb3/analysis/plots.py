"""Figures of the paper: action sketches, learning curves, AttCAT heatmaps.

Every function draws with matplotlib's non-interactive Agg backend and writes a PNG.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

#: One colour per primitive, in the one-hot order of ``hytl_envs``.
PRIMITIVE_COLOURS = {
    "atomic": "#9e9e9e",
    "reach": "#1f77b4",
    "grasp": "#2ca02c",
    "push": "#ff7f0e",
    "release": "#9467bd",
}


def plot_action_sketches(
    sketches: Sequence[Sequence[str]],
    path: str | Path,
    title: str = "Action sketches",
    row_labels: Sequence[str] | None = None,
) -> Path:
    """One row per episode (or seed), one coloured cell per primitive call, with a legend."""
    path = Path(path)
    length = max((len(sketch) for sketch in sketches), default=0)
    rows = max(len(sketches), 1)
    figure, axes = plt.subplots(figsize=(max(4.0, 0.45 * length + 2.5), 0.45 * rows + 1.4))
    for row, sketch in enumerate(sketches):
        for column, primitive in enumerate(sketch):
            axes.add_patch(
                plt.Rectangle(
                    (column, rows - 1 - row),
                    0.95,
                    0.9,
                    color=PRIMITIVE_COLOURS.get(primitive, "black"),
                )
            )
    axes.set_xlim(0, max(length, 1))
    axes.set_ylim(0, rows)
    axes.set_yticks(np.arange(rows) + 0.45)
    labels = list(row_labels) if row_labels is not None else [f"ep {i}" for i in range(len(sketches))]
    axes.set_yticklabels(list(reversed(labels + [""] * (rows - len(labels)))))
    axes.set_xlabel("primitive call")
    axes.set_title(title)
    used = [name for name in PRIMITIVE_COLOURS if any(name in sketch for sketch in sketches)]
    axes.legend(
        handles=[Patch(color=PRIMITIVE_COLOURS[name], label=name) for name in used or PRIMITIVE_COLOURS],
        loc="upper left",
        bbox_to_anchor=(1.0, 1.0),
        frameon=False,
    )
    return _save(figure, path)


def _save(figure: plt.Figure, path: str | Path) -> Path:
    """Lay out, write and close a figure."""
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return Path(path)


def mean_and_std_on_grid(
    curves: Sequence[tuple[np.ndarray, np.ndarray]], points: int = 100
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interpolate several (x, y) curves onto a common x grid (where they all exist)."""
    grid, values = _on_common_grid(curves, points)
    return grid, values.mean(axis=0), values.std(axis=0)


def plot_learning_curves(
    curves: Mapping[str, Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]],
    path: str | Path,
    ylabel: str = "normalized reward",
) -> Path:
    """The paper's figure: one panel per task, mean ± std over seeds of each method.

    :param curves: ``{task: {method: [(low_level_steps, values), ...one per seed]}}``.
    """
    return plot_curve_grid({ylabel: curves}, path, band="std")


def plot_curve_grid(
    rows: Mapping[str, Mapping[str, Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]]],
    path: str | Path,
    band: str = "std",
    ylims: Mapping[str, tuple[float, float]] | None = None,
) -> Path:
    """Learning curves in a grid: one row per metric, one column per task, one line per method.

    :param rows: ``{metric label: {task: {method: [(low_level_steps, values), ...one per seed]}}}``
    :param band: the shaded band around the mean over seeds: ``"std"`` (± one standard
        deviation) or ``"range"`` (the seeds' minimum to maximum)
    :param ylims: optional y-axis limits per metric label
    """
    if band not in ("std", "range"):
        raise ValueError(f"band must be 'std' or 'range', got {band!r}")
    path = Path(path)
    tasks = sorted({task for curves in rows.values() for task in curves})
    n_columns = max(len(tasks), 1)
    figure, axes_grid = plt.subplots(
        len(rows), n_columns, figsize=(4.5 * n_columns, 3.4 * len(rows)), squeeze=False
    )
    methods = sorted({method for curves in rows.values() for task in curves for method in curves[task]})
    colours = {method: f"C{index}" for index, method in enumerate(methods)}
    for axes_row, (label, curves) in zip(axes_grid, rows.items(), strict=True):
        for axes, task in zip(axes_row, tasks, strict=False):
            for method in sorted(curves.get(task, {})):
                seeds = [
                    (np.asarray(x, float), np.asarray(y, float)) for x, y in curves[task][method] if len(x)
                ]
                if not seeds:
                    continue
                grid, values = _on_common_grid(seeds)
                mean = values.mean(axis=0)
                low, high = (
                    (mean - values.std(axis=0), mean + values.std(axis=0))
                    if band == "std"
                    else (values.min(axis=0), values.max(axis=0))
                )
                colour = colours[method]
                axes.plot(grid, mean, color=colour, label=f"{method} (n={len(seeds)})")
                axes.fill_between(grid, low, high, color=colour, alpha=0.2)
            axes.set_title(task)
            axes.set_xlabel("low-level steps")
            axes.set_ylabel(label)
            if ylims and label in ylims:
                axes.set_ylim(*ylims[label])
            axes.grid(alpha=0.3)
            if axes.get_lines():
                axes.legend(fontsize="small")
    return _save(figure, path)


def _on_common_grid(
    curves: Sequence[tuple[np.ndarray, np.ndarray]], points: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Several (x, y) curves interpolated onto the x range they all cover: ``(grid, (n, points))``."""
    start = max(float(np.min(x)) for x, _ in curves)
    stop = min(float(np.max(x)) for x, _ in curves)
    grid = np.linspace(start, stop, points) if stop > start else np.array([start])
    return grid, np.stack([np.interp(grid, x, y) for x, y in curves])


def plot_attcat_heatmaps(
    panels: Mapping[str, np.ndarray],
    tokens: Sequence[str],
    path: str | Path,
) -> Path:
    """Per-layer, per-token AttCAT heatmaps side by side (e.g. an early and the final model).

    Each panel's scores (layers × tokens) are normalised per layer by the largest absolute
    value, as in the paper's figure, so the colour scale is [−1, 1].
    """
    path = Path(path)
    figure, axes_row = plt.subplots(
        1, len(panels), figsize=(1.0 + 0.9 * len(tokens) * len(panels), 3.2), squeeze=False
    )
    image = None
    for axes, (title, scores) in zip(axes_row[0], panels.items(), strict=True):
        scores = np.asarray(scores, dtype=float)
        scale = np.abs(scores).max(axis=1, keepdims=True)
        normalised = np.divide(scores, scale, out=np.zeros_like(scores), where=scale > 0)
        image = axes.imshow(normalised, cmap="coolwarm", vmin=-1, vmax=1, aspect="auto")
        for (layer, token), value in np.ndenumerate(normalised):
            axes.text(token, layer, f"{value:+.2f}", ha="center", va="center", fontsize=7)
        axes.set_xticks(range(len(tokens)))
        axes.set_xticklabels(tokens, rotation=45, ha="right")
        axes.set_yticks(range(normalised.shape[0]))
        axes.set_yticklabels([f"layer {i + 1}" for i in range(normalised.shape[0])])
        axes.set_title(title)
    if image is not None:
        figure.colorbar(image, ax=axes_row[0].tolist(), shrink=0.8)
    figure.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(figure)
    return path
