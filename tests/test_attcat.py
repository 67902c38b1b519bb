"""AttCAT: the formula by hand, the hooks against a manual forward pass, sensitivity to the model."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from hytl_sb3.attcat import attcat, attcat_from_layers
from hytl_sb3.task_representation import LTLTransformer


def test_attcat_formula_by_hand() -> None:
    hidden = [th.tensor([[[1.0, 2.0], [3.0, 0.0], [9.0, 9.0]]])]
    gradients = [th.tensor([[[0.5, 1.0], [1.0, -1.0], [7.0, 7.0]]])]
    # one head; the third position is padding: its query row is ignored and its score is zero
    attention = [th.tensor([[[[0.5, 0.5, 0.0], [0.25, 0.75, 0.0], [0.9, 0.1, 0.0]]]])]
    pad_mask = th.tensor([[False, False, True]])
    scores = attcat_from_layers(hidden, gradients, attention, pad_mask)
    # received attention: (0.5 + 0.25) / 2 = 0.375 and (0.5 + 0.75) / 2 = 0.625
    # Σ_d ∇h ⊙ h: 0.5 + 2 = 2.5 and 3 − 0 = 3
    assert scores.shape == (1, 1, 3)
    assert scores[0, 0].tolist() == pytest.approx([0.375 * 2.5, 0.625 * 3.0, 0.0])


def test_attcat_hooks_match_a_manual_forward_pass() -> None:
    th.manual_seed(0)
    encoder = LTLTransformer(vocab_size=12, max_len=6, d_model=8, n_heads=2, n_layers=2, dim_feedforward=16)
    tokens = th.tensor([[3, 5, 9, 3, 10, 0]])
    readout = th.randn(8)

    scores, pad_mask = attcat(encoder, lambda: encoder(tokens) @ readout)

    pad = tokens == 0
    features = encoder.token_embedding(tokens) + encoder.positions[:6]
    hidden, attentions = [], []
    for block in encoder.blocks:
        block.record_attention = True
        features = block(features, pad)
        features.retain_grad()
        hidden.append(features)
        attentions.append(block.last_attention)
        block.record_attention = False
    final = encoder.final_norm(features)
    keep = (~pad).unsqueeze(-1).float()
    ((final * keep).sum(1) / keep.sum(1) @ readout).sum().backward()
    expected = attcat_from_layers([h.detach() for h in hidden], [h.grad for h in hidden], attentions, pad)

    assert pad_mask.tolist() == pad.tolist()
    np.testing.assert_allclose(scores, expected.detach().numpy(), rtol=1e-5, atol=1e-7)
    assert np.all(scores[:, 0, 5] == 0.0)
    assert not all(block.record_attention for block in encoder.blocks)


def test_attcat_changes_when_the_model_does() -> None:
    th.manual_seed(1)
    encoder = LTLTransformer(vocab_size=12, max_len=6, d_model=8, n_heads=2, n_layers=2, dim_feedforward=16)
    tokens = th.tensor([[3, 5, 9, 3, 10, 0]])
    readout = th.randn(8)
    before, _ = attcat(encoder, lambda: encoder(tokens) @ readout)
    with th.no_grad():
        encoder.blocks[0].mlp[0].weight.add_(0.5 * th.randn_like(encoder.blocks[0].mlp[0].weight))
    after, _ = attcat(encoder, lambda: encoder(tokens) @ readout)
    assert np.abs(after - before).max() > 1e-4


def test_attcat_refuses_a_non_scalar_target() -> None:
    encoder = LTLTransformer(vocab_size=12, max_len=6, d_model=8, n_heads=2, n_layers=1, dim_feedforward=16)
    with pytest.raises(ValueError, match="scalar"):
        attcat(encoder, lambda: encoder(th.tensor([[3, 9, 0, 0, 0, 0]])))
