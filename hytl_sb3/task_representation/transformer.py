"""HyTL's LTL Transformer (paper, Sec. "task representation").

Token embedding, frequency (sinusoidal) positional embedding, ``L`` pre-LayerNorm encoder
blocks and a final LayerNorm, with pad positions masked in attention and in the mean pooling.
"""

from __future__ import annotations

import math

import torch as th
from torch import nn

from hytl_envs.ltl import PAD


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
        self.token_embedding = nn.Embedding(vocab_size, d_model, padding_idx=PAD)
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
        pad_mask = tokens == PAD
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
