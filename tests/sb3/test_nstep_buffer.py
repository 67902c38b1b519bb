"""N-step returns over Dict observations (``DictNStepReplayBuffer``) and HybridSAC's ``n_steps``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium import spaces
from small_models import small_model_settings
from stable_baselines3.common.buffers import NStepReplayBuffer

from hytl_sb3.hybrid_sac.buffers import DictNStepReplayBuffer
from hytl_sb3.presets import make_model

BOX = spaces.Box(-10.0, 100.0, (2,), np.float32)
ACTION = spaces.Box(-1.0, 1.0, (1,), np.float32)


def _fill(buffer, rewards, dones, truncated=()) -> None:
    for index, (reward, done) in enumerate(zip(rewards, dones, strict=True)):
        obs = np.full((1, 2), index, np.float32)
        next_obs = obs + 0.5
        observation = {"x": obs} if isinstance(buffer, DictNStepReplayBuffer) else obs
        next_observation = {"x": next_obs} if isinstance(buffer, DictNStepReplayBuffer) else next_obs
        infos = [{"TimeLimit.truncated": index in truncated}]
        buffer.add(
            observation, next_observation, np.zeros((1, 1)), np.array([reward]), np.array([done]), infos
        )


def test_returns_stop_at_the_episode_end_and_at_the_newest_transition() -> None:
    buffer = DictNStepReplayBuffer(16, spaces.Dict({"x": BOX}), ACTION, device="cpu", n_steps=3, gamma=0.5)
    # Episode 1: rewards 1, 2, 3, 4 (terminated at index 3); episode 2 is still running: 10, 20.
    _fill(buffer, [1, 2, 3, 4, 10, 20], [0, 0, 0, 1, 0, 0])
    samples = buffer._get_samples(np.arange(6))
    np.testing.assert_allclose(samples.rewards.squeeze(1), [2.75, 4.5, 5.0, 4.0, 20.0, 20.0])
    np.testing.assert_allclose(samples.discounts.squeeze(1), [0.125, 0.125, 0.25, 0.5, 0.25, 0.5])
    np.testing.assert_array_equal(samples.dones.squeeze(1), [0, 1, 1, 1, 0, 0])
    # The next observation is the last summed transition's: index 2 for index 0, 3 for 2, 5 for 4.
    np.testing.assert_allclose(samples.next_observations["x"][:, 0], [2.5, 3.5, 3.5, 3.5, 5.5, 5.5])
    np.testing.assert_allclose(samples.observations["x"][:, 0], np.arange(6))


def test_a_truncated_episode_ends_the_window_without_a_terminal_done() -> None:
    buffer = DictNStepReplayBuffer(16, spaces.Dict({"x": BOX}), ACTION, device="cpu", n_steps=3, gamma=0.5)
    _fill(buffer, [1, 2, 7, 8], [0, 1, 0, 0], truncated={1})
    samples = buffer._get_samples(np.array([0, 1]))
    np.testing.assert_allclose(samples.rewards.squeeze(1), [2.0, 2.0])
    np.testing.assert_allclose(samples.discounts.squeeze(1), [0.25, 0.5])
    np.testing.assert_array_equal(samples.dones.squeeze(1), [0, 0])  # truncation bootstraps


def test_the_same_samples_as_sb3s_box_buffer() -> None:
    rng = np.random.default_rng(0)
    rewards = rng.normal(size=40)
    dones = rng.random(40) < 0.15
    truncated = {int(i) for i in np.flatnonzero(dones) if rng.random() < 0.5}
    ours = DictNStepReplayBuffer(32, spaces.Dict({"x": BOX}), ACTION, device="cpu", n_steps=4, gamma=0.9)
    sb3 = NStepReplayBuffer(32, BOX, ACTION, device="cpu", n_steps=4, gamma=0.9)
    for buffer in (ours, sb3):
        _fill(buffer, rewards, dones, truncated)  # 40 transitions in 32 slots: the buffer wrapped
    indices = np.array([0, 3, 7, 8, 15, 20, 30, 31])
    np.random.seed(1)  # noqa: NPY002  (the buffers draw env indices from numpy's global generator)
    a = ours._get_samples(indices)
    np.random.seed(1)  # noqa: NPY002  (the buffers draw env indices from numpy's global generator)
    b = sb3._get_samples(indices)
    for name in ("rewards", "discounts", "dones"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-6)
    np.testing.assert_allclose(a.next_observations["x"], b.next_observations)


TINY = small_model_settings(batch_size=16, learning_starts=20, buffer_size=500, net_arch=(16, 16))


@pytest.mark.slow
@pytest.mark.usefixtures("one_torch_thread")
def test_hybrid_sac_learns_with_n_step_targets(make_env) -> None:
    model = make_model("hytl", make_env(), seed=0, n_steps=3, **TINY)
    assert isinstance(model.replay_buffer, DictNStepReplayBuffer) and model.replay_buffer.n_steps == 3
    assert model.replay_buffer.gamma == model.gamma
    replay = model.replay_buffer
    original = replay._get_samples
    seen = []
    replay._get_samples = lambda *args, **kwargs: seen.append(original(*args, **kwargs)) or seen[-1]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a [batch] against [batch, batch] target would warn
        model.learn(60)
    assert model._n_updates > 0 and seen and seen[0].discounts.shape == (TINY["batch_size"], 1)
    with pytest.raises(ValueError, match="n_steps must be 1 or more"):
        make_model("maple", make_env(), seed=0, n_steps=0, **TINY)


def test_prior_rows_are_kept_when_the_buffer_wraps_and_sampled_at_their_share() -> None:
    from hytl_sb3.hybrid_sac.buffers import keep_prior_rows, sample_with_prior

    buffer = DictNStepReplayBuffer(8, spaces.Dict({"x": BOX}), ACTION, device="cpu", n_steps=3, gamma=0.5)
    _fill(buffer, [90, 91, 92], [0, 0, 1])  # a 3-call demonstration in rows 0-2
    buffer.prior_rows = 3
    with pytest.raises(ValueError, match="holds no prior data"):
        sample_with_prior(DictNStepReplayBuffer(8, spaces.Dict({"x": BOX}), ACTION, device="cpu"), 4, 0.5)
    np.random.seed(0)  # noqa: NPY002  (the buffers draw from numpy's global generator)
    alone = sample_with_prior(buffer, 16, 0.5)  # no own rows yet: the whole batch is prior data
    assert (alone.observations["x"][:, 0] < 3).all()
    for reward in range(1, 9):  # 8 own transitions in a buffer of 8 rows with 3 kept
        _fill(buffer, [reward], [0])
        row = (buffer.pos - 1) % 8
        buffer.observations["x"][row], buffer.next_observations["x"][row] = 10 + reward, 10.5 + reward
        keep_prior_rows(buffer)
    assert buffer.full and buffer.pos == 3 + 8 % 5  # rows 3-7 are a ring: rewards 6, 7, 8, 4, 5
    np.testing.assert_array_equal(buffer.rewards[:, 0], [90, 91, 92, 6, 7, 8, 4, 5])
    batch = sample_with_prior(buffer, 64, 0.25)
    observed = batch.observations["x"][:, 0].numpy()
    assert (observed[:16] < 3).all() and (observed[16:] > 10).all()  # a quarter from the prior rows
    # n-step windows follow the own rows' ring: row 7 (reward 5) goes on to row 3 (6) and row 4
    # (7), row 6 (4) to rows 7 and 3, the newest (row 5, reward 8) ends its window, and a prior
    # row's window ends with its episode.
    samples = buffer._get_samples(np.array([7, 6, 5, 0]))
    np.testing.assert_allclose(
        samples.rewards.squeeze(1), [5 + 3 + 7 / 4, 4 + 2.5 + 6 / 4, 8, 90 + 45.5 + 23]
    )
    np.testing.assert_allclose(samples.next_observations["x"][:, 1], [17.5, 16.5, 18.5, 2.5])
