"""How :class:`hytl_sb3.HybridSAC` acts and collects experience: SB3's rollout hooks, with waypoints.

:class:`HybridRollouts` is the part of HybridSAC that SB3's off-policy loop calls while it
collects rollouts and that :meth:`predict` serves: the warm-up's uniform hybrid action, the
low-level steps of each stored transition (:mod:`hytl_sb3.hybrid_sac.steps`), the prior rows
kept through a wrap of the buffer, and the waypoint side of every hook. The waypoint bookkeeping
itself is :class:`~hytl_sb3.hybrid_sac.waypoint_rollout.WaypointRollout`'s (training envs) and
:class:`~hytl_sb3.hybrid_sac.waypoint_inference.WaypointInference`'s (``predict``); the
attributes these methods read are HybridSAC's options, documented there.
"""

from __future__ import annotations

from copy import deepcopy
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.type_aliases import MaybeCallback

from hytl_sb3.hybrid_sac.buffers import DictNStepReplayBuffer, keep_prior_rows
from hytl_sb3.hybrid_sac.policies import HybridActor, HybridSACPolicy
from hytl_sb3.hybrid_sac.steps import StoreStepOnStop, count_low_level_steps
from hytl_sb3.hybrid_sac.waypoint_inference import WaypointInference
from hytl_sb3.hybrid_sac.waypoint_rollout import WaypointRollout
from hytl_sb3.task_representation import WAYPOINT_DIM, WAYPOINT_KEY, WAYPOINT_PROGRESS_KEY


class HybridRollouts(SAC):
    """SB3's rollout hooks of :class:`hytl_sb3.HybridSAC` and its waypoint methods (see the module doc)."""

    policy: HybridSACPolicy
    actor: HybridActor
    num_primitives: int
    use_waypoints: bool
    way_dist: float
    eef_key: str
    eef_slice: tuple[int, int]
    waypoint_guidance: str
    waypoint_shaping_weight: float
    waypoint_bonus_once: bool
    planner_baseline_window: int
    bootstrap_time_limits: bool
    _waypoint_rollout: WaypointRollout | None

    def policy_observation_space(self) -> spaces.Dict:
        """The env's observation space, plus the ``"waypoint"`` key when waypoints are used."""
        assert isinstance(self.observation_space, spaces.Dict)
        if not self.use_waypoints:
            return self.observation_space
        extra = {WAYPOINT_KEY: spaces.Box(-np.inf, np.inf, (WAYPOINT_DIM,), np.float32)}
        if self.waypoint_guidance == "potential":
            extra[WAYPOINT_PROGRESS_KEY] = spaces.Box(0.0, 1.0, (1,), np.float32)
        return spaces.Dict({**self.observation_space.spaces, **extra})

    def _setup_replay_buffer(self, policy_space: spaces.Dict) -> None:
        """SB3's replay buffer over the policy's space (n-step returns for ``n_steps > 1``)."""
        if self.n_steps < 1:
            raise ValueError(f"n_steps must be 1 or more, got {self.n_steps}")
        if self.replay_buffer_class is None and self.n_steps > 1:
            self.replay_buffer_class = DictNStepReplayBuffer
            self.replay_buffer_kwargs = {
                "n_steps": self.n_steps,
                "gamma": self.gamma,
                **self.replay_buffer_kwargs,
            }
        elif self.replay_buffer_class is None:
            self.replay_buffer_class = DictReplayBuffer
        if not self.bootstrap_time_limits:
            if self.replay_buffer_kwargs.get("handle_timeout_termination", False):
                raise ValueError(
                    "bootstrap_time_limits=False and replay_buffer_kwargs={'handle_timeout_termination': "
                    "True} contradict each other: pass one of them"
                )
            self.replay_buffer_kwargs = {**self.replay_buffer_kwargs, "handle_timeout_termination": False}
        if self.replay_buffer is None:
            self.replay_buffer = self.replay_buffer_class(
                self.buffer_size,
                policy_space,
                self.action_space,
                device=self.device,
                n_envs=self.n_envs,
                optimize_memory_usage=self.optimize_memory_usage,
                **self.replay_buffer_kwargs,
            )

    def dump_logs(self) -> None:
        # The waypoint guidance term, summed per episode, beside SB3's ep_rew_mean (which holds
        # the env's TL-PAMDP reward alone).
        if self._waypoint_rollout is not None:
            self._waypoint_rollout.record_statistics(self.logger)
        super().dump_logs()

    def waypoint_rollout(self, n_envs: int, stats_window: int) -> WaypointRollout:
        """A :class:`WaypointRollout` with this model's guidance, for ``n_envs`` envs."""
        assert isinstance(self.observation_space, spaces.Dict)
        return WaypointRollout(
            n_envs,
            list(self.observation_space.spaces),
            self.eef_key,
            self.eef_slice,
            self.way_dist,
            self.waypoint_shaping_weight,
            self.planner_baseline_window,
            stats_window,
            bonus_once=self.waypoint_bonus_once,
            guidance=self.waypoint_guidance,
            gamma=self.gamma,
        )

    @property
    def last_waypoints(self) -> np.ndarray | None:
        """``(n_envs, n_waypoints, 3)`` plans of the training envs (``None`` before learning)."""
        return None if self._waypoint_rollout is None else self._waypoint_rollout.last_waypoints

    def plan_waypoints(
        self, observation: dict[str, np.ndarray], deterministic: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sample waypoint sequences from (vectorised) first observations.

        :return: ``(n, n_waypoints, 3)`` waypoints and their ``(n,)`` log-probabilities
        """
        return self._inference().plan(observation, deterministic)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ):
        last_obs = self._last_obs
        result = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        rollout = self._waypoint_rollout
        if rollout is not None and (self._last_obs is not last_obs or not rollout.started):
            # New episodes (start of learning or reset envs): plan every training env.
            assert isinstance(self._last_obs, dict)
            rollout.start(self._last_obs, self._inference().sample(self._last_obs))
        return result

    def waypoint_observation(
        self,
        observation: dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[dict[str, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """The observation the policy sees: the env's, vectorised, with each env's current waypoint.

        :param observation: the env's observation (single or vectorised)
        :param state: ``(waypoints, index)`` returned by the previous call, or ``None`` (plan afresh)
        :param episode_start: which envs start an episode (they get a new plan)
        :param deterministic: use the planner's means instead of sampling
        :return: the vectorised observation with :data:`WAYPOINT_KEY` and the next ``state``
        """
        return self._inference().observation(observation, state, episode_start, deterministic)  # type: ignore[arg-type]

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Action of the policy; with waypoints, ``state`` carries each env's plan (see the class doc).

        :param observation: the env's observation (single or vectorised)
        :param state: ``(waypoints, index)`` returned by the previous call, or ``None``
        :param episode_start: which envs start an episode (they get a new plan)
        :param deterministic: mode of the primitive, the parameters and the waypoints
        :return: the action and the next ``state`` (``None`` without waypoints)
        """
        if not self.use_waypoints or WAYPOINT_KEY in observation:
            return self.policy.predict(observation, state, episode_start, deterministic)
        assert isinstance(observation, dict)
        return self._inference().predict(observation, state, episode_start, deterministic)  # type: ignore[arg-type]

    def _inference(self) -> WaypointInference:
        assert isinstance(self.observation_space, spaces.Dict)
        return WaypointInference(
            self.policy,
            self.observation_space,
            self.eef_key,
            self.eef_slice,
            self.way_dist,
            progress_input=self.waypoint_guidance == "potential",
        )

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:
            # Warm-up: uniform primitive among the allowed ones, uniform parameters.
            action = np.array([self.action_space.sample() for _ in range(n_envs)], dtype=np.float32)
            allowed = np.flatnonzero(self.actor.allowed_mask.cpu().numpy())
            chosen = self.action_space.np_random.choice(allowed, size=n_envs)
            action[:, : self.num_primitives] = -1.0
            action[np.arange(n_envs), chosen] = 1.0
        else:
            observation = self._last_obs
            assert isinstance(observation, dict)
            if self._waypoint_rollout is not None:
                observation = self._waypoint_rollout.policy_observation(observation)
            action, _ = self.policy.predict(observation, deterministic=False)
        if action_noise is not None:
            action = np.clip(action + action_noise(), -1, 1)
        return action, action

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        count_low_level_steps(self, infos)
        rollout = self._waypoint_rollout
        if rollout is None:
            super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
            keep_prior_rows(replay_buffer)
            return
        assert isinstance(new_obs, dict) and isinstance(self._last_obs, dict)
        if self._vec_normalize_env is not None:
            raise NotImplementedError("HybridSAC with waypoints does not support VecNormalize")
        next_obs = deepcopy(new_obs)
        for env_index, done in enumerate(dones):
            if done and infos[env_index].get("terminal_observation") is not None:
                for key in next_obs:
                    next_obs[key][env_index] = infos[env_index]["terminal_observation"][key]
        # SB3's VecEnvs mark a time limit in the info; any other end of an episode is terminal.
        terminated = np.array(
            [
                bool(done) and not info.get("TimeLimit.truncated", False)
                for done, info in zip(dones, infos, strict=True)
            ]
        )
        observation, next_observation, stored_reward = rollout.transition(
            self._last_obs, next_obs, new_obs, reward, dones, self._inference().sample, terminated
        )
        replay_buffer.add(
            observation,  # type: ignore[arg-type]
            next_observation,  # type: ignore[arg-type]
            buffer_action,
            stored_reward,
            dones,
            infos,
        )
        keep_prior_rows(replay_buffer)
        self._last_obs = new_obs

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        return StoreStepOnStop(self, super()._init_callback(callback, progress_bar))
