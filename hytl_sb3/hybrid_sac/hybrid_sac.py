"""HybridSAC: MAPLE's hybrid soft actor-critic with HyTL's task representation and waypoint planner."""

from __future__ import annotations

import collections
from copy import deepcopy
from typing import Any, ClassVar, Literal, TypeVar, get_args

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from hytl_envs.env import EEF_POS
from hytl_sb3.hybrid_sac.buffers import (
    DictNStepReplayBuffer,
    keep_prior_rows,
    prior_batch_rows,
    prior_rows,
    sample_with_prior,
)
from hytl_sb3.hybrid_sac.env_facts import env_facts, task_discrete_entropy_scales
from hytl_sb3.hybrid_sac.policies import HybridActor, HybridCritic, HybridSACPolicy, MultiInputPolicy
from hytl_sb3.hybrid_sac.waypoint_inference import WaypointInference
from hytl_sb3.hybrid_sac.waypoint_rollout import (
    GuidanceMode,
    WaypointRollout,
    check_guidance,
)
from hytl_sb3.task_representation import WAYPOINT_DIM, WAYPOINT_KEY, WAYPOINT_PROGRESS_KEY

SelfHybridSAC = TypeVar("SelfHybridSAC", bound="HybridSAC")

#: Values of ``parameter_loss_weighting`` and ``target_expectation`` (MAPLE's first).
ParameterLossWeighting = Literal["policy", "uniform"]
TargetExpectation = Literal["sample", "exact"]
PARAMETER_LOSS_WEIGHTINGS: tuple[str, ...] = get_args(ParameterLossWeighting)
TARGET_EXPECTATIONS: tuple[str, ...] = get_args(TargetExpectation)


def _low_level_steps(info: dict[str, Any]) -> int:
    """The low-level steps one primitive call took, as the env reports them in ``info``."""
    if "low_level_steps" not in info:
        raise ValueError(
            "low_level_steps_per_gradient_step counts info['low_level_steps'], which this env's step "
            "does not report; pass low_level_steps_per_gradient_step=None for SB3's gradient_steps per call"
        )
    return int(info["low_level_steps"])


class _StoreStepOnStop(CallbackList):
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


class HybridSAC(SAC):
    """Hybrid soft actor-critic over a flattened parameterised action space (MAPLE, HyTL).

    The policy picks a primitive ``k ~ π_k(·|s, φ_θ, w)`` (categorical) and its parameters
    ``x ~ π_p(·|s, φ_θ, w, k)`` (squashed Gaussian); see :mod:`hytl_sb3.hybrid_sac.policies`.
    Losses (HyTL's "update equation", MAPLE's hybrid SAC):

    * critic: ``(Q(s, h, w) − (r + γ (Q'(s', h', w') − α_k log π_k(k'|s') − α_p log π_p(x'|s', k'))))²``
      with one sampled next action ``h' = (k', x')`` and the clipped double-Q target;
    * actor: ``Σ_k π_k(k|s) [α_k log π_k(k|s) + α_p log π_p(x_k|s, k) − min_i Q_i(s, k, x_k)]``,
      the expectation over the ``K`` primitives computed exactly, ``x_k`` reparametrised;
    * temperatures: ``α_k`` and ``α_p`` auto-tuned towards their own target entropies
      ``H̄_k`` and ``H̄_p``, the discrete entropy ``E_k[−log π_k]`` and the continuous
      ``E_k[−log π_p(x_k)]`` both taken exactly over ``k``; MAPLE's schedule: ``H̄_k = 0.97 ln K``
      then ``0.5 ln K``, ``H̄_p = 0`` then ``−P``, switching after ``entropy_switch_steps``
      gradient steps (200 epochs × 1000 in MAPLE);
    * waypoint planner (when ``use_waypoints``): REINFORCE on each finished episode's return
      ``R̃`` (sum of the env's TL-PAMDP rewards) with the mean return of the last
      ``planner_baseline_window`` episodes as baseline.

    Critic and actor losses are computed on the same networks and applied in one optimizer step
    (as rlkit, MAPLE's code base); the formula encoder is trained by both (see the policies module).

    With waypoints, the observation the policy and critic see gets a ``"waypoint"`` key: HybridSAC
    samples each env's sequence at episode start, tracks the current waypoint, and stores it with
    every transition (observation and next observation); that bookkeeping is
    :class:`~hytl_sb3.hybrid_sac.waypoint_rollout.WaypointRollout`'s. :meth:`predict` does the
    same from the ``state``/``episode_start`` arguments, as a recurrent policy does, so
    ``evaluate_policy`` works unchanged; without ``state`` every call plans afresh from the
    given observation (:meth:`waypoint_observation`); that side is
    :class:`~hytl_sb3.hybrid_sac.waypoint_inference.WaypointInference`'s.

    :attr:`num_low_level_steps` counts the low-level controller steps of the transitions stored
    (``info["low_level_steps"]`` of each primitive call; one per call of an env that does not
    report them); ``low_level_steps_per_gradient_step`` turns the ones collected after
    ``learning_starts`` into gradient steps. A callback that stops :meth:`learn` (a budget, a
    signal) does not lose the step it stops at: SB3 calls ``on_step`` before it stores the step's
    transition, and HybridSAC stores it first, so a model checkpointed after the stop holds every
    step it counted.

    :meth:`save` and :meth:`load` are SB3's: the model as an SB3 zip file. SB3 writes attributes
    it cannot store as JSON (schedules, spaces, ...) pickled into the zip's ``data`` entry and
    unpickles them on :meth:`load`, which can run code from the file: **load only files you
    trust**. The command-line tools never load zip files: they rebuild the model from a run's
    ``config.json`` and read its checkpoints' plain tensors (:mod:`hytl_sb3.runs.checkpoints`);
    to read a run folder from elsewhere, use :func:`hytl_sb3.runs.models.load_run_model`, which
    unpickles nothing.

    :param policy: the policy model (``"MultiInputPolicy"``)
    :param env: the environment (Dict observation, flattened hybrid ``Box`` action)
    :param learning_rate: learning rate of the networks (and of the temperatures)
    :param buffer_size: size of the replay buffer
    :param learning_starts: env steps of uniformly random actions before learning starts
    :param batch_size: minibatch size of each gradient step
    :param tau: soft (Polyak) update coefficient of the target critic
    :param gamma: discount factor (per primitive call)
    :param train_freq: update the model every ``train_freq`` steps (or ``(n, "episode")``)
    :param gradient_steps: gradient steps after each rollout (``-1``: as many as env steps);
        ignored when ``low_level_steps_per_gradient_step`` is set
    :param action_noise: action noise added to the sampled actions (usually ``None``)
    :param replay_buffer_class: replay buffer class (``DictReplayBuffer`` by default)
    :param replay_buffer_kwargs: keyword arguments of the replay buffer
    :param optimize_memory_usage: SB3's memory-efficient buffer variant
    :param ent_coef: ``"auto"`` or ``"auto_<init>"``: both temperatures are learned from ``init``
    :param target_update_interval: target critic update every this many gradient steps
    :param target_entropy: unused, kept for SAC's signature (see the entropy arguments below)
    :param num_primitives: ``K``; inferred from the env's ``primitive_names`` (:func:`env_facts`)
    :param allowed_primitives: primitive indices the policy may choose (``None``: all)
    :param discrete_entropy_scales: ``(start, end)`` factors of ``ln K_allowed`` in ``H̄_k``;
        ``None``: MAPLE's ``(0.97, 0.5)``, the second replaced by the task's
        ``discrete_entropy_factor`` where the env declares one (Peg Insertion: 0.375)
    :param continuous_entropy_targets: ``(start, end)`` of ``H̄_p``; ``None`` = ``(0, −P)``
    :param entropy_switch_steps: gradient steps after which the targets switch from start to end
    :param use_waypoints: plan waypoints and append the current one to the observation
    :param way_dist: distance (m) at which guidance moves on to the next waypoint
    :param eef_key: observation key holding the end-effector position
    :param eef_slice: ``(start, stop)`` of the end-effector position in that key; ``None``: the
        HyTL envs' layout, :data:`hytl_envs.env.EEF_POS`
    :param waypoint_guidance: how waypoints guide the learner besides being an input
        (:mod:`~hytl_sb3.hybrid_sac.waypoint_rollout`): ``"none"`` (the paper's equations: no
        term added to the reward), ``"potential"`` (potential-based shaping ``w · (γ Φ(s') −
        Φ(s))``, which cannot change the optimal policy; the share of the plan reached becomes
        an input) or ``"released"`` (HyTL's released-code ``w · ctrl_r``, which can be farmed)
    :param waypoint_shaping_weight: the weight ``w`` of that term (ignored by ``"none"``)
    :param waypoint_bonus_once: ``"released"`` only: pay the shaping's 1 once per waypoint, on arrival, and nothing
        after the last one is reached; ``False`` (released code): on every call within
        ``way_dist``, so a policy that stays at the last waypoint collects it on every call
        (docs/learning/stack.md)
    :param planner_baseline_window: finished episodes averaged for the REINFORCE baseline
    :param low_level_steps_per_gradient_step: MAPLE's update ratio, in low-level steps (its
        1000 gradient steps per 3000-step epoch: 3). After each rollout, as many gradient steps
        are taken as the low-level steps collected since learning started allow (read from
        ``info["low_level_steps"]``, the remainder carried over), so a 15-step reach is worth
        five gradient steps and a 1-step atomic a third of one. ``None``: ``gradient_steps``
        per rollout, as SB3 (one per primitive call by default)
    :param ent_coef_learning_rate: learning rate of the two temperatures (``None``: the
        networks' ``learning_rate``). Adam moves ``log α`` by about this much per gradient step,
        so it bounds how fast a temperature can answer a collapsing entropy (see
        ``docs/learning/ablations.md``)
    :param parameter_loss_weighting: how the parameter-determining part of the actor loss weighs
        the primitives: ``"policy"`` (MAPLE: by ``π_k(k|s)``, so a primitive the policy stopped
        choosing stops learning where to aim) or ``"uniform"`` (every allowed primitive's
        parameters are trained equally; the primitive choice still follows ``π_k``)
    :param target_expectation: the next-state soft value in the critic target: ``"sample"``
        (MAPLE: one sampled next primitive ``k'``) or ``"exact"`` (the expectation over all ``K``
        next primitives weighted by ``π_k(k'|s')``, each with its sampled parameters: no variance
        from the choice of ``k'`` or from a rare ``k'``'s large ``−α_k log π_k``)
    :param discrete_entropy_backup: keep ``−α_k log π_k`` in the critic target (MAPLE). ``False``
        backs up the task reward and the parameters' entropy only: ``α_k`` then shapes the
        primitive choice without entering ``Q``, whose scale stays the reward's while ``α_k``
        rises to hold a near-uniform choice against the affordance penalties (15 per call)
    :param critic_layer_norm: a LayerNorm after each hidden layer of the Q-networks (RLPD)
    :param max_grad_norm: clip the norm of the networks' gradient at each step (``None``: off)
    :param learning_rate_after_switch: learning rate of the networks once the entropy targets
        switch (``None``: unchanged)
    :param n_steps: transitions (primitive calls) summed in the critic target's return, with
        ``γ^n`` on the bootstrapped value (:class:`~hytl_sb3.hybrid_sac.buffers.DictNStepReplayBuffer`);
        1: the one-step target (MAPLE)
    :param prior_batch_fraction: share of every batch drawn from the prior data at the start of
        the replay buffer (``hytl-train --demos N``), the rest from the agent's own transitions,
        as RLPD's symmetric sampling does at 0.5; the prior rows are then never overwritten.
        0 (default): one uniform draw over the whole buffer, prior data included
    :param bc_weight: weight of behaviour cloning of the prior rows of every batch (needs
        ``prior_batch_fraction > 0``), as in Nair et al. 2018 (demonstrations with a Q filter):
        on each prior row whose stored action the critic values at least as highly as the
        policy's own, the actor loss gains ``−log π_k(k|s) + ‖tanh μ_k(s) − x‖²`` (the stored
        primitive ``k`` and parameters ``x``), times the batch's mean ``|Q|`` so that its share
        does not shrink as Q grows (TD3+BC's normalisation). 0 (default): none
    :param stats_window_size: window of the rollout statistics
    :param tensorboard_log: tensorboard log folder (``None``: no tensorboard)
    :param policy_kwargs: keyword arguments of :class:`HybridSACPolicy`
    :param verbose: verbosity level
    :param seed: seed of the pseudo-random generators
    :param device: device (``"cpu"``, ``"cuda"``, ``"auto"``)
    :param _init_setup_model: build the networks at construction
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MultiInputPolicy": MultiInputPolicy}
    policy: HybridSACPolicy
    actor: HybridActor
    critic: HybridCritic
    critic_target: HybridCritic

    def __init__(
        self,
        policy: str | type[HybridSACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        ent_coef: str = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        num_primitives: int | None = None,
        allowed_primitives: list[int] | None = None,
        discrete_entropy_scales: tuple[float, float] | None = None,
        continuous_entropy_targets: tuple[float, float] | None = None,
        entropy_switch_steps: int = 200_000,
        use_waypoints: bool = False,
        way_dist: float = 0.1,
        eef_key: str = "state",
        eef_slice: tuple[int, int] | None = None,
        waypoint_guidance: GuidanceMode = "none",
        waypoint_shaping_weight: float = 0.0,
        waypoint_bonus_once: bool = False,
        planner_baseline_window: int = 100,
        low_level_steps_per_gradient_step: float | None = None,
        ent_coef_learning_rate: float | None = None,
        parameter_loss_weighting: ParameterLossWeighting = "policy",
        target_expectation: TargetExpectation = "sample",
        discrete_entropy_backup: bool = True,
        critic_layer_norm: bool = False,
        max_grad_norm: float | None = None,
        learning_rate_after_switch: float | None = None,
        n_steps: int = 1,
        prior_batch_fraction: float = 0.0,
        bc_weight: float = 0.0,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if not (isinstance(ent_coef, str) and ent_coef.startswith("auto")):
            raise ValueError("HybridSAC learns both temperatures: ent_coef must be 'auto' or 'auto_<init>'")
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            n_steps=n_steps,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        if self.env is not None and not isinstance(self.observation_space, spaces.Dict):
            raise TypeError(f"HybridSAC needs a Dict observation space, got {self.observation_space}")
        if num_primitives is None and self.env is not None:
            num_primitives = env_facts(self.env).num_primitives
        if discrete_entropy_scales is None:
            discrete_entropy_scales = task_discrete_entropy_scales(self.env)
        self.num_primitives = num_primitives
        self.allowed_primitives = allowed_primitives
        self.discrete_entropy_scales = tuple(discrete_entropy_scales)
        self.continuous_entropy_targets = continuous_entropy_targets
        self.entropy_switch_steps = entropy_switch_steps
        self.use_waypoints = use_waypoints
        self.way_dist = way_dist
        self.eef_key = eef_key
        self.eef_slice = (EEF_POS.start, EEF_POS.stop) if eef_slice is None else tuple(eef_slice)
        check_guidance(waypoint_guidance, waypoint_shaping_weight)
        self.waypoint_guidance = waypoint_guidance
        self.waypoint_shaping_weight = waypoint_shaping_weight
        self.waypoint_bonus_once = waypoint_bonus_once
        self.planner_baseline_window = planner_baseline_window
        if not 0.0 <= prior_batch_fraction < 1.0:
            raise ValueError(f"prior_batch_fraction must be in [0, 1), got {prior_batch_fraction}")
        self.prior_batch_fraction = prior_batch_fraction
        if not (np.isfinite(bc_weight) and bc_weight >= 0.0):
            raise ValueError(f"bc_weight must be 0 or more, got {bc_weight}")
        if bc_weight > 0 and prior_batch_fraction == 0:
            raise ValueError(
                f"bc_weight={bc_weight} clones the prior rows of each batch: it needs prior_batch_fraction > 0 "
                "(hytl-train --demos N --prior-batch-fraction 0.5)"
            )
        self.bc_weight = bc_weight
        if low_level_steps_per_gradient_step is not None and not low_level_steps_per_gradient_step > 0:
            raise ValueError(
                f"low_level_steps_per_gradient_step must be positive, got {low_level_steps_per_gradient_step}"
            )
        self.low_level_steps_per_gradient_step = low_level_steps_per_gradient_step
        #: Low-level steps of the transitions stored (see the class doc).
        self.num_low_level_steps = 0
        self._low_level_steps_to_train = 0.0
        for name, value, choices in (
            ("parameter_loss_weighting", parameter_loss_weighting, PARAMETER_LOSS_WEIGHTINGS),
            ("target_expectation", target_expectation, TARGET_EXPECTATIONS),
        ):
            if value not in choices:
                raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
        for name, value in (
            ("ent_coef_learning_rate", ent_coef_learning_rate),
            ("max_grad_norm", max_grad_norm),
            ("learning_rate_after_switch", learning_rate_after_switch),
        ):
            if value is not None and not value > 0:
                raise ValueError(f"{name} must be positive or None, got {value}")
        self.ent_coef_learning_rate = ent_coef_learning_rate
        self.parameter_loss_weighting = parameter_loss_weighting
        self.target_expectation = target_expectation
        self.discrete_entropy_backup = discrete_entropy_backup
        self.critic_layer_norm = critic_layer_norm
        self.max_grad_norm = max_grad_norm
        self.learning_rate_after_switch = learning_rate_after_switch
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def policy_observation_space(self) -> spaces.Dict:
        """The env's observation space, plus the ``"waypoint"`` key when waypoints are used."""
        assert isinstance(self.observation_space, spaces.Dict)
        if not self.use_waypoints:
            return self.observation_space
        extra = {WAYPOINT_KEY: spaces.Box(-np.inf, np.inf, (WAYPOINT_DIM,), np.float32)}
        if self.waypoint_guidance == "potential":
            extra[WAYPOINT_PROGRESS_KEY] = spaces.Box(0.0, 1.0, (1,), np.float32)
        return spaces.Dict({**self.observation_space.spaces, **extra})

    def _setup_model(self) -> None:
        # OffPolicyAlgorithm._setup_model, with the waypoint-augmented space for policy and buffer
        # (the algorithm keeps the env's space, so set_env/load check against the env unchanged).
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        policy_space = self.policy_observation_space()
        if self.n_steps < 1:
            raise ValueError(f"n_steps must be 1 or more, got {self.n_steps}")
        if self.replay_buffer_class is None and self.n_steps > 1:
            self.replay_buffer_class = DictNStepReplayBuffer
            self.replay_buffer_kwargs = {
                "n_steps": self.n_steps,
                "gamma": self.gamma,
                **self.replay_buffer_kwargs,
            }
        elif self.replay_buffer_class is None:
            self.replay_buffer_class = DictReplayBuffer
        if self.replay_buffer is None:
            self.replay_buffer = self.replay_buffer_class(
                self.buffer_size,
                policy_space,
                self.action_space,
                device=self.device,
                n_envs=self.n_envs,
                optimize_memory_usage=self.optimize_memory_usage,
                **self.replay_buffer_kwargs,
            )
        if self.num_primitives is None:
            raise ValueError("pass num_primitives when building HybridSAC without an env")
        # OffPolicyAlgorithm adds ``use_sde`` for SAC's policy; gSDE has no meaning for a hybrid action.
        if self.policy_kwargs.pop("use_sde", False):
            raise ValueError("HybridSAC does not support gSDE")
        policy_kwargs = {"num_primitives": self.num_primitives, **self.policy_kwargs}
        if self.critic_layer_norm:
            policy_kwargs.setdefault("critic_layer_norm", True)
        if self.allowed_primitives is not None:
            policy_kwargs.setdefault("allowed_primitives", self.allowed_primitives)
        if self.use_waypoints:
            extractor_kwargs = dict(policy_kwargs.get("features_extractor_kwargs") or {})
            extractor_kwargs.setdefault("eef_slice", self.eef_slice)
            policy_kwargs["features_extractor_kwargs"] = extractor_kwargs
        self.policy = self.policy_class(
            policy_space, self.action_space, self.lr_schedule, **policy_kwargs
        ).to(self.device)
        self._convert_train_freq()
        self._create_aliases()

        init_value = float(self.ent_coef.split("_")[1]) if "_" in self.ent_coef else 1.0
        if init_value <= 0.0:
            raise ValueError("the initial value of ent_coef must be greater than 0")
        self.log_ent_coef_discrete = th.log(th.full((1,), init_value, device=self.device)).requires_grad_(
            True
        )
        self.log_ent_coef_continuous = th.log(th.full((1,), init_value, device=self.device)).requires_grad_(
            True
        )
        self.ent_coef_optimizer = th.optim.Adam(
            [self.log_ent_coef_discrete, self.log_ent_coef_continuous], lr=self._ent_coef_lr()
        )
        self._q_names: list[tuple[int, str]] | None = None
        self._waypoint_rollout: WaypointRollout | None = None
        if self.use_waypoints:
            self._waypoint_rollout = self.waypoint_rollout(self.n_envs, self._stats_window_size)

    def waypoint_rollout(self, n_envs: int, stats_window: int) -> WaypointRollout:
        """A :class:`WaypointRollout` with this model's guidance, for ``n_envs`` envs."""
        assert isinstance(self.observation_space, spaces.Dict)
        return WaypointRollout(
            n_envs,
            list(self.observation_space.spaces),
            self.eef_key,
            self.eef_slice,
            self.way_dist,
            self.waypoint_shaping_weight,
            self.planner_baseline_window,
            stats_window,
            bonus_once=self.waypoint_bonus_once,
            guidance=self.waypoint_guidance,
            gamma=self.gamma,
        )

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    @property
    def n_allowed_primitives(self) -> int:
        """Number of primitives the policy may choose."""
        return int(self.actor.allowed_mask.sum().item())

    def _ent_coef_lr(self) -> float:
        if self.ent_coef_learning_rate is not None:
            return float(self.ent_coef_learning_rate)
        return float(self.lr_schedule(self._current_progress_remaining))

    def _update_learning_rates(self) -> None:
        # SB3's schedule for the networks (or the after-switch rate), the temperatures' own rate.
        network_lr = self.lr_schedule(self._current_progress_remaining)
        if self.learning_rate_after_switch is not None and self._n_updates >= self.entropy_switch_steps:
            network_lr = self.learning_rate_after_switch
        self.logger.record("train/learning_rate", network_lr)
        for optimizer, lr in (
            (self.policy.optimizer, network_lr),
            (self.ent_coef_optimizer, self._ent_coef_lr()),
        ):
            for group in optimizer.param_groups:
                group["lr"] = lr

    def target_entropies(self) -> tuple[float, float]:
        """Current ``(H̄_k, H̄_p)`` of MAPLE's schedule."""
        phase = 0 if self._n_updates < self.entropy_switch_steps else 1
        discrete = self.discrete_entropy_scales[phase] * float(np.log(self.n_allowed_primitives))
        continuous = self.continuous_entropy_targets or (0.0, -float(self.policy.parameter_dim))
        return discrete, float(continuous[phase])

    # ------------------------------------------------------------------ waypoints
    @property
    def last_waypoints(self) -> np.ndarray | None:
        """``(n_envs, n_waypoints, 3)`` plans of the training envs (``None`` before learning)."""
        return None if self._waypoint_rollout is None else self._waypoint_rollout.last_waypoints

    def plan_waypoints(
        self, observation: dict[str, np.ndarray], deterministic: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sample waypoint sequences from (vectorised) first observations.

        :return: ``(n, n_waypoints, 3)`` waypoints and their ``(n,)`` log-probabilities
        """
        return self._inference().plan(observation, deterministic)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ):
        last_obs = self._last_obs
        result = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        rollout = self._waypoint_rollout
        if rollout is not None and (self._last_obs is not last_obs or not rollout.started):
            # New episodes (start of learning or reset envs): plan every training env.
            assert isinstance(self._last_obs, dict)
            rollout.start(self._last_obs, self._inference().sample(self._last_obs))
        return result

    def waypoint_observation(
        self,
        observation: dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[dict[str, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """The observation the policy sees: the env's, vectorised, with each env's current waypoint.

        :param observation: the env's observation (single or vectorised)
        :param state: ``(waypoints, index)`` returned by the previous call, or ``None`` (plan afresh)
        :param episode_start: which envs start an episode (they get a new plan)
        :param deterministic: use the planner's means instead of sampling
        :return: the vectorised observation with :data:`WAYPOINT_KEY` and the next ``state``
        """
        return self._inference().observation(observation, state, episode_start, deterministic)  # type: ignore[arg-type]

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Action of the policy; with waypoints, ``state`` carries each env's plan (see the class doc).

        :param observation: the env's observation (single or vectorised)
        :param state: ``(waypoints, index)`` returned by the previous call, or ``None``
        :param episode_start: which envs start an episode (they get a new plan)
        :param deterministic: mode of the primitive, the parameters and the waypoints
        :return: the action and the next ``state`` (``None`` without waypoints)
        """
        if not self.use_waypoints or WAYPOINT_KEY in observation:
            return self.policy.predict(observation, state, episode_start, deterministic)
        assert isinstance(observation, dict)
        return self._inference().predict(observation, state, episode_start, deterministic)  # type: ignore[arg-type]

    def _inference(self) -> WaypointInference:
        assert isinstance(self.observation_space, spaces.Dict)
        return WaypointInference(
            self.policy,
            self.observation_space,
            self.eef_key,
            self.eef_slice,
            self.way_dist,
            progress_input=self.waypoint_guidance == "potential",
        )

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:
            # Warm-up: uniform primitive among the allowed ones, uniform parameters.
            action = np.array([self.action_space.sample() for _ in range(n_envs)], dtype=np.float32)
            allowed = np.flatnonzero(self.actor.allowed_mask.cpu().numpy())
            chosen = self.action_space.np_random.choice(allowed, size=n_envs)
            action[:, : self.num_primitives] = -1.0
            action[np.arange(n_envs), chosen] = 1.0
        else:
            observation = self._last_obs
            assert isinstance(observation, dict)
            if self._waypoint_rollout is not None:
                observation = self._waypoint_rollout.policy_observation(observation)
            action, _ = self.policy.predict(observation, deterministic=False)
        if action_noise is not None:
            action = np.clip(action + action_noise(), -1, 1)
        return action, action

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        self._count_low_level_steps(infos)
        rollout = self._waypoint_rollout
        if rollout is None:
            super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
            keep_prior_rows(replay_buffer)
            return
        assert isinstance(new_obs, dict) and isinstance(self._last_obs, dict)
        if self._vec_normalize_env is not None:
            raise NotImplementedError("HybridSAC with waypoints does not support VecNormalize")
        next_obs = deepcopy(new_obs)
        for env_index, done in enumerate(dones):
            if done and infos[env_index].get("terminal_observation") is not None:
                for key in next_obs:
                    next_obs[key][env_index] = infos[env_index]["terminal_observation"][key]
        # SB3's VecEnvs mark a time limit in the info; any other end of an episode is terminal.
        terminated = np.array(
            [
                bool(done) and not info.get("TimeLimit.truncated", False)
                for done, info in zip(dones, infos, strict=True)
            ]
        )
        observation, next_observation, stored_reward = rollout.transition(
            self._last_obs, next_obs, new_obs, reward, dones, self._inference().sample, terminated
        )
        replay_buffer.add(
            observation,  # type: ignore[arg-type]
            next_observation,  # type: ignore[arg-type]
            buffer_action,
            stored_reward,
            dones,
            infos,
        )
        keep_prior_rows(replay_buffer)
        self._last_obs = new_obs

    def _count_low_level_steps(self, infos: list[dict[str, Any]]) -> None:
        """Count one step's low-level steps, and those that buy gradient steps once learning started."""
        if self.low_level_steps_per_gradient_step is None:
            self.num_low_level_steps += sum(int(info.get("low_level_steps", 1)) for info in infos)
            return
        steps = sum(map(_low_level_steps, infos))
        self.num_low_level_steps += steps
        if self.num_timesteps > self.learning_starts:
            self._low_level_steps_to_train += steps

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        return _StoreStepOnStop(self, super()._init_callback(callback, progress_bar))

    # ------------------------------------------------------------------ training
    def dump_logs(self) -> None:
        # The waypoint guidance term, summed per episode, beside SB3's ep_rew_mean (which holds
        # the env's TL-PAMDP reward alone).
        if self._waypoint_rollout is not None:
            self._waypoint_rollout.record_statistics(self.logger)
        super().dump_logs()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        if self.low_level_steps_per_gradient_step is not None:
            gradient_steps = int(self._low_level_steps_to_train // self.low_level_steps_per_gradient_step)
            self._low_level_steps_to_train -= gradient_steps * self.low_level_steps_per_gradient_step
        self.policy.set_training_mode(True)
        self._update_learning_rates()
        policy, num_primitives = self.policy, self.num_primitives
        all_primitives = th.eye(num_primitives, device=self.device)
        logs: dict[str, list[th.Tensor]] = collections.defaultdict(list)
        uniform_weights = self.actor.allowed_mask / self.actor.allowed_mask.sum()
        if self._q_names is None:  # read once: env_facts asks every env of a VecEnv
            self._q_names = self._allowed_primitive_names()
        q_names = self._q_names

        for gradient_step in range(gradient_steps):
            target_discrete, target_continuous = self.target_entropies()
            if self.prior_batch_fraction > 0:
                data = sample_with_prior(
                    self.replay_buffer, batch_size, self.prior_batch_fraction, self._vec_normalize_env
                )
            else:
                data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            # n-step samples carry γ^m per transition ([batch, 1], as the rewards)
            discounts = data.discounts.flatten() if data.discounts is not None else self.gamma
            # One extractor pass over observations and next observations: the distinct formulas
            # of both are encoded once (unique-row batching).
            both = {
                key: th.cat([data.observations[key], data.next_observations[key]])
                for key in data.observations
            }
            features, next_features = policy.extract_features(both, policy.features_extractor).split(
                batch_size
            )
            next_features = next_features.detach()
            ent_coef_discrete = th.exp(self.log_ent_coef_discrete.detach())
            ent_coef_continuous = th.exp(self.log_ent_coef_continuous.detach())
            backup_discrete = (
                ent_coef_discrete if self.discrete_entropy_backup else th.zeros_like(ent_coef_discrete)
            )

            with th.no_grad():
                next_log_pi_k, next_parameters, next_log_pi_p = self.actor.sample_all(next_features)
                if self.target_expectation == "exact":
                    next_q = self._expected_next_value(
                        next_features,
                        next_log_pi_k,
                        next_parameters,
                        next_log_pi_p,
                        backup_discrete,
                        ent_coef_continuous,
                        all_primitives,
                    )
                else:
                    next_primitive = self.actor.sample_primitive(next_log_pi_k)
                    rows = th.arange(batch_size, device=self.device)
                    next_actions = th.cat(
                        [all_primitives[next_primitive], next_parameters[rows, next_primitive]], dim=1
                    )
                    next_q = self.critic_target(next_features, next_actions).min(dim=0).values
                    next_q = (
                        next_q
                        - backup_discrete * next_log_pi_k[rows, next_primitive]
                        - ent_coef_continuous * next_log_pi_p[rows, next_primitive]
                    )
                target_q = data.rewards.flatten() + (1 - data.dones.flatten()) * discounts * next_q

            features_part = self.critic.features_part(features)
            current_q = self.critic.from_features_part(features_part, policy.critic_actions(data.actions))
            critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)

            # Actor: exact expectation over the K primitives; the critic is frozen and reads the
            # features without gradient (its features part is reused, detached).
            log_pi_k, parameters, log_pi_p = self.actor.sample_all(features)
            # Forbidden primitives have log π_k = 0 (not −inf, which would make 0 · −inf = NaN):
            # mask them so they weigh nothing in the expectation and the entropies.
            pi_k = log_pi_k.exp() * self.actor.allowed_mask
            all_actions = th.cat([all_primitives.expand(batch_size, -1, -1), parameters], dim=2)
            q_pi = self.critic.from_features_part(features_part.detach(), all_actions, frozen=True)
            q_pi = q_pi.min(dim=0).values  # (B, K)
            if self.parameter_loss_weighting == "policy":
                actor_loss = (
                    (pi_k * (ent_coef_discrete * log_pi_k + ent_coef_continuous * log_pi_p - q_pi))
                    .sum(1)
                    .mean()
                )
                parameter_weights = pi_k
            else:
                # The primitive choice sees every primitive's soft value as a constant; each
                # allowed primitive's parameters are trained with the same weight.
                parameter_weights = uniform_weights
                parameter_value = ent_coef_continuous * log_pi_p - q_pi
                actor_loss = (pi_k * (ent_coef_discrete * log_pi_k + parameter_value.detach())).sum(
                    1
                ).mean() + (parameter_weights * parameter_value).sum(1).mean()

            if self.bc_weight > 0:
                n_prior = prior_batch_rows(self.replay_buffer, batch_size, self.prior_batch_fraction)
                bc_loss, cloned = self._cloning_loss(
                    data.actions[:n_prior], features[:n_prior], log_pi_k[:n_prior], current_q[:, :n_prior],
                    (pi_k * q_pi)[:n_prior].sum(1).detach(), q_pi,
                )  # fmt: skip
                actor_loss = actor_loss + bc_loss
                logs["bc_loss"].append(bc_loss.detach())
                logs["bc_cloned"].append(cloned)

            policy.optimizer.zero_grad()
            (critic_loss + actor_loss).backward()
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(policy.optimizer.param_groups[0]["params"], self.max_grad_norm)
            policy.optimizer.step()

            # Temperatures: entropies taken exactly over k (MAPLE); the parameters' entropy with
            # the weights their loss uses.
            with th.no_grad():
                neg_entropy_discrete = (pi_k * log_pi_k).sum(1)
                neg_entropy_continuous = (parameter_weights * log_pi_p).sum(1)
            ent_coef_discrete_loss = -(
                self.log_ent_coef_discrete * (neg_entropy_discrete + target_discrete)
            ).mean()
            ent_coef_continuous_loss = -(
                self.log_ent_coef_continuous * (neg_entropy_continuous + target_continuous)
            ).mean()
            self.ent_coef_optimizer.zero_grad()
            (ent_coef_discrete_loss + ent_coef_continuous_loss).backward()
            self.ent_coef_optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)

            # Kept on the device and read once after the loop: a per-step .item() would wait for
            # the device at every gradient step.
            logs["critic_loss"].append(critic_loss.detach())
            logs["actor_loss"].append(actor_loss.detach())
            logs["ent_coef_discrete"].append(ent_coef_discrete.reshape(()))
            logs["ent_coef_continuous"].append(ent_coef_continuous.reshape(()))
            logs["ent_coef_discrete_loss"].append(ent_coef_discrete_loss.detach())
            logs["ent_coef_continuous_loss"].append(ent_coef_continuous_loss.detach())
            logs["entropy_discrete"].append(-neg_entropy_discrete.mean())
            logs["entropy_continuous"].append(-neg_entropy_continuous.mean())
            logs["q_value"].append(current_q.detach().mean())
            # Each allowed primitive's value at the policy's parameters (which one the choice prefers).
            policy_q = q_pi.detach().mean(dim=0)
            for index, name in q_names:
                logs[f"q_{name}"].append(policy_q[index])

        self._n_updates += gradient_steps
        rollout = self._waypoint_rollout
        planner_loss = None if rollout is None else rollout.train_planner(self.policy, self.logger)
        target_discrete, target_continuous = self.target_entropies()
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if logs:
            values_per_key = th.stack([th.stack(values) for values in logs.values()]).cpu().tolist()
            for key, values in zip(logs, values_per_key, strict=True):
                self.logger.record(f"train/{key}", float(np.mean(values)))
        self.logger.record("train/target_entropy_discrete", target_discrete)
        self.logger.record("train/target_entropy_continuous", target_continuous)
        if planner_loss is not None:
            assert rollout is not None
            self.logger.record("train/planner_loss", planner_loss)
            self.logger.record("train/planner_return_baseline", rollout.return_baseline)

    def _allowed_primitive_names(self) -> list[tuple[int, str]]:
        """``(index, name)`` of each allowed primitive (``primitive<k>`` where the env has no names)."""
        names = env_facts(self.env).primitive_names if self.env is not None else ()
        allowed = np.flatnonzero(self.actor.allowed_mask.cpu().numpy())
        return [(int(k), names[k] if k < len(names) else f"primitive{k}") for k in allowed]

    def _cloning_loss(
        self,
        actions: th.Tensor,
        features: th.Tensor,
        log_pi_k: th.Tensor,
        q_stored: th.Tensor,
        q_policy: th.Tensor,
        q_pi: th.Tensor,
    ) -> tuple[th.Tensor, th.Tensor]:
        """Behaviour cloning of the prior rows with the Q filter (see ``bc_weight``).

        :param actions: the rows' stored flattened actions ``(N, K + P)``
        :param features: their features (with gradient) ``(N, F)``
        :param log_pi_k: ``log π_k`` at them ``(N, K)``
        :param q_stored: every critic's value of the stored actions ``(n_critics, N)``
        :param q_policy: the value of the policy's own choice there ``(N,)``
        :param q_pi: the batch's ``Q`` of every primitive, for the scale
        :return: the loss, and the share of the rows it cloned
        """
        num_primitives = self.num_primitives
        primitive = actions[:, :num_primitives].argmax(dim=1)
        rows = th.arange(actions.shape[0], device=actions.device)
        _, mean, _ = self.actor.heads(features)
        with th.no_grad():
            # A stored primitive the policy may not choose (e.g. atomic-only SAC) is not cloned.
            keep = (q_stored.min(dim=0).values >= q_policy) & self.actor.allowed_mask[primitive]
            keep = keep.to(features.dtype)
            scale = q_pi.abs().mean()
        squared_error = (th.tanh(mean[rows, primitive]) - actions[:, num_primitives:]).square().sum(1)
        per_row = -log_pi_k[rows, primitive] + squared_error
        return self.bc_weight * scale * (keep * per_row).mean(), keep.mean()

    def _expected_next_value(
        self,
        next_features: th.Tensor,
        next_log_pi_k: th.Tensor,
        next_parameters: th.Tensor,
        next_log_pi_p: th.Tensor,
        ent_coef_discrete: th.Tensor,
        ent_coef_continuous: th.Tensor,
        all_primitives: th.Tensor,
    ) -> th.Tensor:
        """``Σ_k' π_k(k'|s') [min_i Q'_i(s', k', x_k') − α_k log π_k(k'|s') − α_p log π_p(x_k'|s', k')]``."""
        batch_size = next_features.shape[0]
        next_actions = th.cat([all_primitives.expand(batch_size, -1, -1), next_parameters], dim=2)
        target = self.critic_target
        next_q = target.from_features_part(target.features_part(next_features), next_actions)
        soft_q = (
            next_q.min(dim=0).values - ent_coef_discrete * next_log_pi_k - ent_coef_continuous * next_log_pi_p
        )
        next_pi_k = next_log_pi_k.exp() * self.actor.allowed_mask
        return (next_pi_k * soft_q).sum(1)

    def learn(
        self: SelfHybridSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "HybridSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfHybridSAC:
        if self.prior_batch_fraction > 0 and not prior_rows(self.replay_buffer):
            raise ValueError(
                f"prior_batch_fraction={self.prior_batch_fraction} needs prior data at the start of the "
                "replay buffer, and it holds none: add it before learning (hytl-train --demos N, "
                "hytl_sb3.runs.demos.add_demonstrations)"
            )
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    # ------------------------------------------------------------------ save / load
    def _excluded_save_params(self) -> list[str]:
        # The rollout state is rebuilt by _setup_model, so a loaded model plans afresh.
        return [*super()._excluded_save_params(), "_waypoint_rollout"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "policy.optimizer", "ent_coef_optimizer"]
        if self.policy.planner_optimizer is not None:
            state_dicts.append("policy.planner_optimizer")
        return state_dicts, ["log_ent_coef_discrete", "log_ent_coef_continuous"]


__all__ = ["WAYPOINT_KEY", "HybridSAC", "HybridSACPolicy", "MultiInputPolicy"]
