"""HybridSAC's losses, each a pure function of tensors with its equation (HyTL's "update
equation", MAPLE's hybrid SAC; ``docs/`` has the measurements behind the variants).

Notation: a batch of ``B`` states, ``K`` primitives. ``π_k`` is the primitive choice, ``π_p``
the parameter policy, ``x_k`` primitive ``k``'s reparametrised parameters, ``α_k`` and ``α_p``
the two temperatures, ``Q`` the minimum over the critics (clipped double Q) unless a tensor
holds one value per critic. Forbidden primitives have ``log π_k = 0`` and ``π_k = 0`` (the
callers mask ``π_k``), so they weigh nothing in an expectation over ``k``.

Which variant of a loss a model uses is chosen once, from its options, by
:func:`hytl_sb3.hybrid_sac.update.choose_update`; the networks are evaluated there and in
:meth:`hytl_sb3.HybridSAC.train`, never here.
"""

from __future__ import annotations

import torch as th
from torch import Tensor
from torch.nn import functional as F


def soft_q_value(q: Tensor, log_pi_k: Tensor, log_pi_p: Tensor, alpha_k: Tensor, alpha_p: Tensor) -> Tensor:
    """``Q(s, k, x) − α_k log π_k(k|s) − α_p log π_p(x|s, k)``, elementwise."""
    return q - alpha_k * log_pi_k - alpha_p * log_pi_p


def sampled_next_value(
    next_q: Tensor,
    next_log_pi_k: Tensor,
    next_log_pi_p: Tensor,
    alpha_k: Tensor,
    alpha_p: Tensor,
) -> Tensor:
    """The next state's soft value from one sampled next action ``h' = (k', x')`` (MAPLE)::

        V(s') = Q'(s', k', x') − α_k log π_k(k'|s') − α_p log π_p(x'|s', k')

    :param next_q: ``(B,)`` target-critic value of the sampled next action
    :param next_log_pi_k: ``(B,)`` ``log π_k(k'|s')``
    :param next_log_pi_p: ``(B,)`` ``log π_p(x'|s', k')``
    :param alpha_k: the discrete temperature (0 keeps the discrete entropy out of the target)
    :param alpha_p: the continuous temperature
    :return: ``(B,)`` soft values
    """
    return soft_q_value(next_q, next_log_pi_k, next_log_pi_p, alpha_k, alpha_p)


def exact_next_value(
    next_q: Tensor,
    next_log_pi_k: Tensor,
    next_log_pi_p: Tensor,
    alpha_k: Tensor,
    alpha_p: Tensor,
    allowed_mask: Tensor,
) -> Tensor:
    """The next state's soft value as the exact expectation over the next primitive::

        V(s') = Σ_k' π_k(k'|s') [Q'(s', k', x_k') − α_k log π_k(k'|s') − α_p log π_p(x_k'|s', k')]

    each ``k'`` with its own sampled parameters ``x_k'``: no variance from the draw of ``k'``.

    :param next_q: ``(B, K)`` target-critic value of every primitive with its parameters
    :param next_log_pi_k: ``(B, K)`` ``log π_k(·|s')``
    :param next_log_pi_p: ``(B, K)`` ``log π_p(x_k'|s', k')``
    :param alpha_k: the discrete temperature (0 keeps the discrete entropy out of the target)
    :param alpha_p: the continuous temperature
    :param allowed_mask: ``(K,)`` the primitives the policy may choose
    :return: ``(B,)`` soft values
    """
    soft_q = soft_q_value(next_q, next_log_pi_k, next_log_pi_p, alpha_k, alpha_p)
    next_pi_k = next_log_pi_k.exp() * allowed_mask
    return (next_pi_k * soft_q).sum(1)


def critic_target(rewards: Tensor, dones: Tensor, discounts: Tensor | float, next_value: Tensor) -> Tensor:
    """The soft Bellman target ``y = R̃ + (1 − d) γ^m V(s')`` (``m`` = 1 but for n-step returns).

    :param rewards: ``(B,)`` rewards (summed and discounted over ``m`` calls for n-step returns)
    :param dones: ``(B,)`` 1 where the episode terminated (not truncated)
    :param discounts: ``γ^m``, one per row or one for all
    :param next_value: ``(B,)`` soft value of the next state (:func:`sampled_next_value`,
        :func:`exact_next_value`)
    """
    return rewards + (1 - dones) * discounts * next_value


def critic_loss(current_q: Tensor, target_q: Tensor) -> Tensor:
    """``J_Q = ½ Σ_i mean_B (Q_i(s, h, w) − y)²`` over the critics.

    :param current_q: ``(n_critics, B)`` each critic's value of the stored actions
    :param target_q: ``(B,)`` the target ``y`` (:func:`critic_target`), without gradient
    """
    return 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)


def actor_loss(
    pi_k: Tensor, log_pi_k: Tensor, log_pi_p: Tensor, q_pi: Tensor, alpha_k: Tensor, alpha_p: Tensor
) -> Tensor:
    """``J_k + J_p`` with the parameters weighted by the policy (MAPLE), exact over ``k``::

        mean_B Σ_k π_k(k|s) [α_k log π_k(k|s) + α_p log π_p(x_k|s, k) − Q(s, k, x_k)]

    A primitive the policy stopped choosing (``π_k ≈ 0``) stops learning where to aim.

    :param pi_k: ``(B, K)`` ``π_k(·|s)`` (0 at forbidden primitives)
    :param log_pi_k: ``(B, K)`` ``log π_k(·|s)``
    :param log_pi_p: ``(B, K)`` ``log π_p(x_k|s, k)``
    :param q_pi: ``(B, K)`` ``Q(s, k, x_k)``, the critic frozen
    :param alpha_k: the discrete temperature
    :param alpha_p: the continuous temperature
    """
    return (pi_k * (alpha_k * log_pi_k + alpha_p * log_pi_p - q_pi)).sum(1).mean()


def uniform_parameter_actor_loss(
    pi_k: Tensor,
    log_pi_k: Tensor,
    log_pi_p: Tensor,
    q_pi: Tensor,
    alpha_k: Tensor,
    alpha_p: Tensor,
    parameter_weights: Tensor,
) -> Tensor:
    """``J_k + J_p`` with every allowed primitive's parameters trained with the same weight::

        mean_B Σ_k π_k(k|s) [α_k log π_k(k|s) + ⌊α_p log π_p(x_k|s, k) − Q(s, k, x_k)⌋]
        + mean_B Σ_k u_k [α_p log π_p(x_k|s, k) − Q(s, k, x_k)]

    with ``⌊·⌋`` no gradient and ``u`` uniform over the allowed primitives: the primitive choice
    still follows each primitive's soft value, and a primitive it stopped choosing keeps learning.

    :param parameter_weights: ``(K,)`` the weights ``u`` (``1/K_allowed`` at allowed primitives)

    Other arguments as :func:`actor_loss`'s.
    """
    parameter_value = alpha_p * log_pi_p - q_pi
    choice = (pi_k * (alpha_k * log_pi_k + parameter_value.detach())).sum(1).mean()
    return choice + (parameter_weights * parameter_value).sum(1).mean()


def temperature_loss(
    log_alpha: Tensor, log_probs: Tensor, weights: Tensor, target_entropy: float
) -> tuple[Tensor, Tensor]:
    """A temperature's loss, its entropy taken exactly over ``k`` (MAPLE)::

        J(α_k) = −mean_B log α_k (Σ_k π_k(k|s) log π_k(k|s) + H̄_k)
        J(α_p) = −mean_B log α_p (Σ_k v_k log π_p(x_k|s, k) + H̄_p)

    ``v`` the weights the actor loss gives each primitive's parameters (``π_k``, or uniform).
    Minimising it raises ``α`` while the entropy is below its target ``H̄``.

    :param log_alpha: ``(1,)`` ``log α``, with gradient
    :param log_probs: ``(B, K)`` ``log π_k`` or ``log π_p(x_k|s, k)``
    :param weights: ``(B, K)`` or ``(K,)``: ``π_k``, or the parameters' weights
    :param target_entropy: ``H̄``
    :return: the loss, and the ``(B,)`` negative entropies ``Σ_k v_k log π`` (no gradient)
    """
    with th.no_grad():
        neg_entropy = (weights * log_probs).sum(1)
    return -(log_alpha * (neg_entropy + target_entropy)).mean(), neg_entropy


def cloning_loss(
    log_pi_k: Tensor,
    mean: Tensor,
    actions: Tensor,
    q_stored: Tensor,
    q_policy: Tensor,
    allowed_mask: Tensor,
    q_pi: Tensor,
    weight: float,
) -> tuple[Tensor, Tensor]:
    """Behaviour cloning of prior rows with a Q filter (Nair et al. 2018), scaled as TD3+BC::

        J_bc = w · mean|Q| · mean_N 1[Q(s, k, x) ≥ V_π(s)] (−log π_k(k|s) + ‖tanh μ_k(s) − x‖²)

    for each row's stored primitive ``k`` and parameters ``x``, ``V_π(s) = Σ_k π_k Q(s, k, x_k)``
    the policy's own choice; a stored primitive the policy may not choose is not cloned.

    :param log_pi_k: ``(N, K)`` ``log π_k`` at the rows
    :param mean: ``(N, K, P)`` the parameter policy's mean ``μ`` (before the squashing)
    :param actions: ``(N, K + P)`` the stored flattened actions (primitive scores, parameters)
    :param q_stored: ``(n_critics, N)`` each critic's value of the stored actions
    :param q_policy: ``(N,)`` ``V_π(s)``
    :param allowed_mask: ``(K,)`` the primitives the policy may choose
    :param q_pi: ``Q`` of the batch's primitives (any shape), whose ``mean|Q|`` is the scale
    :param weight: ``w``
    :return: the loss, and the share of the rows it cloned
    """
    num_primitives = log_pi_k.shape[1]
    primitive = actions[:, :num_primitives].argmax(dim=1)
    rows = th.arange(actions.shape[0], device=actions.device)
    with th.no_grad():
        keep = (q_stored.min(dim=0).values >= q_policy) & allowed_mask[primitive]
        keep = keep.to(log_pi_k.dtype)
        scale = q_pi.abs().mean()
    squared_error = (th.tanh(mean[rows, primitive]) - actions[:, num_primitives:]).square().sum(1)
    per_row = -log_pi_k[rows, primitive] + squared_error
    return weight * scale * (keep * per_row).mean(), keep.mean()


def planner_loss(log_probs: Tensor, advantages: Tensor) -> Tensor:
    """The waypoint planner's REINFORCE loss over ``E`` finished episodes::

        J_w = −mean_E log π_w(w_1..w_n | s_0) · (R̃ − b)

    :param log_probs: ``(E,)`` log-probability of each episode's sampled waypoints
    :param advantages: ``(E,)`` ``R̃ − b``: each episode's return (the task's reward, no
        guidance) less the baseline ``b``, the mean return of earlier episodes
    """
    return -(log_probs * advantages).mean()
