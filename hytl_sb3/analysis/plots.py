"""Figures of the paper: action sketches, learning curves, AttCAT heatmaps.

Every function draws with matplotlib's non-interactive Agg backend and writes the format its
file name's suffix names (a PNG for ``.png``; :func:`check_figure_path` refuses the others).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import FuncFormatter

#: One colour per primitive, in the one-hot order of ``hytl_envs``.
PRIMITIVE_COLOURS = {
    "atomic": "#9e9e9e",
    "reach": "#1f77b4",
    "grasp": "#2ca02c",
    "push": "#ff7f0e",
    "release": "#9467bd",
}


def check_figure_path(path: str | Path) -> Path:
    """``path`` as a :class:`~pathlib.Path` if matplotlib can write a figure of its suffix.

    Call it before computing what the figure shows: matplotlib refuses an unknown format only
    when it saves.

    :raises ValueError: for a suffix matplotlib does not write (``.txt``) or none, naming those it does
    """
    path = Path(path)
    formats = FigureCanvasAgg.get_supported_filetypes()  # {"png": "Portable Network Graphics", ...}
    if path.suffix.lower().removeprefix(".") not in formats:
        known = ", ".join(f".{name}" for name in sorted(formats))
        raise ValueError(f"cannot draw a figure to {str(path)!r}: the file name must end in one of {known}")
    return path


#: Colours of the success marks of :func:`plot_action_sketches`.
SUCCESS_COLOUR, FAILURE_COLOUR = "#1b7f3b", "#b71c1c"


def plot_action_sketches(
    primitives: Sequence[Sequence[str]],
    successes: Sequence[Sequence[bool]],
    path: str | Path,
    title: str = "Action sketches",
    row_labels: Sequence[str] | None = None,
    calls_per_line: int = 50,
) -> Path:
    """One block per episode (or seed), one coloured cell per primitive call, with a legend.

    An episode longer than ``calls_per_line`` calls wraps onto several lines (labelled with their
    calls), so the figure is at most about 1600 pixels wide however long the episodes are. The
    legend always names all five primitives. The call at which an episode first succeeded is
    outlined and ticked (✓), the calls after it are faded, and the right-hand side of the
    episode's first line says ``✓ success at call k`` or ``✗ no success in n calls``.

    :param primitives: per episode, the names of the primitives it called, in order
    :param successes: per episode, whether each call ended with the task done (``info["is_success"]``)
    :param row_labels: a label per episode (default ``ep 0``, ``ep 1``, …)
    :param calls_per_line: the most cells on one line
    """
    return _save(
        action_sketch_figure(primitives, successes, title, row_labels, calls_per_line), path, tight=False
    )


def action_sketch_figure(
    primitives: Sequence[Sequence[str]],
    successes: Sequence[Sequence[bool]],
    title: str = "Action sketches",
    row_labels: Sequence[str] | None = None,
    calls_per_line: int = 50,
) -> plt.Figure:
    """The figure :func:`plot_action_sketches` writes (open: close it with ``plt.close``)."""
    if len(primitives) != len(successes):
        raise ValueError(f"{len(primitives)} primitive sequences but {len(successes)} success sequences")
    if calls_per_line <= 0:
        raise ValueError(f"calls_per_line must be positive, got {calls_per_line}")
    labels = list(row_labels) if row_labels is not None else [f"ep {i}" for i in range(len(primitives))]
    longest = max((len(calls) for calls in primitives), default=0)
    columns = max(min(longest, calls_per_line), 1)
    lines_of = [max(-(-len(calls) // calls_per_line), 1) for calls in primitives]
    wrapped = any(lines > 1 for lines in lines_of)
    gap = 0.5  # between episodes, in lines

    # Fixed sizes in inches: cells stay the same size whatever the number of episodes and calls.
    cell_width, line_height = 0.22, 0.28
    left, right, top, bottom = (1.5 if wrapped else 0.9), 2.0, 1.0, 0.55
    height_lines = sum(lines_of) + gap * max(len(primitives) - 1, 0)
    width = max(left + cell_width * columns + right, 6.2)  # at least the legend's width
    height = top + line_height * max(height_lines, 1) + bottom
    figure = plt.figure(figsize=(width, height))
    axes = figure.add_axes(
        (left / width, bottom / height, cell_width * columns / width, (height - top - bottom) / height)
    )
    cells, faded, marks = [], [], []
    y = 0.0  # top of the current line, counted downwards
    for episode, (calls, done) in enumerate(zip(primitives, successes, strict=True)):
        success_call = next((index for index, success in enumerate(done) if success), None)
        for line in range(lines_of[episode]):
            first = line * calls_per_line
            axes.text(
                -0.4,
                y + 0.5,
                _sketch_line_label(labels, episode, line, first, len(calls), calls_per_line, wrapped),
                ha="right",
                va="center",
                fontsize=8,
            )
            for column, primitive in enumerate(calls[first : first + calls_per_line]):
                rectangle = Rectangle(
                    (column + 0.05, y + 0.08), 0.9, 0.84, facecolor=PRIMITIVE_COLOURS.get(primitive, "black")
                )
                after_success = success_call is not None and first + column > success_call
                (faded if after_success else cells).append(rectangle)
                if first + column == success_call:
                    marks.append((column, y))
            y += 1
        outcome_y = y - lines_of[episode] + 0.5
        if success_call is None:
            outcome = (f"\u2717 no success in {len(calls)} calls", FAILURE_COLOUR)
        else:
            outcome = (f"\u2713 success at call {success_call + 1}", SUCCESS_COLOUR)
        axes.text(columns + 0.4, outcome_y, outcome[0], color=outcome[1], ha="left", va="center", fontsize=8)
        y += gap
    axes.add_collection(PatchCollection(cells, match_original=True))
    axes.add_collection(PatchCollection(faded, match_original=True, alpha=0.3))
    for column, line_top in marks:
        axes.add_patch(
            Rectangle(
                (column + 0.05, line_top + 0.08), 0.9, 0.84, fill=False, edgecolor="black", linewidth=1.5
            )
        )
        axes.text(
            column + 0.5, line_top + 0.52, "\u2713", ha="center", va="center", color="white", fontsize=9
        )
    axes.set_xlim(0, columns)
    axes.set_ylim(max(y - gap, 1), 0)
    axes.set_yticks([])
    step = 1 if columns <= 10 else 5 if columns <= 25 else 10
    ticks = sorted({1, *range(step, columns + 1, step)})
    axes.set_xticks([tick - 0.5 for tick in ticks], [str(tick) for tick in ticks], fontsize=8)
    axes.set_xlabel("primitive call" + (" (within the line)" if wrapped else ""), fontsize=9)
    for side in ("left", "right", "top"):
        axes.spines[side].set_visible(False)
    handles = [Patch(color=colour, label=name) for name, colour in PRIMITIVE_COLOURS.items()]
    if any(name not in PRIMITIVE_COLOURS for calls in primitives for name in calls):
        handles.append(Patch(color="black", label="other"))
    handles.append(Patch(facecolor="white", edgecolor="black", linewidth=1.5, label="\u2713 first success"))
    figure.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, 1 - 0.42 / height),
        ncol=len(handles),
        frameon=False,
        fontsize=8,
        handlelength=1.2,
    )
    figure.suptitle(title, y=1 - 0.08 / height, va="top", fontsize=10)
    return figure


def _sketch_line_label(
    labels: Sequence[str], episode: int, line: int, first: int, calls: int, per_line: int, wrapped: bool
) -> str:
    """``ep 0`` on an episode's first line; with wrapping, each line also names its calls."""
    name = labels[episode] if episode < len(labels) else ""
    if not wrapped:
        return name
    span = f"{first + 1}\u2013{min(first + per_line, max(calls, 1))}"
    return f"{name}  {span}" if line == 0 else span


def _save(figure: plt.Figure, path: str | Path, tight: bool = True) -> Path:
    """Lay out (``tight``: with ``tight_layout``; else the figure's own layout), write and close a figure."""
    if tight:
        figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return Path(path)


def step_tick(value: float, _position: object = None) -> str:
    """A low-level step count as an axis tick: ``50k``, ``1.5M`` (full counts crowd at 300k)."""
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(value) >= scale:
            return f"{value / scale:.4g}{suffix}"
    return f"{value:.4g}"


def plot_curve_grid(
    metrics: Mapping[str, Mapping[str, Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]]],
    path: str | Path,
    band: str = "std",
    ylims: Mapping[str, tuple[float, float]] | None = None,
    tasks_per_row: int | None = None,
) -> Path:
    """Learning curves, one line per method: each task's metrics side by side, tasks in rows.

    Each task gets one panel per metric, next to each other (e.g. its normalized reward and
    its success rate); a row holds ``tasks_per_row`` tasks, in name order.

    :param metrics: ``{metric label: {task: {method: [(low_level_steps, values), ...one per seed]}}}``
    :param band: the shaded band around the mean over seeds: ``"std"`` (± one standard
        deviation) or ``"range"`` (the seeds' minimum to maximum)
    :param ylims: optional y-axis limits per metric label
    :param tasks_per_row: tasks per row of panels (default: all in one row)
    """
    if band not in ("std", "range"):
        raise ValueError(f"band must be 'std' or 'range', got {band!r}")
    path = Path(path)
    tasks = sorted({task for curves in metrics.values() for task in curves}) or [""]
    per_row = min(tasks_per_row or len(tasks), len(tasks))
    n_rows = -(-len(tasks) // per_row)
    n_columns = per_row * len(metrics)
    figure, axes_grid = plt.subplots(
        n_rows, n_columns, figsize=(4.2 * n_columns, 3.4 * n_rows), squeeze=False
    )
    methods = sorted({method for curves in metrics.values() for task in curves for method in curves[task]})
    colours = {method: f"C{index}" for index, method in enumerate(methods)}
    for index, task in enumerate(tasks):
        for offset, (label, curves) in enumerate(metrics.items()):
            axes = axes_grid[index // per_row][(index % per_row) * len(metrics) + offset]
            _draw_curves(axes, curves.get(task, {}), colours, band)
            axes.set_title(task)
            axes.set_xlabel("low-level steps")
            axes.xaxis.set_major_formatter(FuncFormatter(step_tick))
            axes.set_ylabel(label)
            if ylims and label in ylims:
                axes.set_ylim(*ylims[label])
            axes.grid(alpha=0.3)
            if axes.get_lines():
                axes.legend(fontsize="small")
    for axes in axes_grid.flat[len(tasks) * len(metrics) :]:
        axes.set_visible(False)
    return _save(figure, path)


def _draw_curves(
    axes: plt.Axes,
    curves: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]],
    colours: Mapping[str, str],
    band: str,
) -> None:
    """Each method's mean over seeds and its band, on the x range all its seeds cover."""
    for method in sorted(curves):
        seeds = [(np.asarray(x, float), np.asarray(y, float)) for x, y in curves[method] if len(x)]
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
        # a marker per point where a curve is too short to show as a line (an early run)
        marker = "o" if len(grid) < 3 else None
        axes.plot(grid, mean, color=colour, marker=marker, label=f"{method} (n={len(seeds)})")
        axes.fill_between(grid, low, high, color=colour, alpha=0.2)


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
    negligible: float = 1e-3,
    floor: float = 1e-6,
) -> Path:
    """Per-layer, per-token AttCAT heatmaps side by side (e.g. an early and the final model).

    The colours show the raw, signed AttCAT scores (not normalised), on one symmetric scale per
    panel, ± the panel's largest absolute score, with a labelled colour bar beside each panel;
    every cell prints its score. A layer whose largest absolute score is below ``negligible``
    times the panel's largest, or below ``floor``, is hatched grey and reads ``≈0`` with its
    largest absolute score: its colours would only show rounding noise.
    (The last layer of a pre-LN Transformer with a final LayerNorm is always such a layer; see
    ``hytl-explain``.)

    :param panels: ``{title: (layers, tokens) scores}``, drawn left to right
    :param tokens: the names of the scored tokens (the columns)
    :param negligible: the fraction of the panel's largest absolute score below which a layer
        counts as ≈0
    :param floor: the absolute score below which a layer counts as ≈0 (scores are changes of
        the explained logit: a millionth of one is no contribution)
    """
    return _save(attcat_figure(panels, tokens, negligible, floor), path, tight=False)


def attcat_figure(
    panels: Mapping[str, np.ndarray], tokens: Sequence[str], negligible: float = 1e-3, floor: float = 1e-6
) -> plt.Figure:
    """The figure :func:`plot_attcat_heatmaps` writes (open: close it with ``plt.close``)."""
    arrays = {title: np.asarray(scores, dtype=float) for title, scores in panels.items()}
    layers = max((scores.shape[0] for scores in arrays.values()), default=1)
    figure, axes_row = plt.subplots(
        1,
        max(len(arrays), 1),
        figsize=((1.1 * len(tokens) + 2.4) * max(len(arrays), 1), 0.55 * layers + 2.6),
        squeeze=False,
        layout="constrained",
    )
    for axes, (title, scores) in zip(axes_row[0], arrays.items(), strict=False):
        largest = float(np.abs(scores).max()) if scores.size else 0.0
        scale = largest if largest > 0 else 1.0
        image = axes.imshow(scores, cmap="coolwarm", vmin=-scale, vmax=scale, aspect="auto")
        layer_largest = np.abs(scores).max(axis=1) if scores.size else np.zeros(0)
        for layer, layer_max in enumerate(layer_largest):
            if layer_max < max(negligible * largest, floor):
                axes.add_patch(
                    Rectangle(
                        (-0.5, layer - 0.5),
                        scores.shape[1],
                        1,
                        facecolor="#e0e0e0",
                        edgecolor="#9e9e9e",
                        hatch="//",
                        linewidth=0,
                    )
                )
                axes.text(
                    (scores.shape[1] - 1) / 2,
                    layer,
                    f"\u22480 (largest |score| {layer_max:.1g})",
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="#424242",
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 2},
                )
                continue
            for token, value in enumerate(scores[layer]):
                strong = abs(value) > 0.6 * scale
                axes.text(
                    token,
                    layer,
                    f"{value:+.2g}",
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="white" if strong else "black",
                )
        axes.set_xticks(range(len(tokens)), tokens, rotation=40, ha="right")
        axes.set_yticks(range(scores.shape[0]), [f"layer {i + 1}" for i in range(scores.shape[0])])
        axes.set_title(title, fontsize=10)
        colour_bar = figure.colorbar(image, ax=axes, shrink=0.9, pad=0.02)
        colour_bar.set_label("AttCAT score (raw)")
    return figure
