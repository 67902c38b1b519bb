"""Benchmark the HyTL envs against stock robosuite and the raw MuJoCo limit.

For each task, in one process:

- HyTL env executing random primitives (``action_space.sample()``), counting the low-level
  control steps the primitives report;
- stock robosuite of the same task with the same controller (OSC_POSE, absolute world-frame
  goals) and control frequency, stepping random actions with its default observables
  (Cleanup and Peg Insertion, which robosuite 1.5 lacks: the HyTL robosuite model, stepped
  by robosuite's own ``env.step`` with its observables);
- the raw MuJoCo limit: ``mujoco.mj_step`` on the HyTL env's own model, from the state its
  run ended in, as many substeps per control step as the controller takes, which bounds any
  controller;
- reset time of both (stock with ``hard_reset=False`` as the HyTL env, and with robosuite's
  default ``hard_reset=True``) and construction time of both;
- for one task (``--vec-task``), ``SubprocVecEnv`` with ``--workers`` HyTL envs against one
  env in this process, both stepping random flattened hybrid actions, counting low-level steps.

HyTL and stock episodes alternate and the raw limit is timed between them, so that load on
the machine affects all three alike (the machine is shared: compare the ratios of one run).
Every env is warmed up first (numba kernels compile or load from cache on first use).

Usage::

    python scripts/bench_env.py                  # all five tasks + the vector-env comparison
    python scripts/bench_env.py --steps 1000 --tasks HyTL-Lift-v0 --vec-seconds 0
    python scripts/bench_env.py --tasks --vec-seconds 20   # the vector-env comparison alone

How long: most of the time goes to stock robosuite (about a fifth of the HyTL env's speed);
Lift at ``--steps 1500 --resets 30`` took 44 s of CPU (80 s on a busy 2-core machine), so five
tasks at that budget and a 30-second vector comparison take more than 5 minutes, and the
defaults twice that. ``--tasks HyTL-Lift-v0 --vec-seconds 0`` times one task.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, positive_int, quiet_robosuite
from hytl_envs.console import env_id as hytl_id
from hytl_envs.simulation.arm import controller_config
from hytl_envs.wrappers import FlattenHybridAction


def robosuite_kwargs(hard_reset: bool) -> dict[str, Any]:
    """The settings the HyTL envs run robosuite with (robosuite's own stepping and observables)."""
    from hytl_envs.tasks.common import with_defaults

    return with_defaults(
        {"controller_configs": controller_config("Panda"), "hard_reset": hard_reset, "seed": 0}
    )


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
    from hytl_envs.tasks.cleanup import HyTLCleanupTask

    return HyTLCleanupTask(**robosuite_kwargs(hard_reset))


def hytl_peg_insertion_model(hard_reset: bool) -> Any:
    # robosuite 1.5 has only the two-arm peg-in-hole: robosuite's own env.step on the HyTL model.
    from hytl_envs.tasks.peg_insertion import HyTLPegInsertionTask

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
        # construction, timed on a second env once the imports are done
        start = time.perf_counter()
        gymnasium.make(env_id, seed=seed).close()
        self.construct_s = time.perf_counter() - start
        self.env.action_space.seed(seed)
        self.env.reset(seed=seed)
        self.run(20)  # warm-up: the numba kernels compile (or load from cache) on first use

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
        start = time.perf_counter()
        factory(False).close()
        self.construct_s = time.perf_counter() - start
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


class RawRunner:
    """Times bare ``mujoco.mj_step`` on the HyTL env's model: the physics limit of a control step."""

    def __init__(self, hytl_env: Any) -> None:
        import mujoco

        self._mujoco = mujoco
        self.sim_env = hytl_env.sim_env
        self.model = self.sim_env.sim.model._model
        self.data = mujoco.MjData(self.model)
        self.substeps = int(self.sim_env.control_timestep / self.sim_env.model_timestep)  # as robosuite

    def run(self, steps: int) -> tuple[int, float]:
        """``steps`` control steps' worth of substeps from the HyTL env's current state and controls."""
        source = self.sim_env.sim.data._data
        self.data.qpos[:], self.data.qvel[:], self.data.ctrl[:] = source.qpos, source.qvel, source.ctrl
        mj_step, model, data = self._mujoco.mj_step, self.model, self.data
        start = time.perf_counter()
        for _ in range(steps * self.substeps):
            mj_step(model, data)
        return steps, time.perf_counter() - start


def bench(env_id: str, steps: int, resets: int, seed: int) -> dict[str, float]:
    """Alternate HyTL, stock and raw runs so that load on the machine affects all three alike."""
    hytl, stock = HyTLRunner(env_id, seed), StockRunner(STOCK[env_id], seed)
    raw = RawRunner(hytl.env)
    totals = dict.fromkeys(("hytl_steps", "hytl_s", "stock_steps", "stock_s", "raw_steps", "raw_s"), 0.0)
    while totals["hytl_steps"] < steps or totals["stock_steps"] < steps:
        done, seconds = hytl.run()
        totals["hytl_steps"] += done
        totals["hytl_s"] += seconds
        # as many stock steps as HyTL took (one stock episode at most), never past the budget
        matched = max(1, min(done, 150, steps - int(totals["stock_steps"])))
        done, seconds = raw.run(matched)
        totals["raw_steps"] += done
        totals["raw_s"] += seconds
        done, seconds = stock.run(matched)
        totals["stock_steps"] += done
        totals["stock_s"] += seconds
    return {
        "substeps": raw.substeps,
        "hytl_steps_per_s": totals["hytl_steps"] / totals["hytl_s"],
        "stock_steps_per_s": totals["stock_steps"] / totals["stock_s"],
        "raw_steps_per_s": totals["raw_steps"] / totals["raw_s"],
        "hytl_reset_ms": hytl.reset_ms(resets, seed),
        "stock_reset_ms": stock.reset_ms(resets),
        "stock_hard_reset_ms": stock.reset_ms(max(3, resets // 10), hard=True),
        "hytl_construct_s": hytl.construct_s,
        "stock_construct_s": stock.construct_s,
    }


def make_flat_env(env_id: str, seed: int) -> Callable[[], gymnasium.Env]:
    def factory() -> gymnasium.Env:
        return FlattenHybridAction(gymnasium.make(env_id, seed=seed))

    return factory


def vec_steps_per_second(vec_env: Any, seconds: float, seed: int) -> tuple[float, float]:
    """Total low-level steps/s of ``vec_env`` stepping random actions (auto-resets included).

    Also returns the synchronous efficiency ``Σ steps / (n_envs · Σ max steps)``: a vector step
    waits for its longest primitive (1 to 25 low-level steps), so n workers cannot beat
    n × that efficiency whatever the cores.
    """
    vec_env.action_space.seed(seed)
    vec_env.reset()
    for _ in range(10):  # warm-up (numba cache load in each worker)
        vec_env.step(np.stack([vec_env.action_space.sample() for _ in range(vec_env.num_envs)]))
    steps, slowest, start = 0, 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        actions = np.stack([vec_env.action_space.sample() for _ in range(vec_env.num_envs)])
        _, _, _, infos = vec_env.step(actions)
        lengths = [info["low_level_steps"] for info in infos]
        steps += sum(lengths)
        slowest += max(lengths)
    return steps / (time.perf_counter() - start), steps / (vec_env.num_envs * slowest)


def bench_vec(env_id: str, workers: int, seconds: float, seed: int) -> tuple[float, float, float]:
    """(one env in this process, ``SubprocVecEnv`` of ``workers``): low-level steps/s, alternated
    twice, and the vector env's synchronous efficiency."""
    one = DummyVecEnv([make_flat_env(env_id, seed)])
    many = SubprocVecEnv([make_flat_env(env_id, seed + i) for i in range(workers)], start_method="fork")
    single_rates, vec_rates, efficiencies = [], [], []
    try:
        for _ in range(2):
            single_rates.append(vec_steps_per_second(one, seconds / 2, seed)[0])
            rate, efficiency = vec_steps_per_second(many, seconds / 2, seed)
            vec_rates.append(rate)
            efficiencies.append(efficiency)
    finally:
        one.close()
        many.close()
    return float(np.mean(single_rates)), float(np.mean(vec_rates)), float(np.mean(efficiencies))


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--steps", type=positive_int, default=3000, help="low-level control steps timed per env"
    )
    parser.add_argument("--resets", type=positive_int, default=50, help="resets timed per env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="*", type=hytl_id, default=list(STOCK), help="HyTL ids to benchmark")
    parser.add_argument(
        "--vec-task", type=hytl_id, default="HyTL-Stack-v0", help="task of the vector-env comparison"
    )
    parser.add_argument("--workers", type=positive_int, default=2, help="SubprocVecEnv workers")
    parser.add_argument(
        "--vec-seconds",
        type=float,
        default=40.0,
        help="seconds per side of the vector-env comparison (0: skip)",
    )
    parser.add_verbose()
    args = parser.parse_args()
    if args.vec_seconds < 0:
        parser.error(f"--vec-seconds must be 0 (skip) or more, got {args.vec_seconds}")
    if not args.tasks and args.vec_seconds == 0:
        parser.error("nothing to benchmark: name --tasks, or give --vec-seconds above 0")
    quiet_robosuite(verbose=args.verbose)
    load_before = os.getloadavg()

    rows = [(env_id, bench(env_id, args.steps, args.resets, args.seed)) for env_id in args.tasks]

    if rows:  # none for --tasks alone (the vector-env comparison only)
        print(
            f"\nlow-level control steps/s at 10 Hz, >= {args.steps} steps each (load avg before {load_before[0]:.2f})"
        )
        header = (
            f"{'task':<22}{'sub':>4}{'HyTL':>9}{'stock':>9}{'raw limit':>11}"
            f"{'HyTL/stock':>12}{'HyTL/limit':>12}{'reset':>9}{'stock':>9}{'hard':>9}{'build':>8}{'stock':>8}"
        )
        print(header)
        print("-" * len(header))
        for env_id, row in rows:
            print(
                f"{env_id:<22}{row['substeps']:>4}{row['hytl_steps_per_s']:>9.1f}{row['stock_steps_per_s']:>9.1f}"
                f"{row['raw_steps_per_s']:>11.1f}"
                f"{row['hytl_steps_per_s'] / row['stock_steps_per_s']:>11.2f}x"
                f"{row['hytl_steps_per_s'] / row['raw_steps_per_s']:>12.1%}"
                f"{row['hytl_reset_ms']:>7.2f}ms{row['stock_reset_ms']:>7.2f}ms{row['stock_hard_reset_ms']:>7.0f}ms"
                f"{row['hytl_construct_s']:>7.2f}s{row['stock_construct_s']:>7.2f}s"
            )
        print(
            "HyTL: random primitives, fast loop; stock: robosuite env.step, random actions; raw limit: "
            "mj_step on the same model / substeps.\nTargets: HyTL/stock >= 3x, HyTL/limit >= 50 %, "
            "HyTL reset <= 5 ms (reset: median; hard: stock hard_reset=True; build: construction)."
        )
    if args.vec_seconds > 0:
        single, vectorised, efficiency = bench_vec(args.vec_task, args.workers, args.vec_seconds, args.seed)
        print(
            f"\n{args.vec_task}, random flattened actions, low-level steps/s in total: one env {single:.1f}, "
            f"SubprocVecEnv({args.workers}) {vectorised:.1f}: {vectorised / single:.2f}x (target >= 1.7x); "
            f"synchronous efficiency {efficiency:.2f}, so at most {args.workers * efficiency:.2f}x on idle cores"
        )
    print(f"load avg after: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
