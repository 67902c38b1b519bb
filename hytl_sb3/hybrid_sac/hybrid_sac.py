"""HybridSAC: MAPLE's hybrid soft actor-critic with HyTL's task representation and waypoint planner."""

from __future__ import annotations

import collections
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update

from hytl_envs.env import EEF_POS
from hytl_sb3.hybrid_sac import losses
from hytl_sb3.hybrid_sac.buffers import prior_rows
from hytl_sb3.hybrid_sac.entropy_schedule import (
    set_learning_rates,
    target_entropies,
    temperature_learning_rate,
)
from hytl_sb3.hybrid_sac.env_facts import allowed_primitive_names, env_facts, task_discrete_entropy_scales
from hytl_sb3.hybrid_sac.options import ParameterLossWeighting, TargetExpectation, check_options
from hytl_sb3.hybrid_sac.policies import HybridActor, HybridCritic, HybridSACPolicy, MultiInputPolicy
from hytl_sb3.hybrid_sac.rollouts import HybridRollouts
from hytl_sb3.hybrid_sac.steps import gradient_steps_to_take
from hytl_sb3.hybrid_sac.update import Update, choose_update
from hytl_sb3.hybrid_sac.waypoint_rollout import GuidanceMode, WaypointRollout
from hytl_sb3.task_representation import WAYPOINT_KEY

SelfHybridSAC = TypeVar("SelfHybridSAC", bound="HybridSAC")


class HybridSAC(HybridRollouts):
    """Hybrid soft actor-critic over a flattened parameterised action space (MAPLE, HyTL).

    The policy picks a primitive ``k ~ π_k(·|s, φ_θ, w)`` (categorical) and its parameters
    ``x ~ π_p(·|s, φ_θ, w, k)`` (squashed Gaussian; :mod:`~hytl_sb3.hybrid_sac.policies`). A
    gradient step (:meth:`train`) is HyTL's "update equation" as MAPLE computes it, each term a
    function of :mod:`~hytl_sb3.hybrid_sac.losses` with its equation: the critic target and loss
    ``J_Q`` (clipped double Q), the actor loss ``J_k + J_p`` exact over the ``K`` primitives, and
    the two temperatures ``α_k``, ``α_p``, each tuned towards its target entropy. Critic and actor
    losses take one optimizer step (as rlkit, MAPLE's code base), which trains the formula encoder
    too. With waypoints the planner takes a REINFORCE step ``J_w`` on the episodes finished since
    its last one. The learner variants below are chosen once, when the model is set up or starts
    to learn, not at every step (:mod:`~hytl_sb3.hybrid_sac.update`).

    With waypoints, the policy and critic see the current waypoint under a ``"waypoint"`` key:
    HybridSAC plans each training env's sequence at episode start and stores the waypoint with
    every transition (:class:`~hytl_sb3.hybrid_sac.waypoint_rollout.WaypointRollout`);
    :meth:`predict` threads the plans through its ``state``, as a recurrent policy does, so
    ``evaluate_policy`` works unchanged, and without ``state`` plans afresh
    (:class:`~hytl_sb3.hybrid_sac.waypoint_inference.WaypointInference`). The rollout hooks, and
    the counting of low-level steps (:attr:`num_low_level_steps`), are
    :class:`~hytl_sb3.hybrid_sac.rollouts.HybridRollouts`'.

    :meth:`save` and :meth:`load` are SB3's zip file, whose ``data`` entry pickles what JSON
    cannot hold: :meth:`load` can run code from the file, **load only files you trust**. The
    command-line tools never load zip files: they rebuild the model from a run's ``config.json``
    and read its checkpoints' plain tensors (:func:`hytl_sb3.runs.models.load_run_model`).

    SB3's SAC arguments:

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
    :param target_entropy: unused, kept for SAC's signature (see the entropy schedule below)
    :param n_steps: primitive calls summed in the critic target's return, ``γ^n`` on the
        bootstrapped value (:class:`~hytl_sb3.hybrid_sac.buffers.DictNStepReplayBuffer`); 1: MAPLE
    :param stats_window_size: window of the rollout statistics
    :param tensorboard_log: tensorboard log folder (``None``: no tensorboard)
    :param policy_kwargs: keyword arguments of :class:`HybridSACPolicy`
    :param verbose: verbosity level
    :param seed: seed of the pseudo-random generators
    :param device: device (``"cpu"``, ``"cuda"``, ``"auto"``)
    :param _init_setup_model: build the networks at construction

    The primitives, and MAPLE's update ratio:

    :param num_primitives: ``K``; inferred from the env's ``primitive_names`` (:func:`env_facts`)
    :param allowed_primitives: primitive indices the policy may choose (``None``: all)
    :param low_level_steps_per_gradient_step: MAPLE's update ratio in low-level steps (its 1000
        gradient steps per 3000-step epoch: 3). After each rollout, as many gradient steps are
        taken as the low-level steps collected since learning started allow (``info
        ["low_level_steps"]``, the remainder carried over): a 15-step reach buys five, a 1-step
        atomic a third of one. ``None``: ``gradient_steps`` per rollout, as SB3

    The entropy schedule (MAPLE's: ``H̄_k = 0.97 ln K`` then ``0.5 ln K``, ``H̄_p = 0`` then
    ``−P``, switching after 200 epochs of 1000 gradient steps; :meth:`target_entropies`):

    :param discrete_entropy_scales: ``(start, end)`` factors of ``ln K_allowed`` in ``H̄_k``;
        ``None``: MAPLE's ``(0.97, 0.5)``, the second replaced by the task's
        ``discrete_entropy_factor`` where the env declares one (Peg Insertion: 0.375)
    :param continuous_entropy_targets: ``(start, end)`` of ``H̄_p``; ``None`` = ``(0, −P)``
    :param entropy_switch_steps: gradient steps after which the targets switch from start to end
    :param ent_coef_learning_rate: learning rate of the two temperatures (``None``: the
        networks'). Adam moves ``log α`` by about this much per step, which bounds how fast a
        temperature answers a collapsing entropy (``docs/learning/ablations.md``)
    :param learning_rate_after_switch: the networks' learning rate once the targets switch
        (``None``: unchanged)

    Waypoints and their guidance (the modes: :mod:`~hytl_sb3.hybrid_sac.waypoint_rollout`):

    :param use_waypoints: plan waypoints and append the current one to the observation
    :param way_dist: distance (m) at which guidance moves on to the next waypoint
    :param eef_key: observation key holding the end-effector position
    :param eef_slice: ``(start, stop)`` of the end-effector position in that key; ``None``: the
        HyTL envs' layout, :data:`hytl_envs.env.EEF_POS`
    :param waypoint_guidance: what the waypoints add besides being an input: ``"none"`` (the
        paper's equations), ``"potential"`` (potential-based shaping, which cannot change the
        optimal policy; the share of the plan reached is an input too) or ``"released"`` (HyTL's
        released-code term, which can be farmed)
    :param waypoint_shaping_weight: the weight ``w`` of that term (ignored by ``"none"``)
    :param waypoint_bonus_once: ``"released"`` only: pay the term's 1 once per waypoint, on
        arrival; ``False`` (released code): on every call within ``way_dist``
    :param planner_baseline_window: finished episodes averaged for the REINFORCE baseline
    :param waypoint_in_parameters: the parameter policy ``π_p`` reads the waypoint, as ``π_k`` and
        ``Q`` do (the paper); ``False`` keeps it out of ``π_p`` only, which then aims from the
        state and the formula (``docs/learning/stack.md``: the waypoint moved the grasp's aim
        while saying nothing about where the cube is). Needs ``use_waypoints``

    Learner variants (MAPLE's the defaults; what each changes: :mod:`~hytl_sb3.hybrid_sac.update`):

    :param parameter_loss_weighting: ``"policy"`` (MAPLE: the parameters' loss weighted by
        ``π_k``, so a primitive the policy stopped choosing stops learning where to aim) or
        ``"uniform"`` (every allowed primitive's parameters trained equally)
    :param target_expectation: the next state's soft value in the critic target: ``"sample"``
        (MAPLE: one sampled next primitive) or ``"exact"`` (the expectation over all ``K``, each
        with its sampled parameters: no variance from a rare ``k'``'s large ``−α_k log π_k``)
    :param discrete_entropy_backup: keep ``−α_k log π_k`` in the critic target (MAPLE); ``False``
        leaves ``α_k`` out of ``Q``, whose scale then stays the reward's while ``α_k`` rises to
        hold a near-uniform choice against the affordance penalties
    :param critic_layer_norm: a LayerNorm after each hidden layer of the Q-networks (RLPD)
    :param max_grad_norm: clip the norm of the networks' gradient at each step (``None``: off)
    :param bootstrap_time_limits: bootstrap the critic target through a time limit (SB3 and
        MAPLE: the truncated episode goes on in ``Q``, whose horizon is then ``1/(1 − γ)``
        calls, not the episode's). ``False`` ends the target at the time limit as at a
        termination (SB3's ``handle_timeout_termination=False``), so that ``Q`` is the return
        of the episode's own budget; the time left must then be in the state (the HyTL envs'
        ``time_feature=True``, checked where the env says), or ``Q`` cannot tell how much is left

    Prior data (``hytl-train --demos N``, :mod:`hytl_sb3.runs.demos`; in no preset or profile):

    :param prior_batch_fraction: share of every batch drawn from the prior rows at the start of
        the replay buffer (RLPD's symmetric sampling at 0.5), which are then never overwritten;
        0: one uniform draw over the whole buffer, prior data included
    :param bc_weight: weight of behaviour cloning of the batch's prior rows with a Q filter
        (:func:`~hytl_sb3.hybrid_sac.losses.cloning_loss`; needs ``prior_batch_fraction > 0``);
        0: none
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
        waypoint_in_parameters: bool = True,
        low_level_steps_per_gradient_step: float | None = None,
        ent_coef_learning_rate: float | None = None,
        parameter_loss_weighting: ParameterLossWeighting = "policy",
        target_expectation: TargetExpectation = "sample",
        discrete_entropy_backup: bool = True,
        critic_layer_norm: bool = False,
        max_grad_norm: float | None = None,
        bootstrap_time_limits: bool = True,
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
        # The option groups of the class doc, in its order.
        self.num_primitives, self.allowed_primitives = num_primitives, allowed_primitives
        self.low_level_steps_per_gradient_step = low_level_steps_per_gradient_step
        #: Low-level steps of the transitions stored (see the class doc).
        self.num_low_level_steps = 0
        self._low_level_steps_to_train = 0.0
        self.discrete_entropy_scales = tuple(discrete_entropy_scales)
        self.continuous_entropy_targets = continuous_entropy_targets
        self.entropy_switch_steps = entropy_switch_steps
        self.ent_coef_learning_rate = ent_coef_learning_rate
        self.learning_rate_after_switch = learning_rate_after_switch
        self.use_waypoints, self.way_dist, self.eef_key = use_waypoints, way_dist, eef_key
        self.eef_slice = (EEF_POS.start, EEF_POS.stop) if eef_slice is None else tuple(eef_slice)
        self.waypoint_guidance, self.waypoint_shaping_weight = waypoint_guidance, waypoint_shaping_weight
        self.waypoint_bonus_once = waypoint_bonus_once
        self.planner_baseline_window = planner_baseline_window
        self.waypoint_in_parameters = waypoint_in_parameters
        self.parameter_loss_weighting = parameter_loss_weighting
        self.target_expectation = target_expectation
        self.discrete_entropy_backup = discrete_entropy_backup
        self.critic_layer_norm = critic_layer_norm
        self.max_grad_norm = max_grad_norm
        self.bootstrap_time_limits = bootstrap_time_limits
        self.prior_batch_fraction, self.bc_weight = prior_batch_fraction, bc_weight
        check_options(self)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        # OffPolicyAlgorithm._setup_model, with the waypoint-augmented space for policy and buffer
        # (the algorithm keeps the env's space, so set_env/load check against the env unchanged).
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        policy_space = self.policy_observation_space()
        self._setup_replay_buffer(policy_space)
        if self.num_primitives is None:
            raise ValueError("pass num_primitives when building HybridSAC without an env")
        # OffPolicyAlgorithm adds ``use_sde`` for SAC's policy; gSDE has no meaning for a hybrid action.
        if self.policy_kwargs.pop("use_sde", False):
            raise ValueError("HybridSAC does not support gSDE")
        policy_kwargs = {"num_primitives": self.num_primitives, **self.policy_kwargs}
        if self.critic_layer_norm:
            policy_kwargs.setdefault("critic_layer_norm", True)
        if not self.waypoint_in_parameters:
            policy_kwargs.setdefault("waypoint_in_parameters", False)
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
        log_init = th.log(th.full((1,), init_value, device=self.device))
        self.log_ent_coef_discrete = log_init.clone().requires_grad_(True)
        self.log_ent_coef_continuous = log_init.clone().requires_grad_(True)
        self.ent_coef_optimizer = th.optim.Adam(
            [self.log_ent_coef_discrete, self.log_ent_coef_continuous], lr=temperature_learning_rate(self)
        )
        self._q_names: list[tuple[int, str]] | None = None
        self._update: Update = choose_update(self)
        self._waypoint_rollout: WaypointRollout | None = None
        if self.use_waypoints:
            self._waypoint_rollout = self.waypoint_rollout(self.n_envs, self._stats_window_size)

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    @property
    def n_allowed_primitives(self) -> int:
        """Number of primitives the policy may choose."""
        return int(self.actor.allowed_mask.sum().item())

    def target_entropies(self) -> tuple[float, float]:
        """Current ``(H̄_k, H̄_p)`` of MAPLE's schedule (:mod:`~hytl_sb3.hybrid_sac.entropy_schedule`)."""
        return target_entropies(self)

    # ------------------------------------------------------------------ training
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        gradient_steps = gradient_steps_to_take(self, gradient_steps)
        self.policy.set_training_mode(True)
        set_learning_rates(self)
        policy, actor, critic, update = self.policy, self.actor, self.critic, self._update
        logs: dict[str, list[th.Tensor]] = collections.defaultdict(list)
        if self._q_names is None:  # read once: env_facts asks every env of a VecEnv
            self._q_names = allowed_primitive_names(self.env, self.actor.allowed_mask.cpu().numpy())

        for gradient_step in range(gradient_steps):
            target_discrete, target_continuous = self.target_entropies()
            data = update.sample(self, batch_size)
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
            alpha_k = th.exp(self.log_ent_coef_discrete.detach())
            alpha_p = th.exp(self.log_ent_coef_continuous.detach())

            with th.no_grad():
                next_value = update.next_value(
                    policy, next_features, update.discrete_backup(alpha_k), alpha_p
                )
                target_q = losses.critic_target(
                    data.rewards.flatten(), data.dones.flatten(), discounts, next_value
                )
            features_part = critic.features_part(features)
            current_q = critic.from_features_part(features_part, policy.critic_actions(data.actions))
            critic_loss = losses.critic_loss(current_q, target_q)

            # Actor: the critic is frozen and reads the features without gradient (its features
            # part is reused, detached).
            log_pi_k, parameters, log_pi_p = actor.sample_all(features)
            pi_k = log_pi_k.exp() * actor.allowed_mask  # forbidden primitives weigh nothing
            all_actions = policy.all_primitive_actions(parameters)
            q_pi = (
                critic.from_features_part(features_part.detach(), all_actions, frozen=True).min(dim=0).values
            )
            actor_loss, parameter_weights = update.actor_loss(
                pi_k, log_pi_k, log_pi_p, q_pi, alpha_k, alpha_p, allowed_mask=actor.allowed_mask
            )
            actor_loss = update.cloning(
                self, actor_loss, data, features, log_pi_k, current_q, pi_k, q_pi, logs
            )

            policy.optimizer.zero_grad()
            (critic_loss + actor_loss).backward()
            update.clip_gradients(self)
            policy.optimizer.step()

            alpha_k_loss, neg_entropy_discrete = losses.temperature_loss(
                self.log_ent_coef_discrete, log_pi_k, pi_k, target_discrete
            )
            alpha_p_loss, neg_entropy_continuous = losses.temperature_loss(
                self.log_ent_coef_continuous, log_pi_p, parameter_weights, target_continuous
            )
            self.ent_coef_optimizer.zero_grad()
            (alpha_k_loss + alpha_p_loss).backward()
            self.ent_coef_optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(critic.parameters(), self.critic_target.parameters(), self.tau)

            # Kept on the device and read once after the loop: a per-step .item() would wait for
            # the device at every gradient step.
            for key, value in (
                ("critic_loss", critic_loss.detach()),
                ("actor_loss", actor_loss.detach()),
                ("ent_coef_discrete", alpha_k.reshape(())),
                ("ent_coef_continuous", alpha_p.reshape(())),
                ("ent_coef_discrete_loss", alpha_k_loss.detach()),
                ("ent_coef_continuous_loss", alpha_p_loss.detach()),
                ("entropy_discrete", -neg_entropy_discrete.mean()),
                ("entropy_continuous", -neg_entropy_continuous.mean()),
                ("q_value", current_q.detach().mean()),
            ):
                logs[key].append(value)
            # Each allowed primitive's value at the policy's parameters (which one the choice prefers).
            policy_q = q_pi.detach().mean(dim=0)
            for index, name in self._q_names:
                logs[f"q_{name}"].append(policy_q[index])

        self._n_updates += gradient_steps
        self._record_train_logs(logs)

    def _record_train_logs(self, logs: dict[str, list[th.Tensor]]) -> None:
        """Log the means of the gradient steps' values, the entropy targets and the planner's step."""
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
        self._update = choose_update(self)  # an option changed since the model was set up counts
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
        # The rollout state is rebuilt by _setup_model, so a loaded model plans afresh; so is the
        # update, which holds functions chosen from the options.
        return [*super()._excluded_save_params(), "_waypoint_rollout", "_update"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "policy.optimizer", "ent_coef_optimizer"]
        if self.policy.planner_optimizer is not None:
            state_dicts.append("policy.planner_optimizer")
        return state_dicts, ["log_ent_coef_discrete", "log_ent_coef_continuous"]


__all__ = ["WAYPOINT_KEY", "HybridSAC", "HybridSACPolicy", "MultiInputPolicy"]
