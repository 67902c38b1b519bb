"""Profile one ``hytl-train`` epoch: time in the env, in gradient steps, and elsewhere.

MAPLE's epoch is 3000 low-level steps of env interaction and the gradient steps that come with
them (one per primitive call with the presets). This runs exactly that through the
``hytl-train`` machinery (:func:`hytl_sb3.cli.train.train`) under :mod:`cProfile`, with a small
``learning_starts`` so that the gradient steps start almost at once, no evaluation and no
intermediate checkpoint, and splits the wall-clock into

- env: ``HyTLEnv.step`` and ``HyTLEnv.reset`` (primitives, physics, labels, observation);
- gradient steps: ``HybridSAC.train`` (replay sampling, forward, backward, optimizer);
- the rest of the epoch: the rest of ``HybridSAC.learn`` (action prediction, replay
  insertion, waypoints, callbacks, logger, VecEnv plumbing);
- one-off set-up and final save: everything outside ``learn`` (imports, env constructions,
  the model's build, the run folder and the final save);

then prints the functions that take the most time by themselves.

Usage::

    python scripts/profile_train.py                          # hytl on HyTL-Stack-v0, 3000 steps
    python scripts/profile_train.py --algo maple --top 40
"""

from __future__ import annotations

import cProfile
import pstats
import tempfile
import time
from pathlib import Path
from typing import Any

from hytl_envs.console import ScriptParser, env_id, positive_int
from hytl_sb3.cli.train import train
from hytl_sb3.presets import PRESETS


def parts() -> dict[str, list[Any]]:
    """The functions whose cumulative time makes up each part within the epoch (none calls another)."""
    from hytl_envs.env import HyTLEnv
    from hytl_sb3.hybrid_sac import HybridSAC

    return {"env": [HyTLEnv.step, HyTLEnv.reset], "gradient steps": [HybridSAC.train]}


def epoch() -> list[Any]:
    """The function whose cumulative time is the epoch: SB3's ``learn`` (set-up and save are outside)."""
    from hytl_sb3.hybrid_sac import HybridSAC

    return [HybridSAC.learn]


def cumulative(stats: pstats.Stats, functions: list[Any]) -> tuple[float, int]:
    """Summed cumulative time and calls of ``functions`` in the profile."""
    wanted = {(f.__code__.co_filename, f.__code__.co_firstlineno, f.__name__) for f in functions}
    seconds, calls = 0.0, 0
    for key, (primitive_calls, _, _, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        if key in wanted:
            seconds += cumtime
            calls += primitive_calls
    return seconds, calls


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", type=env_id, default="HyTL-Stack-v0")
    parser.add_argument("--algo", default="hytl", choices=list(PRESETS))
    parser.add_argument(
        "--steps", type=positive_int, default=3000, help="low-level steps (MAPLE's epoch: 3000)"
    )
    parser.add_argument(
        "--learning-starts", type=positive_int, default=50, help="random primitive calls first"
    )
    parser.add_argument(
        "--threads", type=positive_int, default=1, help="torch threads (the machine has 2 cores)"
    )
    parser.add_argument("--top", type=positive_int, default=25, help="functions listed by own time")
    parser.add_argument("--out", type=Path, default=None, help="where to keep the .prof file")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as run_dir:
        argv = [
            "--env", args.env, "--algo", args.algo, "--steps", str(args.steps), "--seed", "0",
            "--out", str(Path(run_dir) / "run"), "--learning-starts", str(args.learning_starts),
            "--eval-every", str(10 * args.steps), "--checkpoint-every", str(10 * args.steps),
            "--threads", str(args.threads), "--no-progress",
        ]  # fmt: skip
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.runcall(train, argv)
        total = time.perf_counter() - start
    if args.out is not None:
        profiler.dump_stats(args.out)

    stats = pstats.Stats(profiler)
    profiled_total = stats.total_tt  # type: ignore[attr-defined]
    print(f"\nhytl-train --env {args.env} --algo {args.algo} --steps {args.steps} "
          f"--learning-starts {args.learning_starts} --threads {args.threads}: {total:.1f} s wall-clock")  # fmt: skip
    in_epoch, _ = cumulative(stats, epoch())
    shares = {}
    for label, functions in parts().items():
        seconds, calls = cumulative(stats, functions)
        shares[f"{label} ({calls} calls)"] = seconds
    shares["rest of the epoch"] = in_epoch - sum(shares.values())
    shares["set-up and final save"] = profiled_total - in_epoch
    for label, seconds in shares.items():
        print(f"  {label:<32}{seconds:8.2f} s  {seconds / profiled_total:6.1%}")
    print("  (shares of the profiled time; cProfile's own overhead inflates Python-heavy parts)\n")
    stats.sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
