"""N-step returns over Dict observations: SB3's ``NStepReplayBuffer`` for ``DictReplayBuffer``.

SB3 computes n-step returns at sampling time (``NStepReplayBuffer``) for Box observations only;
HyTL's observations are a Dict (state, formula tokens, waypoint). :class:`DictNStepReplayBuffer`
stores transitions exactly as ``DictReplayBuffer`` does and, for each sampled transition, sums
the discounted rewards of the next ``n_steps`` transitions of the same env up to the first end
of episode (termination or truncation, inclusive), returns the next observation and done flag of
the last of them, and the discount ``γ^m`` of the bootstrapped value (``m`` the transitions
summed) in ``discounts``, which SB3's SAC and :class:`hytl_sb3.HybridSAC` read. No correction for
the off-policy actions inside the window is made, as in SB3 and most n-step SAC variants.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class DictNStepReplayBuffer(DictReplayBuffer):
    """A ``DictReplayBuffer`` whose samples carry n-step returns (see the module docstring).

    :param n_steps: transitions summed per sample (1: the one-step target)
    :param gamma: discount per transition
    Other arguments are ``DictReplayBuffer``'s (``optimize_memory_usage`` is not supported).
    """

    def __init__(self, *args, n_steps: int = 3, gamma: float = 0.99, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if n_steps < 1:
            raise ValueError(f"n_steps must be 1 or more, got {n_steps}")
        if self.optimize_memory_usage:
            raise NotImplementedError("DictNStepReplayBuffer does not support optimize_memory_usage=True")
        self.n_steps = n_steps
        self.gamma = gamma

    def _get_samples(  # type: ignore[override]
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        # numpy's global generator, as SB3's buffers (seeded by set_random_seed)
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))  # noqa: NPY002
        # The newest transition's successor is not stored yet (or is the oldest one, once the
        # buffer wraps): end every window there, as if the episode were truncated.
        newest = (self.pos - 1) % self.buffer_size
        offsets = np.arange(self.n_steps)[None, :]
        window = (batch_inds[:, None] + offsets) % self.buffer_size  # [batch, n_steps]
        rows = env_indices[:, None]
        ended = (self.dones[window, rows] > 0) | (self.timeouts[window, rows] > 0) | (window == newest)
        last = np.where(ended.any(axis=1), ended.argmax(axis=1), self.n_steps - 1)  # inclusive
        summed = offsets <= last[:, None]
        rewards = self._normalize_reward(self.rewards[window, rows], env)
        returns = (rewards * self.gamma ** offsets.astype(np.float32) * summed).sum(axis=1, keepdims=True)
        discounts = (self.gamma ** summed.sum(axis=1, keepdims=True)).astype(np.float32)

        final = (batch_inds + last) % self.buffer_size
        obs = self._normalize_obs(
            {key: value[batch_inds, env_indices] for key, value in self.observations.items()}, env
        )
        next_obs = self._normalize_obs(
            {key: value[final, env_indices] for key, value in self.next_observations.items()}, env
        )
        assert isinstance(obs, dict) and isinstance(next_obs, dict)
        dones = self.dones[final, env_indices] * (1 - self.timeouts[final, env_indices])
        return DictReplayBufferSamples(
            observations={key: self.to_torch(value) for key, value in obs.items()},
            actions=self.to_torch(self.actions[batch_inds, env_indices]),
            next_observations={key: self.to_torch(value) for key, value in next_obs.items()},
            dones=self.to_torch(dones.reshape(-1, 1)),
            rewards=self.to_torch(returns.astype(np.float32)),
            discounts=self.to_torch(discounts),
        )


__all__ = ["DictNStepReplayBuffer"]
