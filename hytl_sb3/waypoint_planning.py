"""The waypoint planning module (high level of HyTL's policy).

A GRU residual predictor, ``w_0 = eef(s_0)``, ``w_{i+1} = w_i + GRU(w_i, h_i)``: a stochastic
policy ``π_w = N(w̄_i, σ_i)`` with ``σ_i`` a linear map of ``h_i``. The whole sequence is sampled
once at episode start (per env of a vector env) from the first observation; the initial hidden
state is a linear map of the planning context (the robot state and, when the method has one,
the formula features). :class:`WaypointGuidance` keeps each env's sequence and which waypoint
is current: guidance moves on when the end effector comes within ``way_dist``.

The planner is trained by the paper's REINFORCE loss ``J_w = E[−log π_w(w) · (R̃ − b)]`` on
each finished episode's cumulative TL-PAMDP reward ``R̃`` with a mean-return baseline ``b``
(see :meth:`hytl_sb3.hybrid_sac.waypoint_rollout.WaypointRollout.train_planner`).
"""

from __future__ import annotations

import math

import numpy as np
import torch as th
from torch import nn

from hytl_sb3.task_representation import WAYPOINT_DIM


class WaypointPlanner(nn.Module):
    """GRU residual waypoint planner.

    :param context_dim: width of the planning context (state and formula features of ``s_0``)
    :param n_waypoints: waypoints per episode (6 in HyTL's code, 4 for Peg Insertion)
    :param hidden_dim: GRU hidden width (64)
    :param initial_std: initial σ of every waypoint step, in metres
    """

    def __init__(
        self,
        context_dim: int,
        *,
        n_waypoints: int = 6,
        hidden_dim: int = 64,
        initial_std: float = 0.05,
    ) -> None:
        super().__init__()
        self.initial_hidden = nn.Linear(context_dim, hidden_dim)
        self.gru = nn.GRUCell(WAYPOINT_DIM, hidden_dim)  # a waypoint is an end-effector position
        self.residual = nn.Linear(hidden_dim, WAYPOINT_DIM)
        self.log_std = nn.Linear(hidden_dim, WAYPOINT_DIM)
        self.n_waypoints = n_waypoints
        self.waypoint_dim = WAYPOINT_DIM
        # Start close to "stay where you are" with a few centimetres of exploration.
        for layer in (self.residual, self.log_std):
            nn.init.uniform_(layer.weight, -1e-3, 1e-3)
        nn.init.zeros_(self.residual.bias)
        nn.init.constant_(self.log_std.bias, math.log(initial_std))

    def _unroll(
        self, context: th.Tensor, start: th.Tensor, waypoints: th.Tensor | None, deterministic: bool
    ) -> tuple[th.Tensor, th.Tensor]:
        hidden = th.tanh(self.initial_hidden(context))
        previous = start
        sampled, log_prob = [], th.zeros(start.shape[0], device=start.device)
        for index in range(self.n_waypoints):
            hidden = self.gru(previous, hidden)
            mean = previous + self.residual(hidden)
            std = th.exp(th.clamp(self.log_std(hidden), -7.0, 1.0))
            distribution = th.distributions.Normal(mean, std)
            if waypoints is not None:
                waypoint = waypoints[:, index]
            elif deterministic:
                waypoint = mean
            else:
                waypoint = distribution.sample()
            log_prob = log_prob + distribution.log_prob(waypoint).sum(dim=-1)
            sampled.append(waypoint)
            previous = waypoint
        return th.stack(sampled, dim=1), log_prob

    def sample(
        self, context: th.Tensor, start: th.Tensor, deterministic: bool = False
    ) -> tuple[th.Tensor, th.Tensor]:
        """Sample a waypoint sequence.

        :param context: ``(N, context_dim)`` planning context
        :param start: ``(N, 3)`` end-effector position ``w_0``
        :param deterministic: use the means ``w̄_i`` instead of sampling
        :return: ``(N, n_waypoints, 3)`` waypoints ``w_1..w_n`` and their ``(N,)`` log-probability
        """
        return self._unroll(context, start, None, deterministic)

    def log_prob(self, context: th.Tensor, start: th.Tensor, waypoints: th.Tensor) -> th.Tensor:
        """``log π_w`` of given waypoint sequences (for REINFORCE).

        :param context: ``(N, context_dim)`` planning context
        :param start: ``(N, 3)`` end-effector position ``w_0``
        :param waypoints: ``(N, n_waypoints, 3)`` sampled waypoints
        :return: ``(N,)`` log-probabilities
        """
        return self._unroll(context, start, waypoints, deterministic=False)[1]


class WaypointGuidance:
    """Each env's waypoint sequence and the index of its current waypoint.

    A waypoint is earned by a call that brings the end effector within ``way_dist`` of it:
    :meth:`advance` moves on by at most one waypoint per call, and a new plan starts at its first
    waypoint whatever the start position (the first waypoint of a plan sampled near ``w_0`` would
    otherwise count as reached at reset, and several close waypoints in one call).

    :param plans: ``(n_envs, n_waypoints, 3)`` waypoints ``w_1..w_n``
    :param way_dist: distance (m) at which a waypoint counts as reached
    """

    def __init__(self, plans: np.ndarray, way_dist: float) -> None:
        self.plans = np.array(plans, dtype=np.float32)
        self.index = np.zeros(len(self.plans), dtype=np.int64)
        self.way_dist = way_dist
        #: Per env, whether the end effector has come within ``way_dist`` of the last waypoint.
        self.completed = np.zeros(len(self.plans), dtype=bool)

    @property
    def n_waypoints(self) -> int:
        return int(self.plans.shape[1])

    def current(self) -> np.ndarray:
        """``(n_envs, 3)`` current waypoint of every env."""
        return self.plans[np.arange(len(self.plans)), self.index]

    def reached(self) -> np.ndarray:
        """``(n_envs,)`` number of waypoints reached so far (``n_waypoints`` once completed)."""
        return self.index + self.completed

    def progress(self) -> np.ndarray:
        """``(n_envs, 1)`` share of the plan reached, in ``[0, 1]`` (the ``waypoint_progress`` input)."""
        return (self.reached() / self.n_waypoints).astype(np.float32)[:, None]

    def distance(self, eef: np.ndarray) -> np.ndarray:
        """``(n_envs,)`` distance of each end effector to its current waypoint."""
        return np.linalg.norm(np.asarray(eef, dtype=np.float32) - self.current(), axis=1)

    def advance(self, eef: np.ndarray) -> None:
        """After a call: move on by one waypoint where the end effector is within ``way_dist`` of
        the current one (the last one stays current and is marked completed)."""
        within = self.distance(eef) < self.way_dist
        last = self.n_waypoints - 1
        moving_on = within & (self.index < last)
        self.completed |= within & (self.index == last)
        self.index[moving_on] += 1

    def restart(self, env_index: int, plan: np.ndarray) -> None:
        """Give env ``env_index`` a new sequence, starting at its first waypoint."""
        self.plans[env_index] = plan
        self.index[env_index] = 0
        self.completed[env_index] = False
