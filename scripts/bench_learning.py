"""Learning benchmark: ``hytl`` and ``maple`` on every task, as curves of evaluation success.

Each (task, method, seed) is one ``hytl-train`` run (the same machinery as the command line)
in ``OUT/TASK/METHOD-seedN``, with the ``cpu`` profile and the default env settings, evaluated
every ``--eval-every`` low-level steps with ``--eval-episodes`` deterministic episodes. Up to
``--jobs`` runs train at once. A run folder that already exists is continued with
``hytl-train --resume`` (a finished one is left as it is), so a long benchmark spans several
sittings: rerun the same command.

A ``--variant NAME`` with its own ``hytl-train`` options after ``--`` (an ablation) trains into
``OUT/TASK/METHOD-NAME-seedN`` and is reported as its own method. When the runs are done (or
with ``--report`` alone) it writes, for every run folder under ``OUT/TASK``, to ``--docs``:

- ``TASK-METHOD-seedN.csv``: each run's ``evaluations.csv``, with the wall-clock seconds;
- ``learning_curves.png``: success rate and normalized reward (mean reward per primitive call
  over the task's largest shaped reward) against low-level steps, one column per task, the
  mean over seeds with the seeds' range shaded;
- ``learning_results.md``: per task and method, the seeds, the low-level steps reached, the
  success of the last three evaluations, the first evaluation with success >= 0.5 and >= 0.9,
  and the wall-clock.

Usage (hours of CPU time for the full set; see docs/performance.md for the measured results)::

    python scripts/bench_learning.py                                   # every task, 2 seeds
    python scripts/bench_learning.py --tasks HyTL-Lift-v0 --seeds 0 1 --algos hytl
    python scripts/bench_learning.py --report                          # figure and table only
    python scripts/bench_learning.py --tasks HyTL-Lift-v0 --algos hytl --seeds 0 \
        --variant no-guidance -- --waypoint-shaping-weight 0          # the guidance ablation
    python scripts/bench_learning.py --tasks HyTL-Lift-v0 --steps 5000 --eval-every 2500 --out /tmp/b
"""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
import time
from argparse import Namespace
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from hytl_envs.console import ScriptParser, env_id, positive_int
from hytl_envs.registration import ENV_IDS, MAX_TASK_REWARD
from hytl_sb3.metrics import first_step_at_level
from hytl_sb3.presets import PRESETS, PROFILES
from hytl_sb3.runs import RunFolder
from hytl_sb3.runs.exported import exported_name

#: Low-level steps per run by default: the budgets of docs/learning (Lift 100k, Stack 300k) and what a
#: few hours of two CPU cores allow for the other three.
DEFAULT_STEPS = {
    "HyTL-Lift-v0": 100_000,
    "HyTL-Stack-v0": 300_000,
    "HyTL-NutAssembly-v0": 150_000,
    "HyTL-Cleanup-v0": 150_000,
    "HyTL-PegInsertion-v0": 150_000,
}


def run_dir_of(out: Path, task: str, algo: str, seed: int, variant: str = "") -> Path:
    """``OUT/TASK/ALGO-seedN``, or ``OUT/TASK/ALGO-VARIANT-seedN`` for a named variant."""
    return out / task / (f"{algo}-{variant}-seed{seed}" if variant else f"{algo}-seed{seed}")


def train_command(task: str, algo: str, seed: int, steps: int, args: Namespace, run_dir: Path) -> list[str]:
    """The hytl-train command that starts or continues one run."""
    common = ["--threads", "1", "--no-progress"]
    if RunFolder(run_dir).is_run():
        return [
            sys.executable,
            "-m",
            "hytl_sb3.cli.train",
            "--resume",
            str(run_dir),
            "--steps",
            str(steps),
            *common,
        ]
    return [
        sys.executable, "-m", "hytl_sb3.cli.train",
        "--env", task, "--algo", algo, "--profile", args.profile, "--steps", str(steps),
        "--seed", str(seed), "--out", str(run_dir), "--eval-every", str(args.eval_every),
        "--eval-episodes", str(args.eval_episodes), "--checkpoint-every", str(args.eval_every),
        *common, *args.extra,
    ]  # fmt: skip


def finished(run_dir: Path, steps: int) -> bool:
    """The run has its final model and its last evaluation at or beyond ``steps``."""
    run = RunFolder(run_dir)
    rows = read_rows(run.evaluations_file)
    return run.final_model.is_file() and bool(rows) and float(rows[-1]["low_level_steps"]) >= steps


def train_one(task: str, algo: str, seed: int, steps: int, args: Namespace) -> str:
    run_dir = run_dir_of(args.out, task, algo, seed, args.variant)
    if finished(run_dir, steps):
        return f"{run_dir}: already finished"
    command = train_command(task, algo, seed, steps, args, run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    log = run_dir.parent / f"{run_dir.name}.log"
    start = time.perf_counter()
    with log.open("a") as handle:
        result = subprocess.run(command, stdout=handle, stderr=subprocess.STDOUT, check=False)
    seconds = time.perf_counter() - start
    if result.returncode != 0:
        return f"{run_dir}: hytl-train exited with {result.returncode} after {seconds:.0f} s (see {log})"
    return f"{run_dir}: {seconds:.0f} s"


def read_rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def training_seconds(run_dir: Path) -> float:
    """Wall-clock seconds of a run's training, summed over its sessions (SB3's time_elapsed)."""
    total = 0.0
    for session in RunFolder(run_dir).session_dirs():
        progress = session / "progress.csv"
        elapsed = [
            float(row["time/time_elapsed"]) for row in read_rows(progress) if row.get("time/time_elapsed")
        ]
        total += max(elapsed, default=0.0)
    return total


def first_at(steps: np.ndarray, success: np.ndarray, level: float) -> str:
    step = first_step_at_level(steps, success, level)
    return "not reached" if step is None else str(step)


def report(args: Namespace) -> None:
    """Copy the evaluations, draw the figure and write the table of every run under ``--out``."""
    from hytl_sb3.analysis.plots import plot_curve_grid

    args.docs.mkdir(parents=True, exist_ok=True)
    success: dict[str, dict[str, list]] = {}
    reward: dict[str, dict[str, list]] = {}
    lines = [
        "| task | method | seeds | low-level steps | success, last 3 evaluations (per seed) "
        "| first success ≥ 0.5 | first success ≥ 0.9 | final normalized reward | wall-clock per run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for task in args.tasks:
        labels: dict[str, list[tuple[int, Path]]] = {}
        for run_dir in sorted((args.out / task).glob("*-seed*")):
            label, _, seed = run_dir.name.rpartition("-seed")
            if run_dir.is_dir() and seed.isdigit() and int(seed) in args.seeds:
                labels.setdefault(label, []).append((int(seed), run_dir))
        for algo, run_dirs in labels.items():
            runs = []
            for seed, run_dir in run_dirs:
                rows = read_rows(RunFolder(run_dir).evaluations_file)
                if not rows:
                    continue
                runs.append((seed, rows, training_seconds(run_dir)))
                shutil.copyfile(
                    RunFolder(run_dir).evaluations_file,
                    args.docs / exported_name({"env_id": task, "algo": algo, "seed": seed}),
                )
            if not runs:
                continue
            for _, rows, _ in runs:
                steps = np.array([float(row["low_level_steps"]) for row in rows])
                rate = np.array([float(row["success_rate"]) for row in rows])
                normalized = (
                    np.array([float(row["mean_step_reward"]) for row in rows]) / MAX_TASK_REWARD[task]
                )
                success.setdefault(task, {}).setdefault(algo, []).append((steps, rate))
                reward.setdefault(task, {}).setdefault(algo, []).append((steps, normalized))
            last3 = "; ".join(
                ", ".join(f"{float(row['success_rate']):.1f}" for row in rows[-3:]) for _, rows, _ in runs
            )
            reached_half = ", ".join(first_at(steps, rate, 0.5) for steps, rate in success[task][algo])
            reached_most = ", ".join(first_at(steps, rate, 0.9) for steps, rate in success[task][algo])
            final_reward = ", ".join(f"{curve[1][-1]:.2f}" for curve in reward[task][algo])
            steps_reached = ", ".join(f"{float(rows[-1]['low_level_steps']):.0f}" for _, rows, _ in runs)
            wall = ", ".join(f"{seconds / 60:.0f} min" if seconds else "–" for _, _, seconds in runs)
            seeds = ", ".join(str(seed) for seed, _, _ in runs)
            lines.append(
                f"| {task} | {algo} | {seeds} | {steps_reached} | {last3} | {reached_half} | {reached_most} "
                f"| {final_reward} | {wall} |"
            )
    if not success:
        raise SystemExit(f"no run under {args.out} has evaluations yet")
    figure = plot_curve_grid(
        {"evaluation success rate": success, "normalized reward per call": reward},
        args.docs / "learning_curves.png",
        band="range",
        ylims={"evaluation success rate": (-0.05, 1.05)},
    )
    table = args.docs / "learning_results.md"
    table.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {figure}, {table} and the per-run CSVs in {args.docs}")


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", type=env_id, default=list(ENV_IDS))
    parser.add_argument("--algos", nargs="+", default=["hytl", "maple"], choices=list(PRESETS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument(
        "--steps",
        type=positive_int,
        help="low-level steps per run (default: per task, Lift 100k, Stack 300k, others 150k)",
    )
    parser.add_argument(
        "--eval-every", type=positive_int, default=5_000, help="low-level steps between evaluations"
    )
    parser.add_argument("--eval-episodes", type=positive_int, default=10)
    parser.add_argument(
        "--profile", default="cpu", choices=list(PROFILES), help="hytl-train --profile of new runs"
    )
    parser.add_argument("--jobs", type=positive_int, default=2, help="runs training at once (one core each)")
    parser.add_argument("--out", type=Path, default=Path("runs/bench_learning"), help="folder of the runs")
    parser.add_argument("--docs", type=Path, default=Path("docs/learning"), help="folder of the results")
    parser.add_argument(
        "--variant",
        default="",
        help="name of a variant of the methods (its runs go to ALGO-VARIANT-seedN; give its options after --)",
    )
    parser.add_argument(
        "--report",
        action="store_true",
        help="only write the figure and table (of every run folder under --out)",
    )
    parser.add_argument("extra", nargs="*", help="further hytl-train options of new runs, after --")
    args = parser.parse_args()

    if not args.report:
        jobs = [
            (task, algo, seed, args.steps or DEFAULT_STEPS[task])
            for task in args.tasks
            for algo in args.algos
            for seed in args.seeds
        ]
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            for message in pool.map(lambda job: train_one(*job, args), jobs):
                print(message, flush=True)
    report(args)


if __name__ == "__main__":
    main()
