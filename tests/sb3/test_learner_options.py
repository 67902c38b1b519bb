"""Tests of HybridSAC's learner options: parameter-loss weighting, the exact soft target, critic
LayerNorm, the temperatures' learning rate, the learning rate after the entropy switch and
gradient clipping. Each option changes one line of the update; each test checks that line."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import pytest
import torch as th
from small_models import small_model_settings
from stable_baselines3.common.logger import configure
from torch import nn

from hytl_envs.wrappers import FlattenHybridAction
from hytl_sb3 import HybridSAC
from hytl_sb3.hybrid_sac.losses import cloning_loss
from hytl_sb3.hybrid_sac.update import exact_next_value
from hytl_sb3.presets import PROFILES, make_model

SMALL = small_model_settings(
    learning_rate=1e-3, learning_starts=64, n_waypoints=2, low_level_steps_per_gradient_step=None
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def warmed_up(make_env: Callable[[], gymnasium.Env], preset: str = "maple", **overrides: Any) -> HybridSAC:
    """A model whose replay buffer holds its warm-up transitions and that has not trained yet."""
    model = make_model(preset, make_env(), seed=0, **{**SMALL, **overrides})
    model.set_logger(configure(None, []))
    model.learn(SMALL["learning_starts"])
    assert model._n_updates == 0
    return model


def parameter_head_gradient(model: HybridSAC, primitive: int) -> float:
    """Norm of the last gradient of the mean/log-std rows of one primitive's parameter block."""
    actor = model.actor
    block = 2 * actor.parameter_dim
    rows = slice(primitive * block, (primitive + 1) * block)
    grad = actor.parameter_head.weight.grad
    assert grad is not None
    return float(grad[rows].norm())


def choose_only(model: HybridSAC, primitive: int) -> None:
    """Make the primitive head pick ``primitive`` with probability 1 - ~e^-60."""
    with th.no_grad():
        model.actor.primitive_head.weight.zero_()
        model.actor.primitive_head.bias.fill_(0.0)
        model.actor.primitive_head.bias[primitive] = 60.0


@pytest.mark.parametrize("weighting", ["policy", "uniform"])
def test_parameter_loss_weighting_decides_whether_unchosen_primitives_learn_to_aim(
    make_env, weighting: str
) -> None:
    model = warmed_up(make_env, parameter_loss_weighting=weighting)
    choose_only(model, 0)
    model.train(gradient_steps=1, batch_size=SMALL["batch_size"])
    chosen, unchosen = parameter_head_gradient(model, 0), parameter_head_gradient(model, 2)
    assert chosen > 1e-4
    if weighting == "policy":  # MAPLE: the gradient of x_k is weighted by π_k ≈ e^-60
        assert unchosen < 1e-12
    else:
        assert unchosen > 1e-4


def test_uniform_weighting_keeps_the_primitive_choice_of_the_policy(make_env) -> None:
    # The primitive head's gradient is the same under both weightings: only the parameters differ.
    gradients = []
    for weighting in ("policy", "uniform"):
        model = warmed_up(make_env, parameter_loss_weighting=weighting)
        model.train(gradient_steps=1, batch_size=SMALL["batch_size"])
        gradients.append(model.actor.primitive_head.bias.grad.clone())
    # Same seed, same batch, same networks: the primitive head sees identical gradients.
    assert th.allclose(gradients[0], gradients[1], atol=1e-6)


def test_exact_target_is_the_expectation_over_next_primitives(make_env) -> None:
    model = warmed_up(make_env, target_expectation="exact")
    assert model._update.next_value is exact_next_value
    observations = model.replay_buffer.sample(16).next_observations
    with th.no_grad():
        features = model.policy.extract_features(observations, model.policy.features_extractor)
        alpha_k, alpha_p = th.tensor(0.7), th.tensor(0.3)
        th.manual_seed(1)
        exact = exact_next_value(model.policy, features, alpha_k, alpha_p)
        th.manual_seed(1)  # the same parameters x_k' for every next primitive
        log_pi_k, parameters, log_pi_p = model.actor.sample_all(features)
        eye = th.eye(model.num_primitives)
        expected = th.zeros(16)
        for k in range(model.num_primitives):
            actions = th.cat([eye[k].expand(16, -1), parameters[:, k]], dim=1)
            q = model.critic_target(features, actions).min(dim=0).values
            soft = q - alpha_k * log_pi_k[:, k] - alpha_p * log_pi_p[:, k]
            expected += log_pi_k[:, k].exp() * soft
    assert th.allclose(exact, expected, atol=1e-5)


def test_exact_target_trains(make_env) -> None:
    model = warmed_up(make_env, target_expectation="exact")
    before = [p.clone() for p in model.critic.parameters()]
    model.train(gradient_steps=3, batch_size=SMALL["batch_size"])
    assert model._n_updates == 3
    assert any(not th.equal(a, b) for a, b in zip(before, model.critic.parameters(), strict=True))
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])


def test_critic_layer_norm_sits_after_each_hidden_layer_and_is_frozen_in_the_actor_loss(make_env) -> None:
    model = warmed_up(make_env, critic_layer_norm=True)
    for q_network in model.critic.q_networks:
        kinds = [type(layer) for layer in q_network]
        assert kinds == [nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear]
    # The actor loss path (frozen=True) sends no gradient into the critic's LayerNorm weights.
    features = th.randn(4, model.critic.features_dim)
    actions = th.zeros(4, 3, model.action_space.shape[0])
    actions.requires_grad_(True)
    part = model.critic.features_part(features).detach()
    model.critic.from_features_part(part, actions, frozen=True).sum().backward()
    layer_norm = model.critic.q_networks[0][1]
    assert layer_norm.weight.grad is None
    assert actions.grad is not None and actions.grad.abs().sum() > 0
    # The critic loss trains them; a saved-and-rebuilt policy has them too.
    before = layer_norm.weight.clone()
    model.train(gradient_steps=2, batch_size=SMALL["batch_size"])
    assert not th.equal(before, layer_norm.weight)
    assert model.policy._get_constructor_parameters()["critic_layer_norm"] is True


def test_temperatures_have_their_own_learning_rate(make_env) -> None:
    moved = {}
    for lr in (None, 1e-2):
        model = warmed_up(make_env, ent_coef_learning_rate=lr)
        model.train(gradient_steps=20, batch_size=SMALL["batch_size"])
        assert model.ent_coef_optimizer.param_groups[0]["lr"] == (lr or SMALL["learning_rate"])
        assert model.policy.optimizer.param_groups[0]["lr"] == SMALL["learning_rate"]
        moved[lr] = abs(float(model.log_ent_coef_discrete.detach()))  # from log(1) = 0
    # Adam moves log α by about its learning rate per step.
    assert moved[None] <= 20 * SMALL["learning_rate"] * 1.01
    assert moved[1e-2] > 5 * moved[None]


def test_learning_rate_after_switch(make_env) -> None:
    model = warmed_up(make_env, learning_rate_after_switch=1e-5, entropy_switch_steps=2)
    model.train(gradient_steps=2, batch_size=SMALL["batch_size"])
    assert model.policy.optimizer.param_groups[0]["lr"] == SMALL["learning_rate"]
    model.train(gradient_steps=1, batch_size=SMALL["batch_size"])  # now past the switch
    assert model.policy.optimizer.param_groups[0]["lr"] == 1e-5
    assert model.logger.name_to_value["train/learning_rate"] == 1e-5
    assert model.ent_coef_optimizer.param_groups[0]["lr"] == SMALL["learning_rate"]


def test_max_grad_norm_clips_the_networks_gradient(make_env) -> None:
    model = warmed_up(make_env, max_grad_norm=1e-3)
    model.train(gradient_steps=1, batch_size=SMALL["batch_size"])
    grads = [p.grad for p in model.policy.optimizer.param_groups[0]["params"] if p.grad is not None]
    assert float(th.linalg.vector_norm(th.stack([g.norm() for g in grads]))) <= 1e-3 * 1.001


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("parameter_loss_weighting", "equal", "'policy', 'uniform'"),
        ("target_expectation", "mean", "'sample', 'exact'"),
        ("max_grad_norm", 0.0, "must be positive"),
        ("ent_coef_learning_rate", -1.0, "must be positive"),
        ("learning_rate_after_switch", 0.0, "must be positive"),
    ],
)
def test_bad_learner_options_are_refused(make_env, option: str, value: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_model("maple", make_env(), **{**SMALL, option: value})


def test_the_paper_profile_keeps_maples_update() -> None:
    # MAPLE's method stays the default; the deviations are named in a profile.
    for option in (
        "ent_coef_learning_rate",
        "parameter_loss_weighting",
        "target_expectation",
        "critic_layer_norm",
        "discrete_entropy_backup",
        "max_grad_norm",
        "learning_rate_after_switch",
        "discrete_entropy_scales",
    ):
        assert option not in PROFILES["paper"]
    # Prior data is an option outside the paper's methods: in no profile at all.
    assert all("prior_batch_fraction" not in profile for profile in PROFILES.values())


@pytest.mark.parametrize("backup", [True, False])
@pytest.mark.parametrize("expectation", ["sample", "exact"])
def test_discrete_entropy_backup_decides_whether_alpha_k_enters_the_critic_target(
    make_env, backup: bool, expectation: str
) -> None:
    critic_losses = []
    for alpha_k in (0.5, 20.0):
        model = warmed_up(make_env, discrete_entropy_backup=backup, target_expectation=expectation)
        model.replay_buffer.dones[:] = 0.0  # the fake episodes last one call: bootstrap anyway
        with th.no_grad():
            model.log_ent_coef_discrete.fill_(float(np.log(alpha_k)))
        model.train(gradient_steps=1, batch_size=SMALL["batch_size"])
        critic_losses.append(model.logger.name_to_value["train/critic_loss"])
    if backup:
        assert critic_losses[0] != pytest.approx(critic_losses[1], rel=1e-3)
    else:  # the first critic loss is computed before any update: α_k is its only difference
        assert critic_losses[0] == pytest.approx(critic_losses[1], rel=1e-6)


class _NoLowLevelSteps(gymnasium.Wrapper):
    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        info.pop("low_level_steps")
        return observation, reward, terminated, truncated, info


def test_an_env_without_low_level_steps_is_refused_not_miscounted(make_env) -> None:
    model = make_model(
        "maple", _NoLowLevelSteps(make_env()), seed=0, **{**SMALL, "low_level_steps_per_gradient_step": 3.0}
    )
    model.set_logger(configure(None, []))
    with pytest.raises(ValueError, match=r"info\['low_level_steps'\]"):
        model.learn(SMALL["learning_starts"] + 5)
    # SB3's per-call ratio does not need the key.
    model = make_model("maple", _NoLowLevelSteps(make_env()), seed=0, **SMALL)
    model.set_logger(configure(None, []))
    model.learn(SMALL["learning_starts"] + 5)
    assert model._n_updates > 0


def test_prior_rows_stay_through_a_wrap_and_are_checkpointed(make_env, tmp_path) -> None:
    from hytl_sb3.runs.checkpoints import load_replay_buffer, save_replay_buffer

    settings = {**SMALL, "buffer_size": 50, "learning_starts": 5, "prior_batch_fraction": 0.5}
    model = make_model("maple", make_env(), seed=0, **settings)
    model.set_logger(configure(None, []))
    with pytest.raises(ValueError, match=r"needs prior data .* \(hytl-train --demos N"):
        model.learn(10)
    model.prior_batch_fraction = 0.0  # collect 20 one-call episodes, then call them prior data
    model.learn(20)
    model.replay_buffer.prior_rows, model.prior_batch_fraction = 20, 0.5
    prior = model.replay_buffer.observations["state"][:20].copy()
    model.learn(45, reset_num_timesteps=False)  # 65 transitions through 50 rows
    buffer = model.replay_buffer
    assert buffer.full and 20 <= buffer.pos < 50 and model._n_updates > 45
    np.testing.assert_array_equal(buffer.observations["state"][:20], prior)
    save_replay_buffer(buffer, tmp_path / "buffer.npz")
    restored = make_model("maple", make_env(), seed=0, **settings)
    load_replay_buffer(restored, tmp_path / "buffer.npz")
    assert restored.replay_buffer.prior_rows == 20 and restored.replay_buffer.pos == buffer.pos


def prior_data_model(make_env, **overrides: Any) -> HybridSAC:
    """A model whose buffer starts with 20 transitions marked as prior data."""
    settings = {**SMALL, "buffer_size": 100, "learning_starts": 5, **overrides}
    fraction, bc_weight = settings.pop("prior_batch_fraction", 0.5), settings.pop("bc_weight", 0.0)
    model = make_model("maple", make_env(), seed=0, **settings)
    model.set_logger(configure(None, []))
    model.learn(20)
    model.replay_buffer.prior_rows, model.prior_batch_fraction, model.bc_weight = 20, fraction, bc_weight
    # One demonstrated action everywhere: the third primitive, every parameter at 0.5.
    actions = model.replay_buffer.actions[:20]
    actions[:] = 0.5
    actions[..., : model.num_primitives] = -1.0
    actions[..., 2] = 1.0
    return model


def test_bc_weight_is_refused_without_prior_sampling_or_out_of_range(make_env) -> None:
    with pytest.raises(ValueError, match=r"needs prior_batch_fraction > 0 \(hytl-train --demos N"):
        make_model("maple", make_env(), seed=0, **SMALL, bc_weight=1.0)
    for weight in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="bc_weight must be 0 or more"):
            make_model("maple", make_env(), seed=0, **SMALL, prior_batch_fraction=0.5, bc_weight=weight)
    assert all("bc_weight" not in profile for profile in PROFILES.values())


def test_cloning_loss_takes_the_rows_the_q_filter_keeps(make_env) -> None:
    model = prior_data_model(make_env, bc_weight=0.5)
    buffer, policy = model.replay_buffer, model.policy
    data = buffer._get_samples(np.arange(8))
    with th.no_grad():
        features = policy.extract_features(data.observations, policy.features_extractor)
        log_pi_k, mean, _ = model.actor.heads(features)
    q_pi = th.full((8, model.num_primitives), -4.0)  # mean |Q| = 4
    stored = data.actions[:, : model.num_primitives].argmax(1)
    expected = -log_pi_k[th.arange(8), stored] + (
        (th.tanh(mean[th.arange(8), stored]) - data.actions[:, model.num_primitives :]) ** 2
    ).sum(1)
    q_stored = th.zeros(2, 8)
    q_policy = th.tensor([-1.0] * 4 + [1.0] * 4)  # the filter keeps the first four rows
    allowed = model.actor.allowed_mask
    with th.no_grad():
        loss, cloned = cloning_loss(log_pi_k, mean, data.actions, q_stored, q_policy, allowed, q_pi, 0.5)
    assert float(cloned) == 0.5
    assert float(loss) == pytest.approx(0.5 * 4.0 * float(expected[:4].sum()) / 8, rel=1e-5)
    with th.no_grad():
        loss, cloned = cloning_loss(log_pi_k, mean, data.actions, q_stored, q_policy + 5, allowed, q_pi, 0.5)
    assert float(loss) == 0.0 and float(cloned) == 0.0


def test_cloning_moves_the_policy_to_the_prior_actions(make_env) -> None:
    """Trained with a large weight, the policy takes the prior rows' primitives and parameters."""

    def fit_to_prior(model: HybridSAC) -> tuple[float, float]:
        model.learn(60, reset_num_timesteps=False)  # ~60 gradient steps on half-prior batches
        data = model.replay_buffer._get_samples(np.arange(20))
        with th.no_grad():
            features = model.policy.extract_features(data.observations, model.policy.features_extractor)
            log_pi_k, mean, _ = model.actor.heads(features)
        stored = data.actions[:, : model.num_primitives].argmax(1)
        rows = th.arange(20)
        error = (th.tanh(mean[rows, stored]) - data.actions[:, model.num_primitives :]).square().sum(1)
        return float(log_pi_k[rows, stored].exp().mean()), float(error.mean())

    without = fit_to_prior(prior_data_model(make_env))
    cloned = prior_data_model(make_env, bc_weight=10.0)
    with_cloning = fit_to_prior(cloned)
    # The stored primitive is more likely (the discrete temperature, which holds the choice's
    # entropy near 0.97 ln K this early, keeps it from certainty).
    assert with_cloning[0] > 1.5 * without[0]
    assert with_cloning[1] < 0.5 * without[1]  # the parameters are closer to the stored ones
    logged = cloned.logger.name_to_value
    assert logged["train/bc_loss"] > 0 and 0 < logged["train/bc_cloned"] <= 1


class _TruncatedEpisodes(gymnasium.Wrapper):
    """The fake env's one-call episodes ended by a time limit instead of a termination."""

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, reward, False, terminated or truncated, info


@pytest.fixture
def timed_fake_env(fake_env_class) -> Callable[[], gymnasium.Env]:
    """Fake envs that declare the time in their state and whose episodes end at a time limit."""
    return lambda: _TruncatedEpisodes(FlattenHybridAction(fake_env_class(time_feature=True)))


@pytest.mark.parametrize("bootstrap", [True, False])
def test_bootstrap_time_limits_decides_whether_the_target_goes_on_past_a_time_limit(
    timed_fake_env, bootstrap: bool
) -> None:
    model = warmed_up(timed_fake_env, bootstrap_time_limits=bootstrap)
    assert model.replay_buffer.handle_timeout_termination is bootstrap
    batch = model.replay_buffer.sample(SMALL["batch_size"])
    # Every stored episode ended at its time limit: SB3 bootstraps there (done 0) unless told not to.
    assert th.all(batch.dones == (0.0 if bootstrap else 1.0))
    # The target's bootstrapped term: raising the target critic's values changes the first critic
    # loss only where the target goes on past the time limit.
    critic_losses = []
    for shift in (0.0, 50.0):
        model = warmed_up(timed_fake_env, bootstrap_time_limits=bootstrap)
        with th.no_grad():
            for parameter in model.critic_target.parameters():
                if parameter.ndim == 1 and parameter.shape[0] == 1:  # the Q-networks' output biases
                    parameter.add_(shift)
        model.train(gradient_steps=1, batch_size=SMALL["batch_size"])
        critic_losses.append(model.logger.name_to_value["train/critic_loss"])
    if bootstrap:
        assert critic_losses[0] != pytest.approx(critic_losses[1], rel=1e-3)
    else:
        assert critic_losses[0] == pytest.approx(critic_losses[1], rel=1e-6)


def test_bootstrap_time_limits_false_needs_the_time_in_the_state(make_env, timed_fake_env) -> None:
    with pytest.raises(ValueError, match="time_feature=True"):
        make_model("maple", make_env(), **{**SMALL, "bootstrap_time_limits": False})
    with pytest.raises(ValueError, match="contradict"):
        make_model(
            "maple",
            timed_fake_env(),
            **{**SMALL, "bootstrap_time_limits": False},
            replay_buffer_kwargs={"handle_timeout_termination": True},
        )
