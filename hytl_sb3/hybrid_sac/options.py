"""The values :class:`hytl_sb3.HybridSAC`'s options take, and the check its constructor makes.

What each option means is documented once, in HybridSAC's class docstring; what each learner
variant changes in the gradient step is :mod:`hytl_sb3.hybrid_sac.update`'s table.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, get_args

import numpy as np

from hytl_sb3.hybrid_sac.env_facts import env_facts
from hytl_sb3.hybrid_sac.waypoint_rollout import check_guidance

if TYPE_CHECKING:
    from hytl_sb3.hybrid_sac.hybrid_sac import HybridSAC

#: Values of ``parameter_loss_weighting`` and ``target_expectation`` (MAPLE's first).
ParameterLossWeighting = Literal["policy", "uniform"]
TargetExpectation = Literal["sample", "exact"]
PARAMETER_LOSS_WEIGHTINGS: tuple[str, ...] = get_args(ParameterLossWeighting)
TARGET_EXPECTATIONS: tuple[str, ...] = get_args(TargetExpectation)


def check_options(model: HybridSAC) -> None:
    """Raise a ``ValueError`` for the first of the model's options that is out of its range."""
    ent_coef, prior_batch_fraction, bc_weight = model.ent_coef, model.prior_batch_fraction, model.bc_weight
    low_level_steps_per_gradient_step = model.low_level_steps_per_gradient_step
    if not (isinstance(ent_coef, str) and ent_coef.startswith("auto")):
        raise ValueError("HybridSAC learns both temperatures: ent_coef must be 'auto' or 'auto_<init>'")
    check_guidance(model.waypoint_guidance, model.waypoint_shaping_weight)
    if not model.waypoint_in_parameters and not model.use_waypoints:
        raise ValueError(
            "waypoint_in_parameters=False keeps the waypoint out of the parameter policy: it needs "
            "use_waypoints=True (a preset that plans waypoints: hytl, maple-way)"
        )
    if not model.bootstrap_time_limits and model.env is not None:
        time_feature = env_facts(model.env).time_feature
        if time_feature is False:
            raise ValueError(
                "bootstrap_time_limits=False ends the critic's target at the time limit (the cpu "
                "profile's on Stack): the env must put the time left in its state (make it with "
                "time_feature=True, or pass its id to make_model, which does; or keep "
                "bootstrap_time_limits=True)"
            )
    if not 0.0 <= prior_batch_fraction < 1.0:
        raise ValueError(f"prior_batch_fraction must be in [0, 1), got {prior_batch_fraction}")
    if not (np.isfinite(bc_weight) and bc_weight >= 0.0):
        raise ValueError(f"bc_weight must be 0 or more, got {bc_weight}")
    if bc_weight > 0 and prior_batch_fraction == 0:
        raise ValueError(
            f"bc_weight={bc_weight} clones the prior rows of each batch: it needs prior_batch_fraction > 0 "
            "(hytl-train --demos N --prior-batch-fraction 0.5)"
        )
    if low_level_steps_per_gradient_step is not None and not low_level_steps_per_gradient_step > 0:
        raise ValueError(
            f"low_level_steps_per_gradient_step must be positive, got {low_level_steps_per_gradient_step}"
        )
    for name, value, choices in (
        ("parameter_loss_weighting", model.parameter_loss_weighting, PARAMETER_LOSS_WEIGHTINGS),
        ("target_expectation", model.target_expectation, TARGET_EXPECTATIONS),
    ):
        if value not in choices:
            raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    for name in ("ent_coef_learning_rate", "max_grad_norm", "learning_rate_after_switch"):
        positive = getattr(model, name)
        if positive is not None and not positive > 0:
            raise ValueError(f"{name} must be positive or None, got {positive}")
