"""Learning benchmark: success rate of ``hytl`` and ``maple`` against low-level steps and wall-clock (issue 7).

Each (method, seed) is one ``hytl-train`` run in its own process (the same machinery as the
command line), evaluated every ``--eval-every`` low-level steps with ``--eval-episodes``
deterministic episodes. While a run trains, its ``evaluations.csv`` is watched and every new row
is stamped with the wall-clock since the run started. The script prints, per method, the success
rate at each evaluation (mean over seeds, with each seed's value), the wall-clock, and the first
low-level step count at which the mean success rate reached ``--target``.

Target (performance.md): ``hytl`` success >= 0.9 within 150 k low-level steps on HyTL-Lift-v0.

Usage (by hand: the full benchmark is hours of CPU time)::

    python scripts/bench_learning.py                              # 150k steps, 2 seeds each
    python scripts/bench_learning.py --steps 5000 --seeds 0 --eval-every 2500 --eval-episodes 3
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

EVALUATIONS = "evaluations.csv"  # hytl_sb3.cli.common.EVALUATIONS (not imported: no torch here)


def run_training(
    algo: str, seed: int, args: argparse.Namespace, run_dir: Path
) -> tuple[list[dict[str, float]], float]:
    """Train one (method, seed); returns its evaluation rows (with ``wall_clock_s``) and total seconds."""
    command = [
        sys.executable, "-m", "hytl_sb3.cli.train",
        "--env", args.env, "--algo", algo, "--steps", str(args.steps), "--seed", str(seed),
        "--out", str(run_dir), "--eval-every", str(args.eval_every),
        "--eval-episodes", str(args.eval_episodes), "--threads", str(args.threads), "--no-progress",
        *args.extra,
    ]  # fmt: skip
    csv_path = run_dir / EVALUATIONS
    rows: list[dict[str, float]] = []
    start = time.perf_counter()
    with subprocess.Popen(command, stdout=subprocess.DEVNULL) as process:
        while True:
            finished = process.poll() is not None
            rows = read_new_rows(csv_path, rows, time.perf_counter() - start)
            if finished:
                break
            time.sleep(0.5)
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed with exit status {process.returncode}")
    return rows, time.perf_counter() - start


def read_new_rows(csv_path: Path, rows: list[dict[str, float]], elapsed: float) -> list[dict[str, float]]:
    """``rows`` plus the rows of ``csv_path`` not seen yet, stamped with ``elapsed``."""
    if not csv_path.is_file():
        return rows
    with csv_path.open(newline="") as handle:
        records = list(csv.DictReader(handle))
    new = [
        {"low_level_steps": float(record["low_level_steps"]), "success_rate": float(record["success_rate"]),
         "mean_return": float(record["mean_return"]), "wall_clock_s": elapsed}
        for record in records[len(rows) :]
    ]  # fmt: skip
    return rows + new


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="HyTL-Lift-v0")
    parser.add_argument("--algos", nargs="+", default=["hytl", "maple"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--steps", type=int, default=150_000, help="low-level steps per run")
    parser.add_argument("--eval-every", type=int, default=15_000, help="low-level steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="torch threads per run")
    parser.add_argument("--target", type=float, default=0.9, help="success rate to report reaching")
    parser.add_argument("--out", type=Path, default=Path("runs/bench_learning"), help="folder of the runs")
    parser.add_argument(
        "extra", nargs="*", help="further hytl-train options after --, e.g. -- --batch-size 256"
    )
    args = parser.parse_args()
    stamp = time.strftime("%Y%m%d-%H%M%S")

    results: dict[str, list[tuple[list[dict[str, float]], float]]] = {}
    for algo in args.algos:
        for seed in args.seeds:
            run_dir = args.out / f"{stamp}-{algo}-seed{seed}"
            rows, seconds = run_training(algo, seed, args, run_dir)
            results.setdefault(algo, []).append((rows, seconds))
            print(f"{algo} seed {seed}: {seconds:.0f} s wall-clock, {len(rows)} evaluations ({run_dir})")

    print(
        f"\n{args.env}, {args.steps} low-level steps, seeds {args.seeds}, {args.eval_episodes} eval episodes"
    )
    for algo, runs in results.items():
        n_evals = min(len(rows) for rows, _ in runs)
        print(f"\n{algo}: wall-clock per run {', '.join(f'{seconds:.0f} s' for _, seconds in runs)}")
        print(f"  {'low-level steps':>16}{'success (mean)':>16}{'per seed':>20}{'wall-clock (mean)':>20}")
        reached = None
        for index in range(n_evals):
            steps = runs[0][0][index]["low_level_steps"]
            success = [rows[index]["success_rate"] for rows, _ in runs]
            wall = np.mean([rows[index]["wall_clock_s"] for rows, _ in runs])
            per_seed = " ".join(f"{value:.2f}" for value in success)
            print(f"  {steps:>16.0f}{np.mean(success):>16.2f}{per_seed:>20}{wall:>18.0f} s")
            if reached is None and np.mean(success) >= args.target:
                reached = (steps, wall)
        if reached is None:
            print(f"  mean success never reached {args.target} within {args.steps} low-level steps")
        else:
            print(f"  mean success >= {args.target} at {reached[0]:.0f} low-level steps, {reached[1]:.0f} s")


if __name__ == "__main__":
    main()
