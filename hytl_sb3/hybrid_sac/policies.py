"""Policies of :class:`hytl_sb3.HybridSAC`: primitive choosing, parameter determining and critic.

Action encoding (``FlattenHybridAction``): a ``Box(-1, 1, (K + P,))`` vector whose first ``K``
entries are primitive scores (the env executes their argmax) and whose last ``P`` entries are the
primitive's parameters. The policy writes ``+1`` at the chosen primitive and ``-1`` elsewhere; the
critic reads any stored vector as the one-hot of the executed primitive plus the parameters.

Design choices:

* **One conditioned parameter network** with one output head per primitive: a shared MLP trunk
  over the features, and a last layer with ``K × 2P`` outputs (mean and log-std of each
  primitive's parameters). MAPLE uses ``K`` separate networks; the exact expectation over the
  ``K`` primitives in the actor loss needs every primitive's parameters for every state, which
  the shared trunk yields in one pass over the batch (``K`` networks or a one-hot-conditioned
  network would run ``K`` passes), and primitives that share structure (reach, grasp, push all
  need the object's position) share the trunk's features.
* **One features extractor** (state, formula encoder, waypoint), shared by actor and critic and
  optimised by one optimizer with both losses: the critic loss trains it through ``Q(s, h, w)``,
  the actor loss through ``π_k`` and ``π_p`` (the critic's copy of the features is detached in the
  actor loss, so the actor cannot inflate ``Q`` by moving the representation). SB3's
  ``share_features_extractor=True`` would train it by the actor loss only, ``False`` would build
  three Transformers. The target critic reads the online extractor's features without gradient.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from hytl_sb3.task_representation import WAYPOINT_KEY, HybridFeaturesExtractor
from hytl_sb3.waypoint_planning import WaypointPlanner

# Same caps as SB3's SAC actor.
LOG_STD_MAX = 2
LOG_STD_MIN = -20


class HybridActor(nn.Module):
    """Primitive choosing (``π_k``, categorical head) and parameter determining (``π_p``, squashed-Gaussian head).

    Both heads sit on one MLP trunk over the features (see the module docstring); the parameter
    head has one output block (mean, log-std) per primitive. With ``parameter_features`` the
    parameter head gets a trunk of its own that reads only those feature columns (the policy
    uses it to keep the waypoint out of ``π_p``: ``waypoint_in_parameters=False``).

    :param features_dim: width of the features
    :param num_primitives: ``K``
    :param parameter_dim: ``P``
    :param net_arch: hidden layers of the trunk
    :param activation_fn: activation function
    :param allowed_primitives: indices the policy may choose (the others get probability 0)
    :param parameter_features: feature columns the parameter head reads, through a trunk of its
        own; ``None``: all of them, through the trunk it shares with ``π_k``
    """

    def __init__(
        self,
        features_dim: int,
        num_primitives: int,
        parameter_dim: int,
        net_arch: Sequence[int],
        activation_fn: type[nn.Module] = nn.ReLU,
        allowed_primitives: Sequence[int] | None = None,
        parameter_features: Sequence[int] | None = None,
    ) -> None:
        super().__init__()
        self.num_primitives = num_primitives
        self.parameter_dim = parameter_dim
        self.trunk = nn.Sequential(*create_mlp(features_dim, -1, list(net_arch), activation_fn))
        latent_dim = net_arch[-1] if len(net_arch) > 0 else features_dim
        self.primitive_head = nn.Linear(latent_dim, num_primitives)
        self.parameter_trunk: nn.Sequential | None = None
        parameter_latent_dim = latent_dim
        if parameter_features is not None:
            columns = th.as_tensor(list(parameter_features), dtype=th.long)
            if len(columns) == 0 or columns.min() < 0 or columns.max() >= features_dim:
                raise ValueError(
                    f"parameter_features must be column indices in [0, {features_dim}), got {list(parameter_features)}"
                )
            self.register_buffer("parameter_columns", columns)
            self.parameter_trunk = nn.Sequential(*create_mlp(len(columns), -1, list(net_arch), activation_fn))
            parameter_latent_dim = net_arch[-1] if len(net_arch) > 0 else len(columns)
        self.parameter_head = nn.Linear(parameter_latent_dim, 2 * num_primitives * parameter_dim)
        mask = th.zeros(num_primitives, dtype=th.bool)
        mask[list(range(num_primitives)) if allowed_primitives is None else list(allowed_primitives)] = True
        self.register_buffer("allowed_mask", mask)
        self.parameter_dist = SquashedDiagGaussianDistribution(parameter_dim)

    def primitive_logits(self, features: th.Tensor) -> th.Tensor:
        """``(B, K)`` logits of ``π_k``, −inf at forbidden primitives (their argmax is the mode)."""
        return self._masked_logits(self.trunk(features))

    def _masked_logits(self, latent: th.Tensor) -> th.Tensor:
        return self.primitive_head(latent).masked_fill(~self.allowed_mask, float("-inf"))

    def heads(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """``log π_k`` ``(B, K)`` and the mean and log-std ``(B, K, P)`` of every primitive's parameters.

        ``log π_k`` is 0 (not −inf) at forbidden primitives, whose probability is 0.
        """
        latent = self.trunk(features)
        logits = self._masked_logits(latent)
        log_pi_k = th.log_softmax(logits, dim=-1).masked_fill(~self.allowed_mask, 0.0)
        if self.parameter_trunk is not None:
            latent = self.parameter_trunk(features[:, self.parameter_columns])
        out = self.parameter_head(latent).view(-1, self.num_primitives, 2, self.parameter_dim)
        return log_pi_k, out[:, :, 0], th.clamp(out[:, :, 1], LOG_STD_MIN, LOG_STD_MAX)

    def sample_primitive(self, log_pi_k: th.Tensor) -> th.Tensor:
        """``(B,)`` primitives drawn from ``π_k`` (never a forbidden one)."""
        return th.distributions.Categorical(logits=log_pi_k.masked_fill(~self.allowed_mask, -1e9)).sample()

    def sample_all(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Reparametrised parameters for every primitive.

        :return: ``log π_k`` ``(B, K)``, parameters ``x_k`` ``(B, K, P)`` and ``log π_p(x_k|s, k)`` ``(B, K)``
        """
        log_pi_k, mean, log_std = self.heads(features)
        parameters, log_pi_p = self.parameter_dist.log_prob_from_params(
            mean.reshape(-1, self.parameter_dim), log_std.reshape(-1, self.parameter_dim)
        )
        batch = features.shape[0]
        return log_pi_k, parameters.view(batch, self.num_primitives, -1), log_pi_p.view(batch, -1)

    def forward(self, features: th.Tensor, deterministic: bool = False) -> th.Tensor:
        """Flattened hybrid action ``[2·onehot(k) − 1, x_k]`` in ``[-1, 1]``."""
        log_pi_k, mean, log_std = self.heads(features)
        if deterministic:
            primitive = log_pi_k.masked_fill(~self.allowed_mask, float("-inf")).argmax(dim=-1)
        else:
            primitive = self.sample_primitive(log_pi_k)
        rows = th.arange(features.shape[0], device=features.device)
        parameters = self.parameter_dist.actions_from_params(
            mean[rows, primitive], log_std[rows, primitive], deterministic=deterministic
        )
        scores = 2.0 * nn.functional.one_hot(primitive, self.num_primitives).to(parameters.dtype) - 1.0
        return th.cat([scores, parameters], dim=1)


class HybridCritic(nn.Module):
    """``n_critics`` Q-networks on ``[features, onehot(k), x]`` (the full hybrid action).

    Each Q-network is SB3's ``create_mlp`` MLP. Its first layer is applied in two parts,
    ``W [f; a] = W_f f + W_a a``, so that the actor loss, which evaluates ``Q`` at all ``K``
    primitives of each state, reuses the features part ``W_f f + b`` of the critic loss's pass
    instead of recomputing it ``K`` times (exact: same sums).

    :param features_dim: width of the features
    :param action_dim: ``K + P``
    :param net_arch: hidden layers of each Q-network
    :param activation_fn: activation function
    :param n_critics: number of Q-networks (clipped double Q: 2)
    :param layer_norm: a LayerNorm after each hidden linear layer, before the activation (RLPD)
    """

    def __init__(
        self,
        features_dim: int,
        action_dim: int,
        net_arch: Sequence[int],
        activation_fn: type[nn.Module] = nn.ReLU,
        n_critics: int = 2,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        if len(net_arch) == 0:
            raise ValueError("HybridCritic needs at least one hidden layer")
        self.features_dim = features_dim

        def q_network() -> nn.Sequential:
            layers = create_mlp(features_dim + action_dim, 1, list(net_arch), activation_fn)
            if layer_norm:  # [Linear, act] * n + [Linear] -> [Linear, LayerNorm, act] * n + [Linear]
                for index, width in reversed(list(enumerate(net_arch))):
                    layers.insert(2 * index + 1, nn.LayerNorm(width))
            return nn.Sequential(*layers)

        self.q_networks = nn.ModuleList(q_network() for _ in range(n_critics))

    def features_part(self, features: th.Tensor) -> th.Tensor:
        """``(n_critics, B, H)`` first-layer contribution ``W_f f + b`` of the features."""
        return th.stack(
            [
                nn.functional.linear(features, q[0].weight[:, : self.features_dim], q[0].bias)
                for q in self.q_networks
            ]
        )

    def from_features_part(
        self, features_part: th.Tensor, actions: th.Tensor, frozen: bool = False
    ) -> th.Tensor:
        """Q-values from :meth:`features_part` and actions.

        :param features_part: ``(n_critics, B, H)``
        :param actions: ``(B, K + P)``, or ``(B, N, K + P)`` for ``N`` actions per state
        :param frozen: detach the weights: the gradient reaches the actions only (the actor loss),
            which also skips computing the weight gradients
        :return: ``(n_critics, B)`` or ``(n_critics, B, N)`` Q-values
        """
        values = []
        for index, q in enumerate(self.q_networks):
            weight = q[0].weight[:, self.features_dim :]
            hidden_part = features_part[index] if actions.ndim == 2 else features_part[index].unsqueeze(1)
            hidden = hidden_part + nn.functional.linear(actions, weight.detach() if frozen else weight)
            for layer in q[1:]:
                if isinstance(layer, nn.Linear | nn.LayerNorm):
                    weight, bias = (
                        (layer.weight.detach(), layer.bias.detach()) if frozen else (layer.weight, layer.bias)
                    )
                    if isinstance(layer, nn.Linear):
                        hidden = nn.functional.linear(hidden, weight, bias)
                    else:
                        hidden = nn.functional.layer_norm(
                            hidden, layer.normalized_shape, weight, bias, layer.eps
                        )
                else:
                    hidden = layer(hidden)
            values.append(hidden.squeeze(-1))
        return th.stack(values)

    def forward(self, features: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """``(n_critics, B)`` Q-values of ``(B, F)`` features and ``(B, K + P)`` actions."""
        return self.from_features_part(self.features_part(features), actions)


class HybridSACPolicy(BasePolicy):
    """Policy of :class:`hytl_sb3.HybridSAC`: features extractor, hybrid actor, critic and planner.

    :param observation_space: Dict space (``"state"``, ``"ltl"``, and :data:`WAYPOINT_KEY` when the
        method plans waypoints; HybridSAC adds that key)
    :param action_space: ``Box(-1, 1, (K + P,))`` of ``FlattenHybridAction``
    :param lr_schedule: learning-rate schedule
    :param num_primitives: ``K``, the number of primitive scores at the start of the action
    :param allowed_primitives: indices the policy may choose (``None``: all); e.g. ``[0]`` for SAC
    :param net_arch: hidden layers of the actor's two networks and of each Q-network (256×256)
    :param activation_fn: activation function
    :param features_extractor_class: features extractor (:class:`HybridFeaturesExtractor`)
    :param features_extractor_kwargs: its keyword arguments (``ltl_encoder``, ...)
    :param normalize_images: unused (no images), kept for SB3's interface
    :param optimizer_class: optimizer of the networks and of the planner
    :param optimizer_kwargs: its keyword arguments, learning rate excluded
    :param n_critics: number of Q-networks
    :param planner_kwargs: keyword arguments of :class:`WaypointPlanner` (``n_waypoints``,
        ``hidden_dim``, ``initial_std``); used when the space has a :data:`WAYPOINT_KEY` key
    :param planner_learning_rate: learning rate of the planner's optimizer
    :param critic_layer_norm: LayerNorm in the Q-networks' hidden layers (:class:`HybridCritic`)
    :param waypoint_in_parameters: the parameter head ``π_p`` reads the waypoint features (as
        ``π_k`` and ``Q`` do); ``False``: it gets a trunk of its own over the other features
        (``HybridActor(parameter_features=...)``). Without waypoints in the space it changes nothing.
    """

    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        num_primitives: int = 5,
        allowed_primitives: Sequence[int] | None = None,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = HybridFeaturesExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        planner_kwargs: dict[str, Any] | None = None,
        planner_learning_rate: float = 3e-4,
        critic_layer_norm: bool = False,
        waypoint_in_parameters: bool = True,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        self.num_primitives = num_primitives
        self.parameter_dim = int(action_space.shape[0]) - num_primitives
        if self.parameter_dim < 0:
            raise ValueError(f"action space {action_space} is smaller than num_primitives={num_primitives}")
        self.allowed_primitives = None if allowed_primitives is None else [int(k) for k in allowed_primitives]
        self.net_arch = [256, 256] if net_arch is None else list(net_arch)
        self.activation_fn = activation_fn
        self.n_critics = n_critics
        self.planner_kwargs = dict(planner_kwargs or {})
        self.planner_learning_rate = planner_learning_rate
        self.critic_layer_norm = critic_layer_norm
        self.waypoint_in_parameters = waypoint_in_parameters
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        self.features_extractor = self.make_features_extractor()
        features_dim = self.features_extractor.features_dim
        parameter_features = None
        if not self.waypoint_in_parameters and WAYPOINT_KEY in self.observation_space.spaces:
            waypoint_columns = getattr(self.features_extractor, "waypoint_columns", None)
            if waypoint_columns is None:
                raise ValueError(
                    f"waypoint_in_parameters=False needs a features extractor that says which of its "
                    f"columns are the waypoint's (HybridFeaturesExtractor.waypoint_columns); "
                    f"{type(self.features_extractor).__name__} has no waypoint_columns()"
                )
            parameter_features = (~waypoint_columns()).nonzero().flatten().tolist()
        self.actor = HybridActor(
            features_dim,
            self.num_primitives,
            self.parameter_dim,
            self.net_arch,
            self.activation_fn,
            self.allowed_primitives,
            parameter_features,
        )
        self.critic = HybridCritic(
            features_dim,
            self.num_primitives + self.parameter_dim,
            self.net_arch,
            self.activation_fn,
            self.n_critics,
            self.critic_layer_norm,
        )
        self.critic_target = copy.deepcopy(self.critic)
        self.critic_target.requires_grad_(False)
        self.critic_target.train(False)
        # One optimizer for extractor, actor and critic: their losses are summed and each loss only
        # reaches its own networks (plus the shared extractor), see the module docstring.
        network_params = [
            *self.features_extractor.parameters(),
            *self.actor.parameters(),
            *self.critic.parameters(),
        ]
        self.optimizer = self.optimizer_class(network_params, lr=lr_schedule(1), **self.optimizer_kwargs)
        self.planner: WaypointPlanner | None = None
        self.planner_optimizer: th.optim.Optimizer | None = None
        if WAYPOINT_KEY in self.observation_space.spaces:
            self.planner = WaypointPlanner(self.planner_context_dim(), **self.planner_kwargs)
            self.planner_optimizer = self.optimizer_class(
                self.planner.parameters(), lr=self.planner_learning_rate, **self.optimizer_kwargs
            )

    def planner_context_dim(self) -> int:
        """Width of the planning context: flattened state plus the formula features if any."""
        extractor = self.features_extractor
        width = int(th.Size(self.observation_space["state"].shape).numel())
        encoder = getattr(extractor, "ltl_encoder", None)
        return width + (encoder.output_dim if encoder is not None else 0)

    def planner_context(self, obs: PyTorchObs) -> th.Tensor:
        """Planning context of observations: state and formula features, without gradient.

        The planner's REINFORCE loss trains the planner only; the formula encoder is trained by
        the critic and actor losses (see the module docstring).
        """
        with th.no_grad():
            state = obs["state"].flatten(start_dim=1).float()
            encoder = getattr(self.features_extractor, "ltl_encoder", None)
            if encoder is None:
                return state
            return th.cat([state, self.features_extractor.encode_formula(obs["ltl"])], dim=1)

    def all_primitive_actions(self, parameters: th.Tensor) -> th.Tensor:
        """``(B, K, K + P)`` critic inputs of every primitive with its ``(B, K, P)`` parameters."""
        one_hots = th.eye(self.num_primitives, device=parameters.device)
        return th.cat([one_hots.expand(parameters.shape[0], -1, -1), parameters], dim=2)

    def critic_actions(self, actions: th.Tensor) -> th.Tensor:
        """Critic input of flattened actions: one-hot of the executed primitive, then the parameters."""
        scores = actions[:, : self.num_primitives].masked_fill(~self.actor.allowed_mask, float("-inf"))
        one_hot = nn.functional.one_hot(scores.argmax(dim=1), self.num_primitives).to(actions.dtype)
        return th.cat([one_hot, actions[:, self.num_primitives :]], dim=1)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                num_primitives=self.num_primitives,
                allowed_primitives=self.allowed_primitives,
                net_arch=self.net_arch,
                activation_fn=self.activation_fn,
                n_critics=self.n_critics,
                planner_kwargs=self.planner_kwargs,
                planner_learning_rate=self.planner_learning_rate,
                critic_layer_norm=self.critic_layer_norm,
                waypoint_in_parameters=self.waypoint_in_parameters,
                lr_schedule=self._dummy_schedule,
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
            )
        )
        return data

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def primitive_logits(self, observation: PyTorchObs) -> th.Tensor:
        """``(B, K)`` logits of the primitive choice ``π_k`` of observations, −inf at forbidden ones.

        :param observation: the policy's observation as tensors (``obs_to_tensor``), waypoint included
        """
        return self.actor.primitive_logits(self.extract_features(observation, self.features_extractor))

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        features = self.extract_features(observation, self.features_extractor)
        return self.actor(features, deterministic)

    def set_training_mode(self, mode: bool) -> None:
        """Put actor, critic, extractor and planner in training or evaluation mode (target stays in eval)."""
        for module in (self.features_extractor, self.actor, self.critic, self.planner):
            if module is not None:
                module.train(mode)
        self.training = mode


MultiInputPolicy = HybridSACPolicy
