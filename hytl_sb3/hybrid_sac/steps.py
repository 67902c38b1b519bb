"""How :class:`hytl_sb3.HybridSAC` counts its steps: the low-level steps of each primitive call,
the gradient steps they buy (MAPLE's update ratio), and the step a stopping callback would lose.

The counts live on the model (``num_low_level_steps``, ``_low_level_steps_to_train``), where
its checkpoints read them; the rules are here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

if TYPE_CHECKING:
    from hytl_sb3.hybrid_sac.hybrid_sac import HybridSAC


def reported_low_level_steps(info: dict[str, Any]) -> int:
    """The low-level steps one primitive call took, as the env reports them in ``info``."""
    if "low_level_steps" not in info:
        raise ValueError(
            "low_level_steps_per_gradient_step counts info['low_level_steps'], which this env's step "
            "does not report; pass low_level_steps_per_gradient_step=None for SB3's gradient_steps per call"
        )
    return int(info["low_level_steps"])


def count_low_level_steps(model: HybridSAC, infos: list[dict[str, Any]]) -> None:
    """Count one step's low-level steps, and those that buy gradient steps once learning started.

    Without an update ratio an env that does not report them counts one per call; with one, it
    is refused rather than miscounted.
    """
    if model.low_level_steps_per_gradient_step is None:
        model.num_low_level_steps += sum(int(info.get("low_level_steps", 1)) for info in infos)
        return
    steps = sum(map(reported_low_level_steps, infos))
    model.num_low_level_steps += steps
    if model.num_timesteps > model.learning_starts:
        model._low_level_steps_to_train += steps


def gradient_steps_to_take(model: HybridSAC, gradient_steps: int) -> int:
    """The gradient steps of one :meth:`~hytl_sb3.HybridSAC.train` call: SB3's ``gradient_steps``,
    or as many as the low-level steps collected allow (the remainder carried over)."""
    per_step = model.low_level_steps_per_gradient_step
    if per_step is None:
        return gradient_steps
    gradient_steps = int(model._low_level_steps_to_train // per_step)
    model._low_level_steps_to_train -= gradient_steps * per_step
    return gradient_steps


class StoreStepOnStop(CallbackList):
    """The callback of :meth:`HybridSAC.learn`, which stores the step at which it stops training.

    SB3's off-policy loop calls ``on_step`` before it stores the step's transition, and drops the
    transition when a callback returns ``False``: without this, every stop (a budget, Ctrl-C)
    would lose one transition per env that the step counts already hold.

    :param model: the model learning
    :param callback: SB3's callback of :meth:`HybridSAC.learn`, initialised
    """

    def __init__(self, model: HybridSAC, callback: BaseCallback) -> None:
        super().__init__([callback])
        self.init_callback(model)

    def _init_callback(self) -> None:
        pass  # SB3 initialised the callback this one wraps

    def _on_step(self) -> bool:
        if super()._on_step():
            return True
        model, step = self.model, self.locals  # collect_rollouts' variables at its on_step
        model._update_info_buffer(step["infos"], step["dones"])
        model._store_transition(
            model.replay_buffer,
            step["buffer_actions"],
            step["new_obs"],
            step["rewards"],
            step["dones"],
            step["infos"],
        )
        return False
