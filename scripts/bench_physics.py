"""Benchmark FastController against robosuite's env.step and the raw MuJoCo limit.

In one process, on a stock robosuite task (Panda, OSC_POSE with absolute world-frame goals,
10 Hz: 50 substeps of 2 ms), for the same random actions (workspace goals, top-down
orientations, gripper ±1):

- stock: ``env.step(action)``;
- fast: :meth:`hytl_envs.simulation.FastController.step` (observables not refreshed: the
  HyTL env reads them once per primitive);
- raw: ``mujoco.mj_step`` on the same model and state, as many substeps per control step,
  which bounds any controller.

Each is timed ``--repeats`` times, alternating, and the best run is reported (the machine is
shared and noisy). numba's compile (or cache load) is excluded from the timings and reported.

Usage::

    python scripts/bench_physics.py
    python scripts/bench_physics.py --task Stack --steps 300 --repeats 5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hytl_envs.console import ScriptParser, positive_int, quiet_robosuite
from hytl_envs.simulation.fast_control import random_osc_actions as random_actions
from hytl_envs.simulation.fast_control import stock_robosuite_env as make_env


def steps_per_second(step, actions: list[np.ndarray]) -> float:
    start = time.perf_counter()
    for action in actions:
        step(action)
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = ScriptParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="Lift", help="stock robosuite task (default: Lift)")
    parser.add_argument("--steps", type=positive_int, default=200, help="control steps per timed run")
    parser.add_argument("--repeats", type=positive_int, default=3, help="timed runs of each, best reported")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_verbose()
    args = parser.parse_args()
    quiet_robosuite(verbose=args.verbose)

    import mujoco
    import robosuite

    if args.task not in robosuite.ALL_ENVIRONMENTS:
        parser.error(
            f"--task {args.task!r} is not a robosuite task; tasks: {', '.join(sorted(robosuite.ALL_ENVIRONMENTS))}"
        )

    from hytl_envs.simulation import FastController

    actions = random_actions(args.steps, args.seed)
    stock_env = make_env(args.task, args.seed)
    fast_env = make_env(args.task, args.seed)
    substeps = int(fast_env.control_timestep / fast_env.model_timestep)

    start = time.perf_counter()
    fast = FastController(fast_env)
    fast.step(actions[0])
    first_step = time.perf_counter() - start
    for action in actions[:20]:  # robosuite's own numba kernels compile on first use
        stock_env.step(action)

    model = fast_env.sim.model._model
    raw_data = mujoco.MjData(model)

    def raw_step(action: np.ndarray) -> None:
        for _ in range(substeps):
            mujoco.mj_step(model, raw_data)

    stock, fast_rate, raw = 0.0, 0.0, 0.0
    for _ in range(args.repeats):
        stock = max(stock, steps_per_second(stock_env.step, actions))
        fast_rate = max(fast_rate, steps_per_second(fast.step, actions))
        # the raw limit from the state and controls the fast run ended in (arm moving, contacts)
        raw_data.qpos[:], raw_data.qvel[:], raw_data.ctrl[:] = (
            fast_env.sim.data.qpos,
            fast_env.sim.data.qvel,
            fast_env.sim.data.ctrl,
        )
        raw = max(raw, steps_per_second(raw_step, actions))

    print(
        f"{args.task}, Panda OSC_POSE absolute/world, {substeps} substeps per control step, best of {args.repeats}"
    )
    print(f"  first FastController step (numba compile or cache load): {first_step:.2f} s")
    print(f"  stock env.step : {stock:8.1f} steps/s ({stock * substeps:8.0f} substeps/s)")
    print(f"  FastController : {fast_rate:8.1f} steps/s ({fast_rate * substeps:8.0f} substeps/s)")
    print(f"  raw mj_step    : {raw:8.1f} steps/s ({raw * substeps:8.0f} substeps/s)")
    print(f"  fast / stock   : {fast_rate / stock:5.2f}x   (target >= 3)")
    print(f"  fast / raw     : {fast_rate / raw:5.1%}   (target >= 50 %)")


if __name__ == "__main__":
    main()
