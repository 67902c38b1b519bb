"""Deterministic evaluation episodes with everything the paper reports about them.

Works for any SB3 model on a one-env ``VecEnv`` of a ``hytl_envs`` task: the model's
``predict`` state is threaded through the episode (HybridSAC keeps each episode's waypoint plan
in it, like a recurrent policy), and the env's ``info`` gives the primitive called, the
low-level steps it took and whether the formula was satisfied.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from hytl_sb3.metrics import compositionality_score, cut_at_success


def step_count(info: dict[str, Any], key: str) -> int:
    """The count ``info[key]`` that a ``hytl_envs`` step reports (``"low_level_steps"``: the
    primitive's low-level controller steps; ``"episode_low_level_steps"``: the episode's so far).

    A budget counted in low-level steps cannot be kept on an env that does not report them, so
    a missing key is an error, not a silent count of one per call.

    :raises ValueError: naming the key, when the env's ``info`` lacks it
    """
    if key not in info:
        raise ValueError(
            f"the env's step info has no {key!r}, which every hytl_envs task reports: low-level steps "
            f"cannot be counted on this env (its info keys: {sorted(info)})"
        )
    return int(info[key])


@dataclass
class Episode:
    """What one evaluation episode did."""

    rewards: list[float] = field(default_factory=list)
    primitives: list[str] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)
    low_level_steps: int = 0
    waypoints: list[list[float]] | None = None

    @property
    def episode_return(self) -> float:
        return float(np.sum(self.rewards))

    @property
    def success(self) -> bool:
        return any(self.successes)

    @property
    def sketch(self) -> list[str]:
        """The primitives up to the first success (all of them for a failed episode)."""
        return cut_at_success(self.primitives, self.successes)

    @property
    def success_call(self) -> int | None:
        """The primitive call (counted from 1) at which the episode first succeeded, if it did."""
        return next((call for call, success in enumerate(self.successes, start=1) if success), None)


@dataclass
class EvaluationResult:
    """Summary of a set of deterministic evaluation episodes."""

    episodes: list[Episode]

    @property
    def successful_sketches(self) -> list[list[str]]:
        """The task sketches of the successful episodes, in episode order."""
        return [episode.sketch for episode in self.episodes if episode.success]

    def summary(self) -> dict[str, float]:
        """Success rate, mean return, mean per-call reward, mean low-level steps, compositionality.

        Compositionality compares the successful episodes only (:mod:`hytl_sb3.metrics`): it is
        ``nan`` when fewer than two episodes succeeded.
        """
        calls = [reward for episode in self.episodes for reward in episode.rewards]
        return {
            "episodes": len(self.episodes),
            "success_rate": float(np.mean([episode.success for episode in self.episodes])),
            "mean_return": float(np.mean([episode.episode_return for episode in self.episodes])),
            "std_return": float(np.std([episode.episode_return for episode in self.episodes])),
            "mean_step_reward": float(np.mean(calls)) if calls else float("nan"),
            "mean_low_level_steps": float(np.mean([episode.low_level_steps for episode in self.episodes])),
            "mean_primitive_calls": float(np.mean([len(episode.primitives) for episode in self.episodes])),
            "compositionality": compositionality_score(self.successful_sketches),
        }


def evaluate(
    model: BaseAlgorithm,
    env: VecEnv,
    episodes: int,
    seed: int | None = None,
    deterministic: bool = True,
    on_step: Callable[[VecEnv], None] | None = None,
    on_episode: Callable[[Episode], None] | None = None,
) -> EvaluationResult:
    """Run ``episodes`` episodes of ``model`` on the first env of ``env``.

    :param model: any SB3 algorithm
    :param env: a ``VecEnv`` (only its first env's episodes are recorded; use one env)
    :param episodes: number of episodes
    :param seed: seeds the first reset (later episodes continue the env's RNG: fresh seeds)
    :param deterministic: deterministic actions (the paper's evaluation protocol)
    :param on_step: called after the reset and after every step (e.g. to grab video frames)
    :param on_episode: called with each finished episode (e.g. to advance a progress bar)
    """
    if seed is not None:
        env.seed(seed)
    observation = env.reset()
    if on_step is not None:
        on_step(env)
    state = None
    episode_start = np.ones(env.num_envs, dtype=bool)
    finished: list[Episode] = []
    current = Episode()
    while len(finished) < episodes:
        action, state = model.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        if current.waypoints is None and _is_waypoint_state(state):
            current.waypoints = np.asarray(state[0])[0].tolist()  # type: ignore[index]
        observation, rewards, dones, infos = env.step(action)
        if on_step is not None:
            on_step(env)
        info = infos[0]
        current.rewards.append(float(rewards[0]))
        current.primitives.append(str(info.get("primitive", "?")))
        current.successes.append(bool(info.get("is_success", False)))
        current.low_level_steps += step_count(info, "low_level_steps")
        episode_start = dones
        if dones[0]:
            finished.append(current)
            if on_episode is not None:
                on_episode(current)
            current = Episode()
    return EvaluationResult(finished)


def _is_waypoint_state(state: object) -> bool:
    """HybridSAC with waypoints returns ``(plans (n, W, 3), index, completed)`` as its predict state."""
    return isinstance(state, tuple) and len(state) == 3 and np.ndim(state[0]) == 3
