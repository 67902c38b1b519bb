"""Tests of the formula encoders: the LTL Transformer, unique-row batching and LTL2Action's R-GCN."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from hytl_envs.ltl import Vocabulary, parse
from hytl_sb3.task_representation import (
    LEFT_EDGE,
    RIGHT_EDGE,
    SELF_EDGE,
    UNARY_EDGE,
    HybridFeaturesExtractor,
    LTL2ActionGNN,
    LTLTransformer,
    encode_unique_rows,
    syntax_tree_edges,
    unique_rows,
)

VOCABULARY = Vocabulary(("a", "b"))
VOCAB = len(VOCABULARY)
TOKEN_ARITY = list(VOCABULARY.arities)


def rows(*formulas: str, length: int = 12) -> th.Tensor:
    """Token rows of infix formulas, padded to ``length``."""
    return th.tensor(np.stack([VOCABULARY.encode(parse(formula), length) for formula in formulas])).long()


def test_transformer_defaults_follow_the_paper() -> None:
    encoder = LTLTransformer(VOCAB, 32)
    assert encoder.output_dim == 64 and len(encoder.blocks) == 4
    block = encoder.blocks[0]
    assert block.attention.num_heads == 8 and block.mlp[0].out_features == 256


def test_transformer_ignores_pad_positions() -> None:
    th.manual_seed(0)
    encoder = LTLTransformer(VOCAB, 12, d_model=16, n_heads=2, n_layers=2, dim_feedforward=32)
    tokens = rows("F(a & F b)", "F a")
    before = encoder(tokens)
    with th.no_grad():  # whatever the pad embedding is, pads are masked in attention and pooling
        encoder.token_embedding.weight[0] = 5.0
    assert th.allclose(encoder(tokens), before, atol=1e-6)
    assert not th.allclose(before[0], before[1])


def test_transformer_uses_token_order() -> None:
    th.manual_seed(0)
    encoder = LTLTransformer(VOCAB, 12, d_model=16, n_heads=2, n_layers=1, dim_feedforward=32)
    features = encoder(rows("a U b", "b U a"))  # a U b vs b U a
    assert not th.allclose(features[0], features[1], atol=1e-4)


def test_unique_row_batching_equals_plain_outputs_and_gradients() -> None:
    th.manual_seed(0)
    encoder = LTLTransformer(VOCAB, 12, d_model=16, n_heads=2, n_layers=2, dim_feedforward=32)
    tokens = rows(*["F a", "F b", "F(a & F b)"] * 20)[th.randperm(60)]
    weights = th.randn(60, 16)

    plain = encoder(tokens)
    (plain * weights).sum().backward()
    plain_grads = [p.grad.clone() for p in encoder.parameters()]
    encoder.zero_grad()

    unique = encode_unique_rows(encoder, tokens)
    (unique * weights).sum().backward()
    assert th.allclose(unique, plain, atol=1e-6)
    for grad, plain_grad in zip([p.grad for p in encoder.parameters()], plain_grads, strict=True):
        assert th.allclose(grad, plain_grad, atol=1e-5)


def test_extractor_concatenates_state_formula_and_waypoint() -> None:
    space = spaces.Dict(
        {
            "state": spaces.Box(-np.inf, np.inf, (10,), np.float32),
            "ltl": spaces.Box(0, VOCAB - 1, (12,), np.int16),
            "waypoint": spaces.Box(-np.inf, np.inf, (3,), np.float32),
        }
    )
    extractor = HybridFeaturesExtractor(
        space, ltl_encoder_kwargs={"d_model": 16, "n_heads": 2, "n_layers": 1}
    )
    assert extractor.features_dim == 10 + 16 + 6
    state = th.randn(4, 10)
    waypoint = th.randn(4, 3)
    features = extractor({"state": state, "ltl": rows(*["F a"] * 4).float(), "waypoint": waypoint})
    assert th.equal(features[:, :10], state)
    assert th.allclose(features[:, -3:], waypoint - state[:, :3])
    blind = HybridFeaturesExtractor(space, ltl_encoder=None)
    assert blind.features_dim == 16 and blind.ltl_encoder is None


def test_syntax_tree_of_prefix_tokens() -> None:
    # F (a & F b): eventually(0) -> and(1) -> a(2), eventually(3) -> b(4)
    edges = set(syntax_tree_edges(rows("F(a & F b)", length=7)[0].tolist(), TOKEN_ARITY))
    assert edges == {
        *((SELF_EDGE, i, i) for i in range(5)),
        (UNARY_EDGE, 1, 0),
        (LEFT_EDGE, 2, 1),
        (RIGHT_EDGE, 3, 1),
        (UNARY_EDGE, 4, 3),
    }


def test_ltl2action_encodes_tree_structure() -> None:
    th.manual_seed(0)
    gnn = LTL2ActionGNN(VOCAB, TOKEN_ARITY)
    features = gnn(rows("a U b", "b U a", "F a"))
    assert features.shape == (3, 32)
    assert not th.allclose(features[0], features[1], atol=1e-4)  # left and right edges differ
    features.sum().backward()
    assert gnn.relation_weights.grad is not None and gnn.relation_weights.grad.abs().sum() > 0


def test_ltl2action_needs_arities() -> None:
    with pytest.raises(ValueError, match="token_arity"):
        LTL2ActionGNN(VOCAB)


def test_unique_rows_matches_torch_unique() -> None:
    tokens = rows(*["F a", "F b", "F(a & F b)", "a U b"] * 50)[th.randperm(200)]
    distinct, inverse = unique_rows(tokens)
    assert th.equal(distinct[inverse], tokens)
    assert len(distinct) == 4 == len(th.unique(tokens, dim=0))
