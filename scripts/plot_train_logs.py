"""Plot logged training values (``train/*``, ``rollout/*``) of run folders against low-level steps.

Reads each run's SB3 CSV logs (``RUN/logs/session_*/progress.csv``, every session of a resumed
run in order) and draws one panel per key, one line per run, four panels a row. A key
``eval/<column>`` reads a column of the run's ``evaluations.csv`` (``eval/success_rate``,
``eval/mean_return``); a key ``"A - B"`` draws the difference of two logged keys where both were
logged (``"train/q_grasp - train/q_atomic"``: how far the critic values ``grasp`` below
``atomic``). Used for the learner diagnosis in ``docs/learning/ablations.md`` and the
Stack screens of ``docs/learning/stack.md``::

    python scripts/plot_train_logs.py ~/hytl-runs/screen/base-s0 ~/hytl-runs/screen/uexl-s1 \\
        --labels cpu-maple cpu --out docs/learning/lift_temperatures.png

``--table-every N`` also writes a Markdown table beside the figure (``FIGURE.md``): per run and
window of ``N`` low-level steps, each key's mean over the values logged in that window.
``--max-steps N`` keeps the values logged up to ``N`` low-level steps (runs of different
lengths compared over the shorter one's budget).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from hytl_envs.console import ScriptParser, positive_int

DEFAULT_KEYS = (
    "train/entropy_discrete",
    "train/ent_coef_discrete",
    "train/q_value",
    "rollout/success_rate",
)
STEP_KEY = "time/low_level_steps"
#: Keys under this prefix are columns of the run's ``evaluations.csv``.
EVAL_PREFIX = "eval/"
PANELS_PER_ROW = 4


DIFFERENCE = " - "


def read_log(run_dir: Path, keys: tuple[str, ...]) -> dict[str, tuple[list[float], list[float]]]:
    """``{key: (low-level steps, values)}`` over every logging session of a run."""
    differences = [key for key in keys if DIFFERENCE in key]
    parts = tuple(part for key in differences for part in key.split(DIFFERENCE))
    plain = tuple(dict.fromkeys(key for key in (*keys, *parts) if DIFFERENCE not in key))
    curves = _read_plain(run_dir, plain)
    for key in differences:
        first, second = (dict(zip(*curves[part], strict=True)) for part in key.split(DIFFERENCE))
        steps = [step for step in first if step in second]
        curves[key] = (steps, [first[step] - second[step] for step in steps])
    return {key: curves[key] for key in keys}


def _read_plain(run_dir: Path, keys: tuple[str, ...]) -> dict[str, tuple[list[float], list[float]]]:
    sessions = sorted(run_dir.glob("logs/session_*/progress.csv"), key=lambda p: int(p.parent.name[8:]))
    if not sessions:
        raise ValueError(f"{run_dir} has no logs/session_*/progress.csv")
    curves: dict[str, tuple[list[float], list[float]]] = {key: ([], []) for key in keys}
    evaluation_keys = [key for key in keys if key.startswith(EVAL_PREFIX)]
    if evaluation_keys:
        path = run_dir / "evaluations.csv"
        if not path.is_file():
            raise ValueError(f"{run_dir} has no evaluations.csv (for {', '.join(evaluation_keys)})")
        with path.open(newline="") as file:
            for row in csv.DictReader(file):
                for key in evaluation_keys:
                    if row.get(key[len(EVAL_PREFIX) :]):
                        curves[key][0].append(float(row["low_level_steps"]))
                        curves[key][1].append(float(row[key[len(EVAL_PREFIX) :]]))
    training_keys = [key for key in keys if key not in evaluation_keys]  # eval/* is read once, above
    for path in sessions:
        with path.open(newline="") as file:
            for row in csv.DictReader(file):
                if not row.get(STEP_KEY):
                    continue
                for key in training_keys:
                    if row.get(key):
                        curves[key][0].append(float(row[STEP_KEY]))
                        curves[key][1].append(float(row[key]))
    return curves


def up_to(
    curves: dict[str, tuple[list[float], list[float]]], max_steps: float
) -> dict[str, tuple[list[float], list[float]]]:
    """The curves' points logged at or before ``max_steps`` low-level steps."""
    kept = {}
    for key, (steps, values) in curves.items():
        pairs = [(step, value) for step, value in zip(steps, values, strict=True) if step <= max_steps]
        kept[key] = ([step for step, _ in pairs], [value for _, value in pairs])
    return kept


def window_means(
    curves: dict[str, tuple[list[float], list[float]]], window: int
) -> dict[int, dict[str, float]]:
    """``{window start: {key: mean of its values logged in [start, start + window)}}``."""
    sums: dict[int, dict[str, list[float]]] = {}
    for key, (steps, values) in curves.items():
        for step, value in zip(steps, values, strict=True):
            sums.setdefault(int(step // window) * window, {}).setdefault(key, []).append(value)
    return {start: {key: sum(v) / len(v) for key, v in row.items()} for start, row in sorted(sums.items())}


def markdown_table(labels: list[str], logs: list, keys: list[str], window: int) -> str:
    lines = ["| run | low-level steps | " + " | ".join(keys) + " |", "|---|---|" + "---|" * len(keys)]
    for label, curves in zip(labels, logs, strict=True):
        for start, means in window_means(curves, window).items():
            cells = [f"{means[key]:.3g}" if key in means else "–" for key in keys]
            lines.append(
                f"| {label} | {start // 1000}k–{(start + window) // 1000}k | " + " | ".join(cells) + " |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = ScriptParser(description=__doc__.splitlines()[0])  # a bad argument: one line, exit 2
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    parser.add_argument("--labels", nargs="+", help="one legend label per run (default: folder names)")
    parser.add_argument("--keys", nargs="+", default=list(DEFAULT_KEYS), help="logged keys, one panel each")
    parser.add_argument("--out", type=Path, required=True, help="figure file (.png)")
    parser.add_argument(
        "--table-every",
        type=positive_int,
        metavar="N",
        help="also write FIGURE.md: window means every N steps",
    )
    parser.add_argument(
        "--max-steps", type=positive_int, metavar="N", help="only the values logged up to N low-level steps"
    )
    args = parser.parse_args(argv)
    labels = args.labels or [run.name for run in args.runs]
    if len(labels) != len(args.runs):
        parser.error(f"{len(labels)} labels for {len(args.runs)} runs")
    try:
        logs = [read_log(run, tuple(args.keys)) for run in args.runs]
        if args.max_steps:
            logs = [up_to(curves, args.max_steps) for curves in logs]
    except (OSError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(len(args.keys), PANELS_PER_ROW)
    rows = -(-len(args.keys) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.4 * rows), squeeze=False)
    for ax in axes.flat[len(args.keys) :]:
        ax.set_visible(False)
    for ax, key in zip(axes.flat, args.keys, strict=False):
        for label, curves in zip(labels, logs, strict=True):
            steps, values = curves[key]
            ax.plot([s / 1000 for s in steps], values, label=label, linewidth=1.4)
        ax.set_title(key)
        ax.set_xlabel("low-level steps (thousands)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    if args.table_every:
        table = args.out.with_suffix(".md")
        table.write_text(markdown_table(labels, logs, list(args.keys), args.table_every))
        print(f"wrote {table}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
