"""Benchmark: gradient steps/s of the ``hytl`` preset vs plain SB3 SAC, and replay memory for 1e6.

A third model, the ``maple`` preset (the same hybrid SAC without formula encoder or waypoints),
separates the cost of the hybrid method (the exact expectation over the K primitives in the
actor loss) from the cost of HyTL's Transformer and planner.

Both models train from replay buffers filled with the same synthetic transitions shaped like
HyTL-Lift-v0's (Dict ``state`` (21,) float32 + ``ltl`` (32,) int16 token ids of a few distinct
formulas + the current ``waypoint``; 13-d flattened hybrid action), with the same network widths
(256×256) and batch size (1024, MAPLE's). Plain SAC is SB3's ``SAC("MultiInputPolicy")``, which
flattens the token ids into its MLP input. Rounds alternate between the two models and the
median is reported, since the machine's speed drifts (docs/performance.md: compare as ratios).

The presets take one gradient step per N low-level steps collected; these models collect none,
so they are built with ``low_level_steps_per_gradient_step=None`` (SB3's ``gradient_steps``
per call), and every timed call checks that the model's ``_n_updates`` advanced by exactly the
steps asked: a benchmark that took no step exits with an error instead of printing a rate.

Usage::

    python scripts/bench_train.py [--steps 100] [--rounds 3] [--batch-size 1024] [--threads 1]
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.logger import configure

from hytl_envs.console import ScriptParser, positive_int
from hytl_sb3.presets import make_model

STATE_DIM, MAX_LEN, VOCAB_SIZE, ACTION_DIM = 21, 32, 11, 13
PRIMITIVES = ("atomic", "reach", "grasp", "push", "release")
#: Lift's progressed formulas: F(cube_grasped & F cube_lifted), F cube_lifted, True (prefix ids).
FORMULAS = ((3, 5, 9, 3, 10), (3, 10), (7,))


class LiftShapedEnv(gymnasium.Env):
    """Spaces of HyTL-Lift-v0 after FlattenHybridAction (no simulation: the buffer is synthetic)."""

    primitive_names = PRIMITIVES

    def __init__(self, with_waypoint: bool = False) -> None:
        keys: dict[str, spaces.Space] = {
            "state": spaces.Box(-10.0, 10.0, (STATE_DIM,), np.float32),
            "ltl": spaces.Box(0, VOCAB_SIZE - 1, (MAX_LEN,), np.int16),
        }
        if with_waypoint:
            keys["waypoint"] = spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self.observation_space = spaces.Dict(keys)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: np.ndarray):
        return self.observation_space.sample(), 0.0, True, False, {}


def fill(buffer: DictReplayBuffer, size: int, rng: np.random.Generator) -> None:
    """Fill a replay buffer with ``size`` synthetic Lift-shaped transitions."""
    formulas = np.zeros((len(FORMULAS), MAX_LEN), np.int16)
    for index, formula in enumerate(FORMULAS):
        formulas[index, : len(formula)] = formula
    for observations in (buffer.observations, buffer.next_observations):
        observations["state"][:size] = rng.normal(size=(size, 1, STATE_DIM))
        observations["ltl"][:size] = formulas[rng.integers(len(FORMULAS), size=(size, 1))]
        if "waypoint" in observations:
            observations["waypoint"][:size] = rng.normal(scale=0.2, size=(size, 1, 3))
    buffer.actions[:size] = rng.uniform(-1, 1, size=(size, 1, ACTION_DIM))
    buffer.rewards[:size] = rng.normal(size=(size, 1))
    buffer.dones[:size] = rng.random((size, 1)) < 0.02
    buffer.pos = size


def replay_bytes(buffer: DictReplayBuffer) -> int:
    """Bytes of every array a DictReplayBuffer holds."""
    arrays = [*buffer.observations.values(), *buffer.next_observations.values()]
    arrays += [buffer.actions, buffer.rewards, buffer.dones, buffer.timeouts]
    return sum(array.nbytes for array in arrays)


class NoWorkDone(RuntimeError):
    """A timed call did not take the gradient steps it was asked for: its rate would be a lie."""


def train_checked(model: Any, steps: int, batch_size: int) -> None:
    """``model.train(steps)``; raises :class:`NoWorkDone` unless it took exactly ``steps`` steps."""
    before = model._n_updates
    model.train(gradient_steps=steps, batch_size=batch_size)
    taken = model._n_updates - before
    if taken != steps:
        raise NoWorkDone(
            f"{type(model).__name__}.train(gradient_steps={steps}) took {taken} gradient steps "
            f"(n_updates {before} -> {model._n_updates}): the benchmark would time no work"
        )


def steps_per_second(model: Any, steps: int, batch_size: int) -> float:
    start = time.perf_counter()
    train_checked(model, steps, batch_size)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = ScriptParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=positive_int, default=100, help="gradient steps per round and model")
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--batch-size", type=positive_int, default=1024)
    parser.add_argument(
        "--threads", type=positive_int, default=1, help="torch threads (the machine has 2 cores)"
    )
    parser.add_argument(
        "--transitions", type=positive_int, default=20_000, help="synthetic transitions in each buffer"
    )
    args = parser.parse_args()
    if min(args.steps, args.rounds, args.batch_size, args.threads) < 1 or args.transitions < args.batch_size:
        parser.error("--steps, --rounds, --batch-size and --threads must be positive, --transitions >= batch")
    th.set_num_threads(args.threads)
    rng = np.random.default_rng(0)

    # No update ratio: train(gradient_steps=N) takes N steps (checked by train_checked).
    sizes = {"buffer_size": args.transitions, "batch_size": args.batch_size, "seed": 0}
    hytl = make_model("hytl", LiftShapedEnv(), low_level_steps_per_gradient_step=None, **sizes)
    maple = make_model("maple", LiftShapedEnv(), low_level_steps_per_gradient_step=None, **sizes)
    sac = SAC(
        "MultiInputPolicy",
        LiftShapedEnv(with_waypoint=True),  # the same observations the hytl critic sees
        buffer_size=args.transitions,
        batch_size=args.batch_size,
        policy_kwargs={"net_arch": [256, 256]},
        seed=0,
    )
    models = {"hytl": hytl, "maple": maple, "sac": sac}
    for model in models.values():
        model.set_logger(configure(None, []))
        fill(model.replay_buffer, args.transitions, rng)
        train_checked(model, 5, args.batch_size)  # warm-up

    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            rates[name].append(steps_per_second(model, args.steps, args.batch_size))
    hytl_rate, maple_rate, sac_rate = (float(np.median(rates[name])) for name in models)

    million = DictReplayBuffer(1_000_000, hytl.policy.observation_space, hytl.action_space, device="cpu")
    memory_gb = replay_bytes(million) / 1e9  # np.zeros is lazy: nothing is touched here
    print(
        f"torch threads {args.threads}, batch {args.batch_size}, 256x256 networks; {args.rounds} rounds of "
        f"{args.steps} gradient steps per model, each checked (n_updates advanced by {args.steps})"
    )
    print(f"hytl preset     : {hytl_rate:7.1f} gradient steps/s  (rounds: {np.round(rates['hytl'], 1)})")
    print(f"maple preset    : {maple_rate:7.1f} gradient steps/s  (rounds: {np.round(rates['maple'], 1)})")
    print(f"plain SB3 SAC   : {sac_rate:7.1f} gradient steps/s  (rounds: {np.round(rates['sac'], 1)})")
    print(f"ratio hytl/sac  : {hytl_rate / sac_rate:.2f}  (target >= 0.8)")
    print(f"ratio hytl/maple: {hytl_rate / maple_rate:.2f}  (cost of the Transformer and the planner)")
    print(
        f"replay buffer, 1e6 transitions (hytl obs: state f32, ltl int16, waypoint f32): {memory_gb:.3f} GB"
    )


if __name__ == "__main__":
    main()
