"""The variants of HybridSAC's gradient step, one per value of each learner option.

Each learner option of :class:`hytl_sb3.HybridSAC` swaps one part of the step for another:

=============================  ==========================================================
option                         part of the step
=============================  ==========================================================
``prior_batch_fraction``       how a batch is drawn (uniformly, or a share of prior rows)
``target_expectation``         the next state's soft value (one sampled ``k'``, or exact)
``discrete_entropy_backup``    whether ``α_k`` enters that value
``parameter_loss_weighting``   the actor loss (parameters weighted by ``π_k``, or uniformly)
``bc_weight``                  behaviour cloning of the prior rows added to the actor loss
``max_grad_norm``              the networks' gradient clipped before the step
=============================  ==========================================================

:func:`choose_update` reads the options once and returns the chosen parts as an
:class:`Update`, which :meth:`hytl_sb3.HybridSAC.train` composes without asking the options
again. The losses themselves are :mod:`hytl_sb3.hybrid_sac.losses`'; the parts here evaluate
the networks they need.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import torch as th
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from torch import Tensor

from hytl_sb3.hybrid_sac import losses
from hytl_sb3.hybrid_sac.buffers import prior_batch_rows, sample_with_prior
from hytl_sb3.hybrid_sac.policies import HybridSACPolicy

if TYPE_CHECKING:
    from hytl_sb3.hybrid_sac.hybrid_sac import HybridSAC

#: ``(pi_k, log_pi_k, log_pi_p, q_pi, alpha_k, alpha_p, allowed_mask=...)`` to the actor loss
#: and the weights it gives each primitive's parameters (the continuous temperature uses them too).
ActorLoss = Callable[..., tuple[Tensor, Tensor]]


class Update(NamedTuple):
    """The parts of the gradient step that the learner options choose (see the module doc)."""

    #: ``(model, batch_size)`` to a batch of the model's replay buffer.
    sample: Callable[[HybridSAC, int], DictReplayBufferSamples]
    #: ``α_k`` to the discrete temperature of the critic target (``α_k`` or 0).
    discrete_backup: Callable[[Tensor], Tensor]
    #: ``(policy, next_features, alpha_k, alpha_p)`` to the ``(B,)`` soft values ``V(s')``.
    next_value: Callable[[HybridSACPolicy, Tensor, Tensor, Tensor], Tensor]
    actor_loss: ActorLoss
    #: ``(model, actor_loss, data, features, log_pi_k, current_q, pi_k, q_pi, logs)`` to the
    #: actor loss with the cloning term added (or unchanged).
    cloning: Callable[..., Tensor]
    #: ``(model)``: clip the networks' gradient, or leave it.
    clip_gradients: Callable[[HybridSAC], Any]


def choose_update(model: HybridSAC) -> Update:
    """The parts of ``model``'s gradient step that its learner options select."""
    return Update(
        sample=prior_batch if model.prior_batch_fraction > 0 else uniform_batch,
        discrete_backup=_unchanged if model.discrete_entropy_backup else th.zeros_like,
        next_value=exact_next_value if model.target_expectation == "exact" else sampled_next_value,
        actor_loss=policy_weighted_actor_loss
        if model.parameter_loss_weighting == "policy"
        else uniform_weighted_actor_loss,
        cloning=clone_prior_rows if model.bc_weight > 0 else _no_cloning,
        clip_gradients=clip_gradients if model.max_grad_norm is not None else _no_clipping,
    )


def uniform_batch(model: HybridSAC, batch_size: int) -> DictReplayBufferSamples:
    """One uniform draw over the whole replay buffer (prior rows included), as SB3's."""
    return model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)  # type: ignore[union-attr, return-value]


def prior_batch(model: HybridSAC, batch_size: int) -> DictReplayBufferSamples:
    """A share ``prior_batch_fraction`` of the batch from the prior rows, first (RLPD)."""
    return sample_with_prior(  # type: ignore[return-value]
        model.replay_buffer, batch_size, model.prior_batch_fraction, model._vec_normalize_env
    )


def sampled_next_value(
    policy: HybridSACPolicy, next_features: Tensor, alpha_k: Tensor, alpha_p: Tensor
) -> Tensor:
    """:func:`~hytl_sb3.hybrid_sac.losses.sampled_next_value` at one next action drawn from the policy."""
    actor = policy.actor
    next_log_pi_k, next_parameters, next_log_pi_p = actor.sample_all(next_features)
    next_primitive = actor.sample_primitive(next_log_pi_k)
    rows = th.arange(next_features.shape[0], device=next_features.device)
    one_hot = th.eye(policy.num_primitives, device=next_features.device)[next_primitive]
    next_actions = th.cat([one_hot, next_parameters[rows, next_primitive]], dim=1)
    next_q = policy.critic_target(next_features, next_actions).min(dim=0).values
    return losses.sampled_next_value(
        next_q,
        next_log_pi_k[rows, next_primitive],
        next_log_pi_p[rows, next_primitive],
        alpha_k,
        alpha_p,
    )


def exact_next_value(
    policy: HybridSACPolicy, next_features: Tensor, alpha_k: Tensor, alpha_p: Tensor
) -> Tensor:
    """:func:`~hytl_sb3.hybrid_sac.losses.exact_next_value`, every next primitive with its parameters."""
    next_log_pi_k, next_parameters, next_log_pi_p = policy.actor.sample_all(next_features)
    target = policy.critic_target
    next_actions = policy.all_primitive_actions(next_parameters)
    next_q = target.from_features_part(target.features_part(next_features), next_actions)
    return losses.exact_next_value(
        next_q.min(dim=0).values, next_log_pi_k, next_log_pi_p, alpha_k, alpha_p, policy.actor.allowed_mask
    )


def policy_weighted_actor_loss(pi_k: Tensor, *terms: Tensor, allowed_mask: Tensor) -> tuple[Tensor, Tensor]:
    """MAPLE's :func:`~hytl_sb3.hybrid_sac.losses.actor_loss` of ``(pi_k, log_pi_k, log_pi_p,
    q_pi, alpha_k, alpha_p)``; the parameters' weights are ``π_k``."""
    return losses.actor_loss(pi_k, *terms), pi_k


def uniform_weighted_actor_loss(*terms: Tensor, allowed_mask: Tensor) -> tuple[Tensor, Tensor]:
    """:func:`~hytl_sb3.hybrid_sac.losses.uniform_parameter_actor_loss` of the same terms, the
    weights uniform over the allowed primitives."""
    weights = allowed_mask / allowed_mask.sum()
    return losses.uniform_parameter_actor_loss(*terms, weights), weights


def clone_prior_rows(
    model: HybridSAC,
    actor_loss: Tensor,
    data: DictReplayBufferSamples,
    features: Tensor,
    log_pi_k: Tensor,
    current_q: Tensor,
    pi_k: Tensor,
    q_pi: Tensor,
    logs: dict[str, list[Tensor]],
) -> Tensor:
    """The actor loss plus :func:`~hytl_sb3.hybrid_sac.losses.cloning_loss` of the batch's prior
    rows (they come first), logged as ``bc_loss`` and ``bc_cloned``."""
    n_prior = prior_batch_rows(model.replay_buffer, features.shape[0], model.prior_batch_fraction)  # type: ignore[arg-type]
    features, log_pi_k, q_stored = features[:n_prior], log_pi_k[:n_prior], current_q[:, :n_prior]
    q_policy = (pi_k * q_pi)[:n_prior].sum(1).detach()
    _, mean, _ = model.actor.heads(features)
    bc_loss, cloned = losses.cloning_loss(
        log_pi_k,
        mean,
        data.actions[:n_prior],
        q_stored,
        q_policy,
        model.actor.allowed_mask,
        q_pi,
        model.bc_weight,
    )
    logs["bc_loss"].append(bc_loss.detach())
    logs["bc_cloned"].append(cloned)
    return actor_loss + bc_loss


def clip_gradients(model: HybridSAC) -> None:
    """Clip the norm of the networks' gradient at ``max_grad_norm``."""
    th.nn.utils.clip_grad_norm_(model.policy.optimizer.param_groups[0]["params"], model.max_grad_norm)  # type: ignore[arg-type]


def _unchanged(alpha: Tensor) -> Tensor:
    return alpha


def _no_cloning(model: HybridSAC, actor_loss: Tensor, *_: Any) -> Tensor:
    return actor_loss


def _no_clipping(model: HybridSAC) -> None:
    pass
