"""Prior data: episodes of a task's scripted policy put into a model's replay buffer before training.

``hytl-train --demos N`` (``RunOptions.demos``) runs N episodes of
:func:`hytl_envs.scripted.make_policy` on fresh seeds and stores every primitive call as a
transition, exactly as the model would have stored it had it taken that action: the flattened
hybrid action, the env's reward, and for the waypoint methods the current waypoint of a plan
sampled by the (untrained) planner and the guidance term added to the reward. The demonstrations
count neither as training steps nor towards the budget, and the planner does not train on them.
With ``HybridSAC(prior_batch_fraction=f)`` (``hytl-train --prior-batch-fraction f``) they are
marked as the buffer's prior rows: kept for the whole run, and a share ``f`` of every batch.

This is an option outside the paper's methods: none of the presets or profiles uses it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from hytl_envs.scripted import make_policy
from hytl_sb3.hybrid_sac import HybridSAC

#: Seeds of the demonstration episodes: ``DEMO_FIRST_SEED + i``, apart from the training seeds.
DEMO_FIRST_SEED = 10_000


@dataclass(frozen=True)
class Demonstrations:
    """What :func:`add_demonstrations` stored."""

    episodes: int
    successes: int
    transitions: int
    low_level_steps: int


def _vectorised(observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {key: np.asarray(value)[None] for key, value in observation.items()}


def flat_action(primitive: int, parameters: np.ndarray, num_primitives: int) -> np.ndarray:
    """The ``FlattenHybridAction`` vector of a Tuple action: ``+1`` at the primitive, ``-1`` elsewhere."""
    scores = -np.ones(num_primitives, dtype=np.float32)
    scores[int(primitive)] = 1.0
    return np.concatenate([scores, np.clip(np.asarray(parameters, dtype=np.float32), -1.0, 1.0)])


def scripted_transitions(
    model: HybridSAC, env: gymnasium.Env, seed: int
) -> tuple[list[dict[str, Any]], bool, int]:
    """One scripted episode as the transitions ``model`` would store.

    :return: the transitions (``obs``, ``next_obs``, ``action``, ``reward``, ``done``,
        ``truncated``), whether the formula became true, and the episode's low-level steps
    """
    policy = make_policy(env)
    observation, _ = env.reset(seed=seed)
    rollout = None

    def plan(first_observations: dict[str, np.ndarray]) -> np.ndarray:
        """Sampled waypoints only: the rollout's planner (``plan_waypoints`` adds log-probabilities)."""
        return model.plan_waypoints(first_observations)[0]

    if model.use_waypoints:
        rollout = model.waypoint_rollout(n_envs=1, stats_window=1)
        start = _vectorised(observation)
        rollout.start(start, plan(start))
    allowed = None if model.allowed_primitives is None else set(model.allowed_primitives)
    transitions, success = [], False
    while True:
        primitive, parameters = policy(observation)
        if allowed is not None and int(primitive) not in allowed:
            raise ValueError(
                f"the scripted policy calls primitive {int(primitive)}, which this method may not "
                f"choose (allowed: {sorted(allowed)}): demonstrations need the full primitive set"
            )
        next_observation, reward, terminated, truncated, info = env.step((primitive, parameters))
        success = success or bool(info["is_success"])
        obs, next_obs = _vectorised(observation), _vectorised(next_observation)
        stored_reward = np.array([reward], dtype=np.float32)
        done = np.array([terminated or truncated])
        if rollout is not None:
            obs, next_obs, stored_reward = rollout.transition(
                obs, next_obs, next_obs, stored_reward, np.array([False]), plan, np.array([terminated])
            )
        transitions.append(
            {
                "obs": obs,
                "next_obs": next_obs,
                "action": flat_action(primitive, parameters, model.num_primitives)[None],
                "reward": stored_reward,
                "done": done,
                "truncated": bool(truncated and not terminated),
            }
        )
        observation = next_observation
        if terminated or truncated:
            return transitions, success, int(info["episode_low_level_steps"])


def add_demonstrations(
    model: HybridSAC,
    env_id: str,
    episodes: int,
    env_kwargs: dict[str, Any] | None = None,
    first_seed: int = DEMO_FIRST_SEED,
) -> Demonstrations:
    """Put ``episodes`` scripted episodes of the task into ``model``'s replay buffer.

    The buffer holds one slot per training env; the transitions fill them in turn (a replay
    buffer's samples do not depend on which slot holds a transition), the last row repeating
    the first transitions when their number is not a multiple of the envs.

    :raises ValueError: for a method that may not choose a primitive the scripted policy calls
    """
    if episodes <= 0:
        raise ValueError(f"demonstration episodes must be positive, got {episodes}")
    env = gymnasium.make(env_id, **dict(env_kwargs or {}))
    try:
        transitions, successes, low_level_steps = [], 0, 0
        for episode in range(episodes):
            episode_transitions, success, steps = scripted_transitions(model, env, first_seed + episode)
            transitions += episode_transitions
            successes += int(success)
            low_level_steps += steps
    finally:
        env.close()
    buffer, n_envs = model.replay_buffer, model.n_envs
    assert buffer is not None
    rows = -(-len(transitions) // n_envs)
    padded = transitions + transitions[: rows * n_envs - len(transitions)]
    for row in range(rows):
        chunk = padded[row * n_envs : (row + 1) * n_envs]
        buffer.add(
            {key: np.concatenate([t["obs"][key] for t in chunk]) for key in chunk[0]["obs"]},  # type: ignore[arg-type]
            {key: np.concatenate([t["next_obs"][key] for t in chunk]) for key in chunk[0]["next_obs"]},  # type: ignore[arg-type]
            np.concatenate([t["action"] for t in chunk]),
            np.concatenate([t["reward"] for t in chunk]),
            np.concatenate([t["done"] for t in chunk]),
            [{"TimeLimit.truncated": t["truncated"]} for t in chunk],
        )
    if model.prior_batch_fraction > 0:
        buffer.prior_rows = buffer.pos  # type: ignore[attr-defined]  # kept, and sampled apart
    return Demonstrations(episodes, successes, len(transitions), low_level_steps)
