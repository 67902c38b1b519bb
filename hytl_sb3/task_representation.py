"""The task representation module: LTL formula encoders and the observation features extractor.

The progressed formula arrives as a row of token ids in prefix order (``0`` = pad). Two encoders
turn a batch of rows into one feature vector per row:

* :class:`LTLTransformer`, HyTL's encoder (paper, Sec. "task representation"): token embedding,
  frequency (sinusoidal) positional embedding, ``L`` pre-LayerNorm encoder blocks and a final
  LayerNorm, with pad positions masked in attention and in the mean pooling.
* :class:`LTL2ActionGNN`, the relational GCN of LTL2Action over the formula's syntax tree
  (see :mod:`hytl_sb3.ltl2action`).

Within one task a batch holds only a handful of distinct formulas, so :func:`encode_unique_rows`
encodes each distinct row once and gathers the result back (exact: same outputs, same gradients).
:class:`HybridFeaturesExtractor` concatenates the robot state, the formula features and the
current waypoint into the features every head of the policy sees.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

#: Token id of padding in the ``"ltl"`` observation.
PAD_TOKEN = 0


def unique_rows(tokens: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """Distinct rows of a 2-d integer tensor and the inverse map (``rows[inverse] == tokens``).

    Same result as ``th.unique(tokens, dim=0, return_inverse=True)``, whose CPU kernel loops over
    rows (13 ms for 2048 × 32 tokens, more than the whole encoder on the distinct rows): rows are
    hashed to one int64 each, the 1-d ``th.unique`` runs on the hashes, and the result is checked
    exactly, falling back to ``th.unique(dim=0)`` on a hash collision.
    """
    weights = _hash_weights(tokens.shape[1], tokens.device)
    hashes = (tokens.long() * weights).sum(dim=1)  # int64 arithmetic wraps around: a fine hash
    unique_hashes, inverse = th.unique(hashes, return_inverse=True)
    first = th.empty_like(unique_hashes).scatter_(0, inverse, th.arange(len(hashes), device=tokens.device))
    rows = tokens[first]
    if th.equal(rows[inverse], tokens):
        return rows, inverse
    return th.unique(tokens, dim=0, return_inverse=True)


@functools.cache
def _hash_weights(length: int, device: th.device) -> th.Tensor:
    """Fixed random int64 weights of the row hash (fixed: the same rows always come out in the
    same order, so runs and reloaded models are reproducible)."""
    generator = th.Generator().manual_seed(20_240_501)
    return th.randint(-(2**62), 2**62, (length,), generator=generator, dtype=th.int64).to(device)


def encode_unique_rows(encoder: Callable[[th.Tensor], th.Tensor], tokens: th.Tensor) -> th.Tensor:
    """Encode each distinct token row once and gather the features back to every row.

    ``encoder(tokens)[i]`` depends on row ``i`` only, so encoding the ``U`` distinct rows and
    indexing with the inverse map gives exactly the plain result; autograd's backward of the
    gather sums the gradients of duplicate rows into their unique row, which is what the plain
    computation accumulates into the shared weights.

    :param encoder: maps a ``(N, M)`` long tensor of token rows to ``(N, D)`` features
    :param tokens: ``(B, M)`` long tensor of token ids
    :return: ``(B, D)`` features, equal to ``encoder(tokens)``
    """
    rows, inverse = unique_rows(tokens)
    return encoder(rows)[inverse]


def sinusoidal_positions(max_len: int, d_model: int) -> th.Tensor:
    """Frequency-based positional embedding ``E_pos`` of "Attention is all you need".

    :param max_len: number of positions ``M``
    :param d_model: embedding width ``D`` (even)
    :return: ``(M, D)`` tensor with ``sin`` on even and ``cos`` on odd channels
    """
    position = th.arange(max_len, dtype=th.float32).unsqueeze(1)
    frequency = th.exp(th.arange(0, d_model, 2, dtype=th.float32) * (-math.log(10_000.0) / d_model))
    table = th.zeros(max_len, d_model)
    table[:, 0::2] = th.sin(position * frequency)
    table[:, 1::2] = th.cos(position * frequency)
    return table


class PreLNEncoderBlock(nn.Module):
    """One pre-LayerNorm Transformer encoder block.

    ``X' = MSA(LN(X)) + X`` then ``Y = MLP(LN(X')) + X'`` (paper, task representation equations).
    The attention weights of the last forward pass are kept in :attr:`last_attention` when
    :attr:`record_attention` is set (used by AttCAT explanations).

    :param d_model: token feature width
    :param n_heads: attention heads
    :param dim_feedforward: hidden width of the block's MLP
    :param activation_fn: activation of the block's MLP
    """

    def __init__(
        self, d_model: int, n_heads: int, dim_feedforward: int, activation_fn: type[nn.Module] = nn.GELU
    ) -> None:
        super().__init__()
        self.attention_norm = nn.LayerNorm(d_model)
        self.attention = nn.MultiheadAttention(d_model, n_heads, batch_first=True)
        self.mlp_norm = nn.LayerNorm(d_model)
        self.mlp = nn.Sequential(
            nn.Linear(d_model, dim_feedforward), activation_fn(), nn.Linear(dim_feedforward, d_model)
        )
        self.record_attention = False
        self.last_attention: th.Tensor | None = None

    def forward(self, tokens: th.Tensor, pad_mask: th.Tensor) -> th.Tensor:
        """Apply the block.

        :param tokens: ``(N, M, D)`` token features
        :param pad_mask: ``(N, M)`` bool, True at pad positions (never attended to)
        :return: ``(N, M, D)`` token features
        """
        normed = self.attention_norm(tokens)
        attended, weights = self.attention(
            normed,
            normed,
            normed,
            key_padding_mask=pad_mask,
            need_weights=self.record_attention,
            average_attn_weights=False,
        )
        if self.record_attention:
            self.last_attention = weights
        tokens = tokens + attended
        return tokens + self.mlp(self.mlp_norm(tokens))


class LTLTransformer(nn.Module):
    """HyTL's LTL Transformer: token rows in, one feature vector per row out.

    ``X_0 = X_E + E_pos``; ``L`` :class:`PreLNEncoderBlock`; ``Y = LN(X_L)``; masked mean over
    the non-pad positions. Unlike HyTL's released code (post-LN, no positions, no pad mask,
    mean over pads), this follows the paper's equations.

    :param vocab_size: number of token ids ``V`` (ids ``0..V-1``, ``0`` = pad)
    :param max_len: length ``M`` of a token row
    :param d_model: embedding width
    :param n_heads: attention heads
    :param n_layers: encoder blocks ``L``
    :param dim_feedforward: hidden width of each block's MLP
    """

    def __init__(
        self,
        vocab_size: int,
        max_len: int,
        d_model: int = 64,
        n_heads: int = 8,
        n_layers: int = 4,
        dim_feedforward: int = 256,
    ) -> None:
        super().__init__()
        self.output_dim = d_model
        self.token_embedding = nn.Embedding(vocab_size, d_model, padding_idx=PAD_TOKEN)
        self.register_buffer("positions", sinusoidal_positions(max_len, d_model), persistent=False)
        self.blocks = nn.ModuleList(
            PreLNEncoderBlock(d_model, n_heads, dim_feedforward) for _ in range(n_layers)
        )
        self.final_norm = nn.LayerNorm(d_model)

    def token_features(self, tokens: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Per-token output ``Y`` and the pad mask.

        :param tokens: ``(N, M)`` long token ids
        :return: ``(N, M, D)`` features and ``(N, M)`` bool pad mask
        """
        pad_mask = tokens == PAD_TOKEN
        # A row of pads only (never produced by the envs) would make attention undefined (NaN):
        # let its first position attend so the row encodes to a finite constant.
        pad_mask[:, 0] &= ~pad_mask.all(dim=1)
        features = self.token_embedding(tokens) + self.positions[: tokens.shape[1]]
        for block in self.blocks:
            features = block(features, pad_mask)
        return self.final_norm(features), pad_mask

    def forward(self, tokens: th.Tensor) -> th.Tensor:
        """Encode token rows.

        :param tokens: ``(N, M)`` long token ids
        :return: ``(N, D)`` masked mean of the final token features
        """
        features, pad_mask = self.token_features(tokens)
        keep = (~pad_mask).unsqueeze(-1).to(features.dtype)
        return (features * keep).sum(dim=1) / keep.sum(dim=1)


class HybridFeaturesExtractor(BaseFeaturesExtractor):
    """Features for every level of the hybrid policy: robot state, formula and waypoint.

    Output: ``[state, φ_θ(ltl), waypoint, waypoint − eef]`` where each part is present when its
    key is in the observation space and (for the formula) an encoder is chosen. One instance is
    shared by the actor and the critic (see :class:`hytl_sb3.hybrid_sac.policies.HybridSACPolicy`),
    so the formula encoder is trained by both losses.

    :param observation_space: Dict space with ``"state"``, optionally ``"ltl"`` and ``"waypoint"``
    :param ltl_encoder: ``"transformer"``, ``"ltl2action"`` or ``None`` (formula not seen)
    :param ltl_encoder_kwargs: keyword arguments of the encoder class
    :param unique_rows: encode each distinct token row once per batch (exact, much faster)
    :param eef_slice: positions of the end-effector coordinates in ``"state"``
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        ltl_encoder: str | None = "transformer",
        ltl_encoder_kwargs: dict[str, Any] | None = None,
        unique_rows: bool = True,
        eef_slice: Sequence[int] = (0, 3),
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
                from hytl_sb3.ltl2action import LTL2ActionGNN

                encoder = LTL2ActionGNN(vocab_size, **kwargs)
            else:
                raise ValueError(
                    f"unknown ltl_encoder {ltl_encoder!r}: use 'transformer', 'ltl2action' or None"
                )
            features_dim += encoder.output_dim
        has_waypoint = "waypoint" in observation_space.spaces
        if has_waypoint:
            features_dim += 6
        super().__init__(observation_space, features_dim)
        self.ltl_encoder = encoder
        self.has_waypoint = has_waypoint
        self.unique_rows = unique_rows
        self.eef_slice = tuple(eef_slice)

    def encode_formula(self, ltl: th.Tensor) -> th.Tensor:
        """Formula features ``φ_θ`` of a batch of token rows (float or int tensor of ids)."""
        assert self.ltl_encoder is not None
        tokens = ltl.long()  # Box ints reach the extractor as floats (pitfalls.md)
        if self.unique_rows:
            return encode_unique_rows(self.ltl_encoder, tokens)
        return self.ltl_encoder(tokens)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        state = observations["state"].flatten(start_dim=1).float()
        parts = [state]
        if self.ltl_encoder is not None:
            parts.append(self.encode_formula(observations["ltl"]))
        if self.has_waypoint:
            waypoint = observations["waypoint"].float()
            parts += [waypoint, waypoint - state[:, self.eef_slice[0] : self.eef_slice[1]]]
        return th.cat(parts, dim=1)
