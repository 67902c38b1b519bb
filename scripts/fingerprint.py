"""Fingerprint seeded training and episodes, to show a refactor changes no behaviour.

For each preset, on ``HyTL-Lift-v0`` with one torch thread: build the model with a fixed seed,
learn a short budget, then print hashes of every weight, of the replay buffer's stored rows, the
step and update counts, the actions of a seeded deterministic episode (waypoint state threaded
through ``predict``) and the discrete entropy scales; finally the scales a Peg Insertion model
takes from its task. Run it on two trees and compare the output line by line::

    PYTHONPATH=/path/to/old/checkout python scripts/fingerprint.py > old.txt
    PYTHONPATH=. python scripts/fingerprint.py > new.txt
    diff old.txt new.txt && echo identical

Bit-identical output is promised on one machine only (CPU models differ in the last bits).
"""

from __future__ import annotations

import hashlib

import gymnasium
import numpy as np
import torch as th

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, positive_int
from hytl_envs.wrappers import FlattenHybridAction
from hytl_sb3.presets import make_model

#: (preset, profile) pairs fingerprinted: the waypoint and Transformer path, MAPLE's update at
#: paper scale, and the atomic-only baseline.
RUNS = (("hytl", "cpu"), ("maple", "paper"), ("sac", "cpu-maple"))


def digest(*arrays: np.ndarray) -> str:
    sha = hashlib.sha256()
    for array in arrays:
        sha.update(np.ascontiguousarray(array).tobytes())
    return sha.hexdigest()[:16]


def fingerprint(algo: str, profile: str, steps: int, episode_calls: int) -> str:
    model = make_model(
        algo, "HyTL-Lift-v0", profile=profile, seed=0, learning_starts=40, batch_size=32, buffer_size=5000
    )
    model.learn(steps)
    weights = digest(*[tensor.detach().cpu().numpy() for tensor in model.policy.state_dict().values()])
    buffer = model.replay_buffer
    stored = digest(
        buffer.actions[: buffer.pos],
        buffer.rewards[: buffer.pos],
        *[rows[: buffer.pos] for rows in buffer.observations.values()],
    )
    primitives = ("atomic",) if algo == "sac" else None
    env = FlattenHybridAction(gymnasium.make("HyTL-Lift-v0"), primitives=primitives)
    observation, _ = env.reset(seed=123)
    state, start, actions = None, np.ones(1, dtype=bool), []
    for _ in range(episode_calls):
        action, state = model.predict(observation, state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        actions.append(action)
        observation, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    counts = f"{model.num_timesteps} {model._n_updates}"
    return f"{algo} {weights} {stored} {counts} {digest(*actions)} {model.discrete_entropy_scales}"


def main() -> None:
    parser = ScriptParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps", type=positive_int, default=300, help="primitive calls to learn (default 300)"
    )
    parser.add_argument(
        "--episode-calls",
        type=positive_int,
        default=12,
        help="deterministic calls to fingerprint (default 12)",
    )
    args = parser.parse_args()
    th.set_num_threads(1)
    for algo, profile in RUNS:
        print(fingerprint(algo, profile, args.steps, args.episode_calls), flush=True)
    peg = make_model(
        "maple", "HyTL-PegInsertion-v0", seed=0, learning_starts=10, batch_size=8, buffer_size=100
    )
    print("peg scales", peg.discrete_entropy_scales)


if __name__ == "__main__":
    main()
