"""N-step returns over Dict observations: SB3's ``NStepReplayBuffer`` for ``DictReplayBuffer``.

SB3 computes n-step returns at sampling time (``NStepReplayBuffer``) for Box observations only;
HyTL's observations are a Dict (state, formula tokens, waypoint). :class:`DictNStepReplayBuffer`
stores transitions exactly as ``DictReplayBuffer`` does and, for each sampled transition, sums
the discounted rewards of the next ``n_steps`` transitions of the same env up to the first end
of episode (termination or truncation, inclusive), returns the next observation and done flag of
the last of them, and the discount ``γ^m`` of the bootstrapped value (``m`` the transitions
summed) in ``discounts``, which SB3's SAC and :class:`hytl_sb3.HybridSAC` read. No correction for
the off-policy actions inside the window is made, as in SB3 and most n-step SAC variants.

Prior data (RLPD's symmetric sampling): a buffer whose first ``prior_rows`` rows hold prior data
(scripted demonstrations, ``hytl_sb3.runs.demos``) keeps them. :func:`keep_prior_rows` moves the
write position past them when it wraps around, and :func:`sample_with_prior` draws a fixed share
of each batch from them. The agent's own rows then form a ring of their own, which the n-step
windows follow.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples, ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


def prior_rows(buffer: ReplayBuffer | None) -> int:
    """Rows at the start of ``buffer`` that hold prior data (0: none marked)."""
    return int(getattr(buffer, "prior_rows", 0))


def keep_prior_rows(buffer: ReplayBuffer) -> None:
    """Once the buffer has wrapped around, write after the prior rows instead of over them."""
    rows = prior_rows(buffer)
    if rows and buffer.full and buffer.pos < rows:
        if rows >= buffer.buffer_size:
            raise ValueError(f"the prior data fills the whole replay buffer ({buffer.buffer_size} rows)")
        buffer.pos = rows


def prior_batch_rows(buffer: ReplayBuffer, batch_size: int, prior_fraction: float) -> int:
    """How many rows of a :func:`sample_with_prior` batch are prior rows: they come first."""
    upper = buffer.buffer_size if buffer.full else buffer.pos
    return batch_size if upper <= prior_rows(buffer) else round(batch_size * prior_fraction)


def sample_with_prior(
    buffer: ReplayBuffer, batch_size: int, prior_fraction: float, env: VecNormalize | None = None
) -> ReplayBufferSamples | DictReplayBufferSamples:
    """A batch with ``round(batch_size · prior_fraction)`` rows drawn uniformly from the prior
    rows, first, and the rest uniformly from the agent's own (all from the prior ones while
    there are none yet)."""
    rows = prior_rows(buffer)
    if not rows:
        raise ValueError("the replay buffer holds no prior data (no prior_rows marked)")
    upper = buffer.buffer_size if buffer.full else buffer.pos
    n_prior = prior_batch_rows(buffer, batch_size, prior_fraction)
    # numpy's global generator, as SB3's buffers (seeded by set_random_seed)
    if n_prior == batch_size:
        batch_inds = np.random.randint(0, rows, size=batch_size)  # noqa: NPY002
    else:
        batch_inds = np.concatenate(
            [
                np.random.randint(0, rows, size=n_prior),  # noqa: NPY002
                np.random.randint(rows, upper, size=batch_size - n_prior),  # noqa: NPY002
            ]
        )
    return buffer._get_samples(batch_inds, env=env)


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
        # With prior rows kept (see the module docstring), the agent's rows are a ring of their own
        # after them; a window from a prior row ends at its episode's end, inside the prior rows.
        kept = prior_rows(self)
        newest = (
            self.buffer_size - 1
            if kept and self.full and self.pos == kept
            else (self.pos - 1) % self.buffer_size
        )
        offsets = np.arange(self.n_steps)[None, :]
        starts = batch_inds[:, None]
        if kept:
            ring = self.buffer_size - kept
            window = np.where(starts >= kept, kept + (starts - kept + offsets) % ring, starts + offsets)
        else:
            window = (starts + offsets) % self.buffer_size  # [batch, n_steps]
        rows = env_indices[:, None]
        ended = (self.dones[window, rows] > 0) | (self.timeouts[window, rows] > 0) | (window == newest)
        last = np.where(ended.any(axis=1), ended.argmax(axis=1), self.n_steps - 1)  # inclusive
        summed = offsets <= last[:, None]
        rewards = self._normalize_reward(self.rewards[window, rows], env)
        returns = (rewards * self.gamma ** offsets.astype(np.float32) * summed).sum(axis=1, keepdims=True)
        discounts = (self.gamma ** summed.sum(axis=1, keepdims=True)).astype(np.float32)

        final = window[np.arange(len(batch_inds)), last]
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


__all__ = ["DictNStepReplayBuffer", "keep_prior_rows", "prior_rows", "sample_with_prior"]
