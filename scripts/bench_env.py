"""Benchmark the HyTL envs against stock robosuite: low-level control steps per second and reset time.

For each task, in one process:

- HyTL env executing random primitives (``action_space.sample()``), counting the low-level
  control steps the primitives report;
- stock robosuite of the same task with the same controller (OSC_POSE, absolute world-frame
  goals) and control frequency, stepping random actions with its default observables
  (Cleanup and Peg Insertion, which robosuite 1.5 lacks: the HyTL robosuite model, stepped
  by robosuite's own ``env.step`` with its observables);
- reset time of both (stock with ``hard_reset=False`` as the HyTL env, and with robosuite's
  default ``hard_reset=True``).

Both sides are warmed up first (robosuite's numba kernels compile on first use).

Usage::

    python scripts/bench_env.py                  # all five tasks
    python scripts/bench_env.py --steps 1000 --tasks HyTL-Lift-v0
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.core import controller_config


def robosuite_kwargs(hard_reset: bool) -> dict[str, Any]:
    """The settings the HyTL envs run robosuite with (robosuite's own stepping and observables)."""
    return {
        "robots": "Panda",
        "controller_configs": controller_config("Panda"),
        "use_camera_obs": False,
        "has_renderer": False,
        "has_offscreen_renderer": False,
        "reward_shaping": True,
        "reward_scale": 5.0,
        "control_freq": 10,
        "ignore_done": True,
        "hard_reset": hard_reset,
        "seed": 0,
    }


def stock_lift(hard_reset: bool) -> Any:
    from robosuite.environments.manipulation.lift import Lift

    return Lift(**robosuite_kwargs(hard_reset))


def stock_stack(hard_reset: bool) -> Any:
    from robosuite.environments.manipulation.stack import Stack

    return Stack(**robosuite_kwargs(hard_reset))


def stock_nut_assembly(hard_reset: bool) -> Any:
    from robosuite.environments.manipulation.nut_assembly import NutAssemblyRound

    return NutAssemblyRound(**robosuite_kwargs(hard_reset))


def hytl_cleanup_model(hard_reset: bool) -> Any:
    # robosuite 1.5 has no Cleanup: robosuite's own env.step on the HyTL model stands in.
    from hytl_envs.tasks.models import HyTLCleanupTask

    return HyTLCleanupTask(**robosuite_kwargs(hard_reset))


def hytl_peg_insertion_model(hard_reset: bool) -> Any:
    # robosuite 1.5 has only the two-arm peg-in-hole: robosuite's own env.step on the HyTL model.
    from hytl_envs.tasks.models import HyTLPegInsertionTask

    return HyTLPegInsertionTask(**robosuite_kwargs(hard_reset))


#: HyTL id -> factory of the stock robosuite env it is compared with (for the two tasks that
#: robosuite 1.5 lacks, the HyTL robosuite model stepped by robosuite's own ``env.step``).
STOCK: dict[str, Callable[[bool], Any]] = {
    "HyTL-Lift-v0": stock_lift,
    "HyTL-Stack-v0": stock_stack,
    "HyTL-NutAssembly-v0": stock_nut_assembly,
    "HyTL-Cleanup-v0": hytl_cleanup_model,
    "HyTL-PegInsertion-v0": hytl_peg_insertion_model,
}


class HyTLRunner:
    """Times a HyTL env executing random primitives, one episode per call."""

    def __init__(self, env_id: str, seed: int) -> None:
        self.env = gymnasium.make(env_id, seed=seed).unwrapped
        self.env.action_space.seed(seed)
        self.env.reset(seed=seed)
        self.run(20)  # warm-up: robosuite's numba kernels compile on first use

    def run(self, max_calls: int = 10**9) -> tuple[int, float]:
        """One episode of random primitives: (low-level steps, seconds), resets excluded."""
        env, steps, elapsed = self.env, 0, 0.0
        for _ in range(max_calls):
            action = env.action_space.sample()
            start = time.perf_counter()
            _, _, terminated, truncated, info = env.step(action)
            elapsed += time.perf_counter() - start
            steps += info["low_level_steps"]
            if terminated or truncated:
                break
        env.reset()
        return steps, elapsed

    def reset_ms(self, resets: int, seed: int) -> float:
        times = []
        for i in range(resets):
            start = time.perf_counter()
            self.env.reset(seed=seed + i)
            times.append(time.perf_counter() - start)
        return 1e3 * float(np.median(times))


class StockRunner:
    """Times a stock robosuite env stepping random actions, 150-step episodes."""

    def __init__(self, factory: Callable[[bool], Any], seed: int) -> None:
        self.factory = factory
        self.env = factory(False)
        self.rng = np.random.default_rng(seed)
        self.low, self.high = self.env.action_spec
        self.env.reset()
        for _ in range(20):  # warm-up
            self.env.step(self.rng.uniform(self.low, self.high))
        self.env.reset()

    def run(self, steps: int = 150) -> tuple[int, float]:
        actions = self.rng.uniform(self.low, self.high, size=(steps, len(self.low)))
        start = time.perf_counter()
        for action in actions:
            self.env.step(action)
        elapsed = time.perf_counter() - start
        self.env.reset()
        return steps, elapsed

    def reset_ms(self, resets: int, hard: bool = False) -> float:
        env = self.factory(True) if hard else self.env
        env.reset()
        times = []
        for _ in range(resets):
            start = time.perf_counter()
            env.reset()
            times.append(time.perf_counter() - start)
        return 1e3 * float(np.median(times))


def bench(env_id: str, steps: int, resets: int, seed: int) -> dict[str, float]:
    """Alternate HyTL and stock episodes so that load on the machine affects both alike."""
    hytl, stock = HyTLRunner(env_id, seed), StockRunner(STOCK[env_id], seed)
    totals = {"hytl_steps": 0, "hytl_s": 0.0, "stock_steps": 0, "stock_s": 0.0}
    while totals["hytl_steps"] < steps or totals["stock_steps"] < steps:
        done, seconds = hytl.run()
        totals["hytl_steps"] += done
        totals["hytl_s"] += seconds
        done, seconds = stock.run(min(done, 150) or 1)
        totals["stock_steps"] += done
        totals["stock_s"] += seconds
    return {
        "hytl_steps_per_s": totals["hytl_steps"] / totals["hytl_s"],
        "stock_steps_per_s": totals["stock_steps"] / totals["stock_s"],
        "hytl_reset_ms": hytl.reset_ms(resets, seed),
        "stock_reset_ms": stock.reset_ms(resets),
        "stock_hard_reset_ms": stock.reset_ms(max(3, resets // 10), hard=True),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="low-level control steps timed per env")
    parser.add_argument("--resets", type=int, default=50, help="resets timed per env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="*", default=list(STOCK), help="HyTL ids to benchmark")
    args = parser.parse_args()

    rows = [(env_id, bench(env_id, args.steps, args.resets, args.seed)) for env_id in args.tasks]

    substeps = 50  # MuJoCo substeps of 2 ms per 10 Hz control step
    print(
        f"\nlow-level control steps/s at 10 Hz ({substeps} MuJoCo substeps each), >= {args.steps} steps each"
    )
    header = (
        f"{'task':<22}{'HyTL steps/s':>14}{'stock steps/s':>15}{'ratio':>8}"
        f"{'HyTL reset':>12}{'stock reset':>13}{'ratio':>8}{'stock hard reset':>18}"
    )
    print(header)
    print("-" * len(header))
    for env_id, row in rows:
        print(
            f"{env_id:<22}{row['hytl_steps_per_s']:>14.1f}{row['stock_steps_per_s']:>15.1f}"
            f"{row['hytl_steps_per_s'] / row['stock_steps_per_s']:>7.2f}x"
            f"{row['hytl_reset_ms']:>10.2f}ms{row['stock_reset_ms']:>11.2f}ms"
            f"{row['stock_reset_ms'] / row['hytl_reset_ms']:>7.2f}x{row['stock_hard_reset_ms']:>16.1f}ms"
        )
    print("(reset ratio = stock time / HyTL time; > 1 means HyTL resets faster)")


if __name__ == "__main__":
    main()
