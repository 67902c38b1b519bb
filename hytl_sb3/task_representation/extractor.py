"""The observation features extractor of the hybrid policy: robot state, formula and waypoint."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from hytl_envs.env import EEF_POS
from hytl_sb3.task_representation.batching import encode_unique_rows
from hytl_sb3.task_representation.ltl2action import LTL2ActionGNN
from hytl_sb3.task_representation.transformer import LTLTransformer

#: Observation key of the current waypoint (added to the env's observation by HybridSAC).
WAYPOINT_KEY = "waypoint"
#: Dimension of a waypoint: an end-effector position.
WAYPOINT_DIM = EEF_POS.stop - EEF_POS.start


class HybridFeaturesExtractor(BaseFeaturesExtractor):
    """Features for every level of the hybrid policy: robot state, formula and waypoint.

    Output: ``[state, φ_θ(ltl), waypoint, waypoint − eef]`` where each part is present when its
    key is in the observation space and (for the formula) an encoder is chosen. One instance is
    shared by the actor and the critic (see :class:`hytl_sb3.hybrid_sac.policies.HybridSACPolicy`),
    so the formula encoder is trained by both losses.

    :param observation_space: Dict space with ``"state"``, optionally ``"ltl"`` and
        :data:`WAYPOINT_KEY`
    :param ltl_encoder: ``"transformer"``, ``"ltl2action"`` or ``None`` (formula not seen)
    :param ltl_encoder_kwargs: keyword arguments of the encoder class
    :param unique_rows: encode each distinct token row once per batch (exact, much faster)
    :param eef_slice: ``(start, stop)`` of the end-effector position in ``"state"``; ``None``:
        the HyTL envs' layout, :data:`hytl_envs.env.EEF_POS`
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        ltl_encoder: str | None = "transformer",
        ltl_encoder_kwargs: dict[str, Any] | None = None,
        unique_rows: bool = True,
        eef_slice: Sequence[int] | None = None,
    ) -> None:
        state_space = observation_space["state"]
        features_dim = int(math.prod(state_space.shape))
        encoder: nn.Module | None = None
        if ltl_encoder is not None:
            ltl_space = observation_space["ltl"]
            vocab_size = int(ltl_space.high.max()) + 1
            kwargs = dict(ltl_encoder_kwargs or {})
            if ltl_encoder == "transformer":
                encoder = LTLTransformer(vocab_size, ltl_space.shape[0], **kwargs)
            elif ltl_encoder == "ltl2action":
                encoder = LTL2ActionGNN(vocab_size, **kwargs)
            else:
                raise ValueError(
                    f"unknown ltl_encoder {ltl_encoder!r}: use 'transformer', 'ltl2action' or None"
                )
            features_dim += encoder.output_dim
        has_waypoint = WAYPOINT_KEY in observation_space.spaces
        if has_waypoint:
            features_dim += 2 * WAYPOINT_DIM  # the waypoint and its offset from the end effector
        super().__init__(observation_space, features_dim)
        self.ltl_encoder = encoder
        self.has_waypoint = has_waypoint
        self.unique_rows = unique_rows
        self.eef_slice = (EEF_POS.start, EEF_POS.stop) if eef_slice is None else tuple(eef_slice)

    def encode_formula(self, ltl: th.Tensor) -> th.Tensor:
        """Formula features ``φ_θ`` of a batch of token rows (float or int tensor of ids)."""
        assert self.ltl_encoder is not None
        tokens = ltl.long()  # preprocess_obs (SB3) turns the Box's int16 ids into floats
        if self.unique_rows:
            return encode_unique_rows(self.ltl_encoder, tokens)
        return self.ltl_encoder(tokens)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        state = observations["state"].flatten(start_dim=1).float()
        parts = [state]
        if self.ltl_encoder is not None:
            parts.append(self.encode_formula(observations["ltl"]))
        if self.has_waypoint:
            waypoint = observations[WAYPOINT_KEY].float()
            parts += [waypoint, waypoint - state[:, self.eef_slice[0] : self.eef_slice[1]]]
        return th.cat(parts, dim=1)
