"""The waypoint side of HybridSAC's predictions: plans from observations, carried as a state.

HyTL's policy sees the current waypoint of a sequence planned from the episode's first
observation. At predict time there is no rollout to keep the sequences, so
:class:`WaypointInference` carries them in the ``state`` of SB3's ``predict``, as a recurrent
policy carries its hidden state: ``(plans, index, completed)``, a new plan for every env whose
``episode_start`` is set (its first waypoint current, never reached at reset), and otherwise
guidance moved on by one waypoint where the last call brought the end effector within
``way_dist`` of the current one, as in training. :class:`hytl_sb3.HybridSAC` builds one with its policy and answers ``predict``,
``waypoint_observation`` and ``plan_waypoints`` with it; the training envs' plans are
:class:`~hytl_sb3.hybrid_sac.waypoint_rollout.WaypointRollout`'s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.utils import is_vectorized_observation

from hytl_sb3.hybrid_sac.policies import HybridSACPolicy
from hytl_sb3.hybrid_sac.waypoint_rollout import end_effector_positions, with_waypoint
from hytl_sb3.waypoint_planning import WaypointGuidance

#: ``(plans (n, n_waypoints, 3), index (n,), completed (n,))``: the state
#: :meth:`WaypointInference.predict` returns.
WaypointState = tuple[np.ndarray, ...]


class WaypointInference:
    """Waypoint plans and current waypoints of the observations a policy is asked about.

    :param policy: the policy whose planner samples the waypoints
    :param observation_space: the env's observation space (without the waypoint)
    :param eef_key: observation key holding the end-effector position
    :param eef_slice: ``(start, stop)`` of the end-effector position in that key
    :param way_dist: distance (m) at which guidance moves on to the next waypoint
    :param progress_input: add the share of the plan reached to the observation
        (``"potential"`` guidance)
    """

    def __init__(
        self,
        policy: HybridSACPolicy,
        observation_space: spaces.Dict,
        eef_key: str,
        eef_slice: Sequence[int],
        way_dist: float,
        progress_input: bool = False,
    ) -> None:
        self.progress_input = progress_input
        self.policy = policy
        self.observation_space = observation_space
        self.eef_key = eef_key
        self.eef_slice = tuple(eef_slice)
        self.way_dist = way_dist

    def plan(
        self, observation: dict[str, np.ndarray], deterministic: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sample waypoint sequences from ``n`` vectorised first observations.

        :return: ``(n, n_waypoints, 3)`` waypoints and their ``(n,)`` log-probabilities
        """
        policy = self.policy
        assert policy.planner is not None, "the policy has no waypoint planner"
        obs_tensor, _ = policy.obs_to_tensor({key: observation[key] for key in self.observation_space.spaces})
        with th.no_grad():
            context = policy.planner_context(obs_tensor)
            start = th.as_tensor(
                end_effector_positions(observation, self.eef_key, self.eef_slice), device=policy.device
            )
            waypoints, log_prob = policy.planner.sample(context, start, deterministic=deterministic)
        return waypoints.cpu().numpy(), log_prob.cpu().numpy()

    def sample(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Sampled ``(n, n_waypoints, 3)`` waypoints of ``n`` vectorised observations (a rollout's planner)."""
        return self.plan(observation)[0]

    def observation(
        self,
        observation: dict[str, np.ndarray],
        state: WaypointState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[dict[str, np.ndarray], WaypointState]:
        """The vectorised observation with each env's current waypoint, and the next ``state``.

        See :meth:`hytl_sb3.HybridSAC.waypoint_observation`.
        """
        return self._with_waypoints(self._vectorised(observation)[0], state, episode_start, deterministic)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: WaypointState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, WaypointState]:
        """The policy's action for the observation with its waypoint, and the next ``state``.

        See :meth:`hytl_sb3.HybridSAC.predict`.
        """
        batch, vectorized = self._vectorised(observation)
        policy_observation, next_state = self._with_waypoints(batch, state, episode_start, deterministic)
        actions, _ = self.policy.predict(policy_observation, deterministic=deterministic)
        return (actions if vectorized else actions[0]), next_state

    def _vectorised(self, observation: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], bool]:
        """The observation as a batch, and whether it was one (SB3's check of every key's shape)."""
        arrays = {key: np.asarray(value) for key, value in observation.items()}
        vectorized = is_vectorized_observation(arrays, self.observation_space)
        return (arrays if vectorized else {key: value[None] for key, value in arrays.items()}), vectorized

    def _with_waypoints(
        self,
        batch: dict[str, np.ndarray],
        state: WaypointState | None,
        episode_start: np.ndarray | None,
        deterministic: bool,
    ) -> tuple[dict[str, np.ndarray], WaypointState]:
        n_envs = len(batch[self.eef_key])
        if state is None:
            guidance = WaypointGuidance(self.plan(batch, deterministic)[0], self.way_dist)
        else:
            guidance = WaypointGuidance(state[0], self.way_dist)
            guidance.index = np.array(state[1], dtype=np.int64)
            if len(state) > 2:
                guidance.completed = np.array(state[2], dtype=bool)
            starting = (
                np.ones(n_envs, dtype=bool) if episode_start is None else np.asarray(episode_start, bool)
            )
            # The previous call's outcome moves the continuing envs on; new episodes start afresh.
            before = (guidance.index.copy(), guidance.completed.copy())
            guidance.advance(end_effector_positions(batch, self.eef_key, self.eef_slice))
            guidance.index[starting], guidance.completed[starting] = before[0][starting], before[1][starting]
            if starting.any():
                new_plans = self.plan(batch, deterministic)[0]
                for env_index in np.flatnonzero(starting):
                    guidance.restart(env_index, new_plans[env_index])
        progress = guidance.progress() if self.progress_input else None
        next_state = (guidance.plans, guidance.index.copy(), guidance.completed.copy())
        return with_waypoint(batch, guidance.current(), progress), next_state
