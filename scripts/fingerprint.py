"""Fingerprint seeded training and episodes, to show a refactor changes no behaviour.

For each run of :data:`RUNS`, on ``HyTL-Lift-v0`` with one torch thread: build the model with a
fixed seed (and, for the prior-data runs, put scripted demonstrations into its replay buffer),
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
from hytl_sb3.presets import PROFILES, make_model
from hytl_sb3.runs.demos import add_demonstrations

#: Scripted demonstration episodes put into the buffer of a run that asks for prior data.
DEMO_EPISODES = 2

#: ``(preset, profile, overrides)`` of every run fingerprinted: each preset with each profile
#: (the Transformer and waypoint path, MAPLE's update, the atomic-only baseline; the sampled and
#: exact targets, both parameter weightings, with and without the discrete backup), then each
#: learner option no profile sets: the two shaping guidances, prior data with behaviour cloning,
#: prior data alone, and n-step returns with gradient clipping and an entropy switch (the
#: learning rate after it). ``"demos"`` is not a HybridSAC argument: it asks for that many
#: demonstration episodes, added before learning.
RUNS: tuple[tuple[str, str, dict], ...] = (
    *((algo, profile, {}) for algo in ("hytl", "maple", "sac") for profile in PROFILES),
    ("hytl", "cpu", {"waypoint_guidance": "potential", "waypoint_shaping_weight": 2.0}),
    ("hytl", "paper", {"waypoint_guidance": "released", "waypoint_shaping_weight": 2.0}),
    ("maple", "cpu", {"demos": DEMO_EPISODES, "prior_batch_fraction": 0.5, "bc_weight": 1.0}),
    ("hytl", "cpu-maple", {"demos": DEMO_EPISODES, "prior_batch_fraction": 0.25}),
    ("maple", "cpu", {"n_steps": 3, "max_grad_norm": 1.0, "entropy_switch_steps": 30}),
)


def digest(*arrays: np.ndarray) -> str:
    sha = hashlib.sha256()
    for array in arrays:
        sha.update(np.ascontiguousarray(array).tobytes())
    return sha.hexdigest()[:16]


def fingerprint(algo: str, profile: str, steps: int, episode_calls: int, **overrides) -> str:
    """One line: the preset, then the hashes and counts of the module doc."""
    demos = overrides.pop("demos", 0)
    settings = {"learning_starts": 40, "batch_size": 32, "buffer_size": 5000, **overrides}
    model = make_model(algo, "HyTL-Lift-v0", profile=profile, seed=0, **settings)
    if demos:
        add_demonstrations(model, "HyTL-Lift-v0", demos)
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
    for algo, profile, overrides in RUNS:
        options = ",".join(f"{name}={value}" for name, value in overrides.items()) or "-"
        line = fingerprint(algo, profile, args.steps, args.episode_calls, **overrides)
        print(f"{profile} {options} {line}", flush=True)
    peg = make_model(
        "maple", "HyTL-PegInsertion-v0", seed=0, learning_starts=10, batch_size=8, buffer_size=100
    )
    print("peg scales", peg.discrete_entropy_scales)


if __name__ == "__main__":
    main()
