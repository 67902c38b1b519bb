"""MAPLE's entropy schedule of :class:`hytl_sb3.HybridSAC`, and the learning rates that follow it.

The target entropies start at ``(H̄_k, H̄_p) = (0.97 ln K, 0)`` and switch, after
``entropy_switch_steps`` gradient steps (MAPLE: 200 epochs of 1000), to ``(0.5 ln K, −P)``
(``K`` the primitives the policy may choose, ``P`` the parameters); the options that change
these numbers are HybridSAC's ``discrete_entropy_scales`` and ``continuous_entropy_targets``.
Once the targets switch, the networks may take another learning rate
(``learning_rate_after_switch``); the temperatures have their own (``ent_coef_learning_rate``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hytl_sb3.hybrid_sac.hybrid_sac import HybridSAC


def target_entropies(model: HybridSAC) -> tuple[float, float]:
    """The model's current ``(H̄_k, H̄_p)``."""
    phase = 0 if model._n_updates < model.entropy_switch_steps else 1
    discrete = model.discrete_entropy_scales[phase] * float(np.log(model.n_allowed_primitives))
    continuous = model.continuous_entropy_targets or (0.0, -float(model.policy.parameter_dim))
    return discrete, float(continuous[phase])


def temperature_learning_rate(model: HybridSAC) -> float:
    """``ent_coef_learning_rate``, or the networks' rate where it is ``None``."""
    if model.ent_coef_learning_rate is not None:
        return float(model.ent_coef_learning_rate)
    return float(model.lr_schedule(model._current_progress_remaining))


def set_learning_rates(model: HybridSAC) -> None:
    """SB3's schedule (or the after-switch rate) for the networks, their own for the temperatures;
    the networks' is logged as ``train/learning_rate``."""
    network_lr = model.lr_schedule(model._current_progress_remaining)
    if model.learning_rate_after_switch is not None and model._n_updates >= model.entropy_switch_steps:
        network_lr = model.learning_rate_after_switch
    model.logger.record("train/learning_rate", network_lr)
    for optimizer, lr in (
        (model.policy.optimizer, network_lr),
        (model.ent_coef_optimizer, temperature_learning_rate(model)),
    ):
        for group in optimizer.param_groups:
            group["lr"] = lr
