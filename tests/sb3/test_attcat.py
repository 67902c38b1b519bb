"""AttCAT: the formula by hand, the hooks against a manual forward pass, sensitivity to the model,
and ``explain_model`` on a HybridSAC model."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from hytl_sb3.analysis.attcat import attcat, attcat_from_layers, explain_model
from hytl_sb3.presets import make_model
from hytl_sb3.task_representation import LTLTransformer

#: ``F (a & F b)`` over a 12-id vocabulary, padded to 6 (pad = 0).
TOKENS = th.tensor([[3, 5, 9, 3, 10, 0]])
TINY_MODEL = {
    "net_arch": (16, 16),
    "n_waypoints": 3,
    "transformer_kwargs": {"d_model": 8, "n_heads": 2, "n_layers": 2, "dim_feedforward": 16},
}


def seeded_encoder(seed: int) -> tuple[LTLTransformer, th.Tensor]:
    """A small two-layer encoder and a readout vector, from ``seed``."""
    th.manual_seed(seed)
    encoder = LTLTransformer(vocab_size=12, max_len=6, d_model=8, n_heads=2, n_layers=2, dim_feedforward=16)
    return encoder, th.randn(8)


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
    encoder, readout = seeded_encoder(0)
    tokens = TOKENS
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
    encoder, readout = seeded_encoder(1)
    before, _ = attcat(encoder, lambda: encoder(TOKENS) @ readout)
    with th.no_grad():
        encoder.blocks[0].mlp[0].weight.add_(0.5 * th.randn_like(encoder.blocks[0].mlp[0].weight))
    after, _ = attcat(encoder, lambda: encoder(TOKENS) @ readout)
    assert np.abs(after - before).max() > 1e-4


def test_attcat_refuses_a_non_scalar_target() -> None:
    encoder = LTLTransformer(vocab_size=12, max_len=6, d_model=8, n_heads=2, n_layers=1, dim_feedforward=16)
    with pytest.raises(ValueError, match="scalar"):
        attcat(encoder, lambda: encoder(th.tensor([[3, 9, 0, 0, 0, 0]])))


@pytest.mark.parametrize("preset", ["hytl", "traps-tf-ltl"])
def test_explain_model_explains_the_chosen_primitive(preset: str, make_env) -> None:
    env = make_env()
    model = make_model(preset, env, seed=0, **TINY_MODEL)
    observation, _ = env.reset(seed=0)
    scores, tokens, primitive = explain_model(model, observation)
    assert tokens == ["eventually", "a"]  # the episode's formula, F a, without its pads
    assert scores.shape == (2, 2) and np.isfinite(scores).all()
    action, _ = model.predict(observation, deterministic=True)
    assert primitive == env.unwrapped.primitive_names[int(np.argmax(action[:5]))]  # the policy's mode


def test_explain_model_refuses_a_model_without_the_transformer(make_env) -> None:
    model = make_model("maple", make_env(), seed=0, **TINY_MODEL)
    with pytest.raises(ValueError, match="LTL Transformer"):
        explain_model(model, make_env().reset(seed=0)[0])
