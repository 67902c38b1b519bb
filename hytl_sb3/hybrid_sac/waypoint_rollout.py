"""The waypoint side of HybridSAC's rollouts: each training env's plan, guidance and episode.

HyTL plans one waypoint sequence per episode from its first observation. While SB3 collects
rollouts, :class:`WaypointRollout` keeps every training env's sequence and current waypoint
(:class:`hytl_sb3.waypoint_planning.WaypointGuidance`), adds the guidance term of the chosen
:data:`GUIDANCE_MODES` to the reward the learner stores, records each episode's first
observation, plan and task return ``R̃``, and, once episodes have finished, takes the planner's
REINFORCE step on them. The guidance modes (``docs/learning/stack.md`` has the measurements):

* ``"none"``: the paper's equations. The waypoint is an input of ``π_k``, ``π_p`` and ``Q``;
  nothing is added to the reward.
* ``"potential"``: ``F = w · (γ Φ(s') − Φ(s))`` with ``Φ = way_dist · (waypoints reached) −
  (distance to the current waypoint)`` (0 after a terminal state), Ng, Harada & Russell's
  (1999) potential-based shaping: it cannot change which policy is optimal, and no behaviour
  collects more of it than the telescoped ``γ^T Φ(s_T) − Φ(s_0)``. The share of the plan reached
  is then an input too (``"waypoint_progress"``), so that ``Φ`` is a function of what the
  critic sees.
* ``"released"``: HyTL's released code, ``w · ctrl_r`` with ``ctrl_r`` 1 within ``way_dist`` of
  the current waypoint, else the decrease in distance to it. It is *not* a potential difference
  and can be farmed (the 1 is paid on every call spent at the last waypoint): kept to reproduce
  that code.

The planner's return ``R̃`` is the task's reward alone in every mode, never the guidance term.
:class:`hytl_sb3.HybridSAC` owns one and calls it from SB3's hooks (``_setup_learn``,
``_store_transition``, ``train``, ``dump_logs``).
"""

from __future__ import annotations

import collections
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch as th
from stable_baselines3.common.logger import Logger

from hytl_sb3.hybrid_sac.losses import planner_loss
from hytl_sb3.hybrid_sac.policies import HybridSACPolicy
from hytl_sb3.task_representation import WAYPOINT_KEY, WAYPOINT_PROGRESS_KEY
from hytl_sb3.waypoint_planning import WaypointGuidance

#: Samples ``(n, n_waypoints, 3)`` waypoint sequences from ``n`` (vectorised) observations.
Planner = Callable[[dict[str, np.ndarray]], np.ndarray]

#: How waypoints guide the learner (see the module doc).
GuidanceMode = Literal["none", "potential", "released"]
GUIDANCE_MODES: tuple[str, ...] = typing.get_args(GuidanceMode)


def check_guidance(mode: str, weight: float) -> None:
    """Raise a ``ValueError`` naming the valid modes, or for a weight that is not finite and >= 0."""
    if mode not in GUIDANCE_MODES:
        raise ValueError(
            f"waypoint_guidance must be one of {', '.join(map(repr, GUIDANCE_MODES))}, got {mode!r}"
        )
    if not (np.isfinite(weight) and weight >= 0):
        raise ValueError(f"waypoint_shaping_weight must be a finite number >= 0, got {weight}")


def end_effector_positions(
    observation: dict[str, np.ndarray], eef_key: str, eef_slice: Sequence[int]
) -> np.ndarray:
    """``(n, 3)`` end-effector positions of ``n`` (vectorised) observations."""
    start, stop = eef_slice
    return np.asarray(observation[eef_key], dtype=np.float32)[:, start:stop]


def with_waypoint(
    observation: dict[str, np.ndarray], waypoint: np.ndarray, progress: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """The observation with its current waypoint under :data:`WAYPOINT_KEY` (and the share of the
    plan reached under :data:`WAYPOINT_PROGRESS_KEY` when given)."""
    extended = {**observation, WAYPOINT_KEY: waypoint.astype(np.float32)}
    if progress is not None:
        extended[WAYPOINT_PROGRESS_KEY] = progress.astype(np.float32)
    return extended


def waypoint_potential(guidance: WaypointGuidance, eef: np.ndarray) -> np.ndarray:
    """``Φ = way_dist · (waypoints reached) − (distance to the current waypoint)`` per env; the
    distance term is 0 once the plan is completed."""
    distance = np.where(guidance.completed, 0.0, guidance.distance(eef))
    return guidance.way_dist * guidance.reached() - distance


@dataclass
class PlannedEpisode:
    """One env's episode as the planner's REINFORCE loss sees it.

    :param observation: the episode's first observation (the env's keys)
    :param start: ``w_0``, the end-effector position in it
    :param waypoints: ``(n_waypoints, 3)`` sampled waypoints ``w_1..w_n``
    :param episode_return: ``R̃``, the sum of the task's rewards (the env's, without guidance)
    :param reached: index of the current waypoint when the episode ended
    """

    observation: dict[str, np.ndarray]
    start: np.ndarray
    waypoints: np.ndarray
    episode_return: float = 0.0
    reached: int = 0


class WaypointRollout:
    """Plans, current waypoints, guidance reward and planner episodes of the training envs.

    :param n_envs: number of training envs
    :param observation_keys: keys of the env's observation (the planner reads them)
    :param eef_key: observation key holding the end-effector position
    :param eef_slice: ``(start, stop)`` of the end-effector position in that key
    :param way_dist: distance (m) at which guidance moves on to the next waypoint
    :param shaping_weight: weight ``w`` of the guidance term added to the stored reward
        (ignored by ``"none"``)
    :param guidance: one of :data:`GUIDANCE_MODES` (see the module doc)
    :param gamma: discount of the potential-based term (the learner's, per primitive call)
    :param bonus_once: ``"released"`` only: pay the 1 of ``ctrl_r`` once per waypoint, on the
        call that reaches it, and nothing once the last one is reached (``False``: HyTL's
        released code, 1 on every call within ``way_dist`` of the current waypoint, so also on
        every call spent at the last one)
    :param baseline_window: finished episodes averaged for the REINFORCE baseline
    :param stats_window: episodes averaged in the ``rollout/r_way`` statistic
    """

    def __init__(
        self,
        n_envs: int,
        observation_keys: Sequence[str],
        eef_key: str,
        eef_slice: Sequence[int],
        way_dist: float,
        shaping_weight: float,
        baseline_window: int,
        stats_window: int,
        bonus_once: bool = False,
        guidance: str = "released",
        gamma: float = 0.99,
    ) -> None:
        check_guidance(guidance, shaping_weight)
        self.observation_keys = tuple(observation_keys)
        self.mode = guidance
        self.gamma = gamma
        self.eef_key = eef_key
        self.eef_slice = tuple(eef_slice)
        self.way_dist = way_dist
        self.shaping_weight = shaping_weight
        self.bonus_once = bonus_once
        self.guidance: WaypointGuidance | None = None  # the envs' plans (not the mode)
        #: The running episode of every env, and the finished ones not yet trained on.
        self.episodes: list[PlannedEpisode] = []
        self.finished: list[PlannedEpisode] = []
        #: ``(n_envs, n_waypoints, 3)`` plans of the training envs, ``None`` before learning.
        self.last_waypoints: np.ndarray | None = None
        self._planner_returns: collections.deque[float] = collections.deque(maxlen=baseline_window)
        self._episode_r_way = np.zeros(n_envs)
        self._r_way_buffer: collections.deque[float] = collections.deque(maxlen=stats_window)

    @property
    def started(self) -> bool:
        """Whether the envs have plans (:meth:`start` was called)."""
        return self.guidance is not None

    def eef(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """``(n, 3)`` end-effector positions of vectorised observations."""
        return end_effector_positions(observation, self.eef_key, self.eef_slice)

    def current(self) -> np.ndarray:
        """``(n_envs, 3)`` current waypoint of every training env."""
        assert self.guidance is not None, "call start() first"
        return self.guidance.current()

    @property
    def progress_input(self) -> bool:
        """Whether the policy sees the share of the plan reached (``"potential"`` guidance)."""
        return self.mode == "potential"

    def policy_observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The training envs' observation with their current waypoint (and progress)."""
        assert self.guidance is not None, "call start() first"
        progress = self.guidance.progress() if self.progress_input else None
        return with_waypoint(observation, self.guidance.current(), progress)

    def episode(self, observation: dict[str, np.ndarray], env_index: int, plan: np.ndarray) -> PlannedEpisode:
        """The planner's record of an episode starting at env ``env_index``'s ``observation``."""
        return PlannedEpisode(
            observation={key: np.array(observation[key][env_index]) for key in self.observation_keys},
            start=self.eef(observation)[env_index].copy(),
            waypoints=plan.copy(),
        )

    def start(self, observation: dict[str, np.ndarray], plans: np.ndarray) -> None:
        """Give every training env its plan for the episode its ``observation`` starts."""
        self.guidance = WaypointGuidance(plans, self.way_dist)  # no waypoint is reached at reset
        self.episodes = [
            self.episode(observation, env_index, plans[env_index]) for env_index in range(len(plans))
        ]
        self.last_waypoints = plans

    def transition(
        self,
        observation: dict[str, np.ndarray],
        next_observation: dict[str, np.ndarray],
        new_observation: dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        plan: Planner,
        terminated: np.ndarray | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
        """Account for one step of the training envs; envs whose episode ended get a new plan.

        :param observation: the observation the action was taken in
        :param next_observation: the step's next observation (terminal ones for finished episodes)
        :param new_observation: what the envs returned (first observations of the new episodes)
        :param reward: the envs' rewards
        :param dones: which episodes ended
        :param plan: samples the plans of the new episodes
        :param terminated: which episodes ended in a terminal state (not a time limit), where
            the potential is 0; ``None``: none
        :return: ``observation`` and ``next_observation`` as the policy sees them (with their
            waypoints), and the reward to store (the env's reward plus the guidance term)
        """
        assert self.guidance is not None, "call start() first"
        guidance = self.guidance
        policy_observation = self.policy_observation(observation)
        waypoint = guidance.current()
        eef_before, eef_after = self.eef(observation), self.eef(next_observation)
        r_way = np.zeros(len(dones), dtype=np.float32)
        potential_before = waypoint_potential(guidance, eef_before) if self.mode == "potential" else None
        if self.mode == "released" and self.shaping_weight:
            # The guidance term of HyTL's released code: 1 within way_dist of the current
            # waypoint (guidance then moves on), else the decrease in distance to it.
            distance_before = np.linalg.norm(eef_before - waypoint, axis=1)
            distance_after = np.linalg.norm(eef_after - waypoint, axis=1)
            ctrl_r = np.where(distance_after < self.way_dist, 1.0, distance_before - distance_after)
            if self.bonus_once:
                # Within way_dist of a waypoint other than the last always moves guidance on, so
                # the 1 is paid on arrival only; at the last waypoint, on its first arrival.
                ctrl_r = np.where(guidance.completed, 0.0, ctrl_r)
            r_way = (self.shaping_weight * ctrl_r).astype(np.float32)
        guidance.advance(eef_after)  # waypoint of next_observation (also of terminal observations)
        if potential_before is not None and self.shaping_weight:
            potential_after = waypoint_potential(guidance, eef_after)
            if terminated is not None:
                potential_after = np.where(terminated, 0.0, potential_after)
            r_way = (self.shaping_weight * (self.gamma * potential_after - potential_before)).astype(
                np.float32
            )
        task_reward = np.array(reward, dtype=np.float32)
        stored_reward = task_reward + r_way
        self._episode_r_way = self._episode_r_way + r_way
        for env_index in np.flatnonzero(dones):
            self._r_way_buffer.append(float(self._episode_r_way[env_index]))
            self._episode_r_way[env_index] = 0.0
        next_policy_observation = self.policy_observation(next_observation)
        for env_index, episode in enumerate(self.episodes):
            episode.episode_return += float(task_reward[env_index])  # R̃: the task's reward, no guidance
        if dones.any():
            new_plans = plan(new_observation)
            for env_index in np.flatnonzero(dones):
                self.episodes[env_index].reached = int(guidance.index[env_index])
                self.finished.append(self.episodes[env_index])
                guidance.restart(env_index, new_plans[env_index])
                self.episodes[env_index] = self.episode(new_observation, env_index, new_plans[env_index])
            self.last_waypoints = guidance.plans.copy()
        return policy_observation, next_policy_observation, stored_reward

    def statistics(self) -> dict[str, list[float]]:
        """The windows that outlive an episode: the REINFORCE baseline's returns and the logged
        guidance per episode (for a checkpoint: a resumed run goes on with the same baseline)."""
        return {"planner_returns": list(self._planner_returns), "r_way": list(self._r_way_buffer)}

    def restore_statistics(self, statistics: dict[str, list[float]]) -> None:
        """Refill the windows :meth:`statistics` returned (a missing one stays empty)."""
        self._planner_returns.clear()
        self._planner_returns.extend(float(value) for value in statistics.get("planner_returns", []))
        self._r_way_buffer.clear()
        self._r_way_buffer.extend(float(value) for value in statistics.get("r_way", []))

    @property
    def return_baseline(self) -> float:
        """The REINFORCE baseline ``b``: mean return of the last finished episodes trained on."""
        return float(np.mean(self._planner_returns)) if self._planner_returns else 0.0

    def train_planner(self, policy: HybridSACPolicy, logger: Logger) -> float | None:
        """One REINFORCE step on the episodes finished since the last one; returns the loss.

        :func:`~hytl_sb3.hybrid_sac.losses.planner_loss`; ``None`` (no step) without finished episodes.
        """
        planner, optimizer = policy.planner, policy.planner_optimizer
        if planner is None or optimizer is None or not self.finished:
            return None
        episodes, self.finished = self.finished, []
        returns = np.array([episode.episode_return for episode in episodes], dtype=np.float32)
        logger.record("rollout/waypoint_index_at_end", float(np.mean([e.reached for e in episodes])))
        # The baseline is the mean return of earlier episodes: including the episodes being
        # trained on would shrink every advantage by (1 - 1/n) and zero the first one.
        baseline = self.return_baseline
        self._planner_returns.extend(returns.tolist())
        advantages = th.as_tensor(returns - baseline, device=policy.device)
        observation = {
            key: np.stack([episode.observation[key] for episode in episodes]) for key in self.observation_keys
        }
        obs_tensor, _ = policy.obs_to_tensor(observation)
        context = policy.planner_context(obs_tensor)
        start = th.as_tensor(np.stack([episode.start for episode in episodes]), device=policy.device)
        waypoints = th.as_tensor(np.stack([episode.waypoints for episode in episodes]), device=policy.device)
        loss = planner_loss(planner.log_prob(context, start, waypoints), advantages)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        return float(loss.item())

    def record_statistics(self, logger: Logger) -> None:
        """Log the guidance term summed per episode (``rollout/r_way``) once episodes have ended."""
        if self._r_way_buffer:
            logger.record("rollout/r_way", float(np.mean(self._r_way_buffer)))
