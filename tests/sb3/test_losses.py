"""HybridSAC's losses on batches of two or three rows, against numbers worked out by hand (in
the comments), and the variant of the update each learner option chooses."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
import torch as th

from hytl_sb3.hybrid_sac import losses, update

LN_QUARTER, LN_THREE_QUARTERS, LN_HALF = math.log(0.25), math.log(0.75), math.log(0.5)


def tensor(values, grad: bool = False) -> th.Tensor:
    return th.tensor(values, dtype=th.float32, requires_grad=grad)


def test_sampled_next_value_is_the_soft_value_of_the_sampled_action() -> None:
    value = losses.sampled_next_value(
        next_q=tensor([1.0, 2.0]),
        next_log_pi_k=tensor([-0.5, -1.0]),
        next_log_pi_p=tensor([0.25, -0.5]),
        alpha_k=tensor(0.5),
        alpha_p=tensor(2.0),
    )
    # 1 − 0.5·(−0.5) − 2·0.25 = 0.75;  2 − 0.5·(−1) − 2·(−0.5) = 3.5
    assert value.tolist() == [0.75, 3.5]
    # α_k = 0 (no discrete backup): 1 − 0.5 = 0.5;  2 + 1 = 3
    no_backup = losses.sampled_next_value(
        tensor([1.0, 2.0]), tensor([-0.5, -1.0]), tensor([0.25, -0.5]), tensor(0.0), tensor(2.0)
    )
    assert no_backup.tolist() == [0.5, 3.0]


def test_exact_next_value_weighs_every_allowed_primitive_by_its_probability() -> None:
    # Three primitives, the third forbidden (log π_k = 0 there, Q = 100: neither may count).
    value = losses.exact_next_value(
        next_q=tensor([[1.0, 2.0, 100.0], [0.0, -2.0, 100.0]]),
        next_log_pi_k=tensor([[LN_QUARTER, LN_THREE_QUARTERS, 0.0], [LN_HALF, LN_HALF, 0.0]]),
        next_log_pi_p=tensor([[0.5, -0.5, 7.0], [0.0, 1.0, 7.0]]),
        alpha_k=tensor(1.0),
        alpha_p=tensor(0.5),
        allowed_mask=th.tensor([True, True, False]),
    )
    # Row 0: Σ π (Q − 0.5 log π_p) = 0.25·(1 − 0.25) + 0.75·(2 + 0.25) = 1.875, plus α_k times the
    # entropy −(0.25 ln 0.25 + 0.75 ln 0.75) = 0.562335: 2.437335.
    # Row 1: 0.5·0 + 0.5·(−2 − 0.5) = −1.25, plus ln 2 = 0.693147: −0.556853.
    assert value.tolist() == pytest.approx([2.437335, -0.556853], abs=1e-6)


def test_critic_target_bootstraps_only_where_the_episode_goes_on() -> None:
    rewards, dones, next_value = tensor([1.0, -1.0]), tensor([0.0, 1.0]), tensor([2.0, 4.0])
    # 1 + 0.5·2 = 2;  −1 + 0 (terminated)
    assert losses.critic_target(rewards, dones, 0.5, next_value).tolist() == [2.0, -1.0]
    # n-step discounts γ^m per row: 1 + 0.25·2 = 1.5
    assert losses.critic_target(rewards, dones, tensor([0.25, 0.5]), next_value).tolist() == [1.5, -1.0]


def test_critic_loss_is_half_the_summed_mean_squared_errors() -> None:
    current_q = tensor([[1.0, 2.0], [0.0, 4.0]])  # two critics, two rows
    # critic 1: (0² + 1²)/2 = 0.5;  critic 2: (1² + 1²)/2 = 1;  ½ (0.5 + 1) = 0.75
    assert float(losses.critic_loss(current_q, tensor([1.0, 3.0]))) == 0.75


# One batch of two rows and two primitives for the actor and temperature losses.
PI_K = [[0.5, 0.5], [0.25, 0.75]]
LOG_PI_K = [[-1.0, -1.0], [-2.0, -0.5]]
LOG_PI_P = [[0.5, -1.0], [1.0, 0.0]]
Q_PI = [[1.0, 3.0], [2.0, -2.0]]
ALPHA_K, ALPHA_P = tensor(0.5), tensor(2.0)


def actor_inputs() -> tuple[th.Tensor, ...]:
    return tensor(PI_K, grad=True), tensor(LOG_PI_K, grad=True), tensor(LOG_PI_P, grad=True), tensor(Q_PI)


def test_actor_loss_weighs_each_primitive_by_the_policy() -> None:
    pi_k, log_pi_k, log_pi_p, q_pi = actor_inputs()
    loss = losses.actor_loss(pi_k, log_pi_k, log_pi_p, q_pi, ALPHA_K, ALPHA_P)
    # α_k log π_k + α_p log π_p − Q:  row 0 [−0.5 + 1 − 1, −0.5 − 2 − 3] = [−0.5, −5.5],
    # row 1 [−1 + 2 − 2, −0.25 + 0 + 2] = [−1, 1.75].  Σ_k π_k ·: −3 and 1.0625; mean −0.96875.
    assert loss.item() == -0.96875
    loss.backward()
    assert pi_k.grad.tolist() == [[-0.25, -2.75], [-0.5, 0.875]]  # (that term) / 2 rows
    assert log_pi_p.grad.tolist() == [[0.5, 0.5], [0.25, 0.75]]  # π_k · α_p / 2
    assert log_pi_k.grad.tolist() == [[0.125, 0.125], [0.0625, 0.1875]]  # π_k · α_k / 2


def test_uniform_parameter_actor_loss_trains_every_primitive_s_parameters_alike() -> None:
    pi_k, log_pi_k, log_pi_p, q_pi = actor_inputs()
    weights = tensor([0.5, 0.5])
    loss = losses.uniform_parameter_actor_loss(pi_k, log_pi_k, log_pi_p, q_pi, ALPHA_K, ALPHA_P, weights)
    # The choice term has the policy-weighted value, −0.96875; the parameters' term
    # α_p log π_p − Q = row 0 [0, −5], row 1 [0, 2], uniformly weighted: −2.5 and 1, mean −0.75.
    assert loss.item() == -0.96875 - 0.75
    loss.backward()
    # The primitive choice follows the same soft values as under the policy weighting ...
    assert pi_k.grad.tolist() == [[-0.25, -2.75], [-0.5, 0.875]]
    assert log_pi_k.grad.tolist() == [[0.125, 0.125], [0.0625, 0.1875]]
    # ... but every primitive's parameters get u · α_p / 2 = 0.5, the unlikely ones too.
    assert log_pi_p.grad.tolist() == [[0.5, 0.5], [0.5, 0.5]]


def test_temperature_losses_raise_alpha_only_below_the_target_entropy() -> None:
    log_alpha = tensor([0.5], grad=True)
    loss, neg_entropy = losses.temperature_loss(log_alpha, tensor(LOG_PI_K), tensor(PI_K), 0.75)
    # Σ_k π_k log π_k: −1 and −0.5·0.25·... = 0.25·(−2) + 0.75·(−0.5) = −0.875;
    # −mean(0.5 · ([−1, −0.875] + 0.75)) = −mean([−0.125, −0.0625]) = 0.09375
    assert neg_entropy.tolist() == [-1.0, -0.875] and not neg_entropy.requires_grad
    assert loss.item() == 0.09375
    loss.backward()
    # d/d log α = −mean(entropy target gap) = 0.1875 > 0: the entropies (1, 0.875) are above
    # the target 0.75, so gradient descent lowers α.
    assert log_alpha.grad.tolist() == [0.1875]
    # Continuous: the parameters' weights (here uniform over both primitives) instead of π_k.
    loss, neg_entropy = losses.temperature_loss(tensor([0.5]), tensor(LOG_PI_P), tensor([0.5, 0.5]), -2.0)
    # [0.5·0.5 − 0.5·1, 0.5·1 + 0] = [−0.25, 0.5];  −mean(0.5 · [−2.25, −1.5]) = 0.9375
    assert neg_entropy.tolist() == [-0.25, 0.5] and loss.item() == 0.9375


def test_cloning_loss_clones_the_rows_the_q_filter_keeps() -> None:
    # Three rows, three primitives (the third forbidden), one parameter.
    actions = tensor([[1.0, -1.0, -1.0, 0.5], [-1.0, 1.0, -1.0, -0.5], [-1.0, -1.0, 1.0, 0.0]])
    mean = th.zeros(3, 3, 1)
    mean[1, 1, 0] = math.atanh(0.5)  # tanh μ = 0.5
    log_pi_k = tensor([[-0.5, -1.0, 0.0], [-2.0, -0.25, 0.0], [-1.0, -1.0, 0.0]], grad=True)
    loss, cloned = losses.cloning_loss(
        log_pi_k,
        mean,
        actions,
        q_stored=tensor([[1.0, 0.0, 5.0], [2.0, 3.0, 5.0]]),  # min over the critics: 1, 0, 5
        q_policy=tensor([0.5, 0.0, 0.0]),  # kept: 1 ≥ 0.5, 0 ≥ 0 (a tie); row 2 is forbidden
        allowed_mask=th.tensor([True, True, False]),
        q_pi=tensor([[-2.0, 4.0], [6.0, 0.0]]),  # mean |Q| = 3
        weight=0.5,
    )
    # Row 0: −(−0.5) + (0 − 0.5)² = 0.75;  row 1: −(−0.25) + (0.5 + 0.5)² = 1.25;  row 2: not kept.
    # 0.5 · 3 · (0.75 + 1.25 + 0) / 3 = 1
    assert loss.item() == pytest.approx(1.0, abs=1e-6)
    assert cloned.item() == pytest.approx(2 / 3)
    loss.backward()
    # −0.5 · 3 / 3 at each kept row's stored primitive, nothing elsewhere.
    expected = tensor([[-0.5, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, 0.0]])
    th.testing.assert_close(log_pi_k.grad, expected)


def test_planner_loss_is_reinforce_with_the_advantages() -> None:
    log_probs = tensor([-1.0, -2.0, 0.5], grad=True)
    loss = losses.planner_loss(log_probs, tensor([2.0, -1.0, 4.0]))
    # −mean([−2, 2, 2]) = −2/3
    assert loss.item() == pytest.approx(-2 / 3)
    loss.backward()
    # −A / 3: a plan with a positive advantage is made more likely.
    assert log_probs.grad.tolist() == pytest.approx([-2 / 3, 1 / 3, -4 / 3])


MAPLE_OPTIONS = {
    "prior_batch_fraction": 0.0,
    "discrete_entropy_backup": True,
    "target_expectation": "sample",
    "parameter_loss_weighting": "policy",
    "bc_weight": 0.0,
    "max_grad_norm": None,
}


def test_each_learner_option_chooses_one_part_of_the_update() -> None:
    maple = update.choose_update(SimpleNamespace(**MAPLE_OPTIONS))
    assert maple == update.Update(
        sample=update.uniform_batch,
        discrete_backup=update._unchanged,
        next_value=update.sampled_next_value,
        actor_loss=update.policy_weighted_actor_loss,
        cloning=update._no_cloning,
        clip_gradients=update._no_clipping,
    )
    others = {
        "prior_batch_fraction": (0.5, "sample", update.prior_batch),
        "discrete_entropy_backup": (False, "discrete_backup", th.zeros_like),
        "target_expectation": ("exact", "next_value", update.exact_next_value),
        "parameter_loss_weighting": ("uniform", "actor_loss", update.uniform_weighted_actor_loss),
        "bc_weight": (1.0, "cloning", update.clone_prior_rows),
        "max_grad_norm": (1.0, "clip_gradients", update.clip_gradients),
    }
    for option, (value, part, chosen) in others.items():
        variant = update.choose_update(SimpleNamespace(**{**MAPLE_OPTIONS, option: value}))
        assert getattr(variant, part) is chosen
        # every other part stays MAPLE's
        assert [p for p in update.Update._fields if getattr(variant, p) is not getattr(maple, p)] == [part]
