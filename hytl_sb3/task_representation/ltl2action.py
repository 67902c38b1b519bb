"""LTL2Action's formula encoder: a relational GCN over the syntax tree, in plain PyTorch (no DGL).

Vaezipoor et al., "LTL2Action" (ICML 2021), as in its released code: node features are
one-hot over operators and propositions, a Linear layer maps them to 32 dims, one
weight-shared relational graph convolution with four edge types (self, unary argument, binary
left, binary right; edges run child → parent) is applied 8 times to ``[h, h_0]`` with tanh, and
the root's features go through a final Linear 32 → 32.

The syntax tree is rebuilt from the prefix-order token ids and each token's arity (0 for
propositions and constants, 1 for ``not/next/eventually/always``, 2 for ``and/or/until``):
in prefix order the root is position 0 and an operator's children follow it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th
from torch import nn

from hytl_envs.ltl import PAD

#: Edge types of the relational graph convolution.
SELF_EDGE, UNARY_EDGE, LEFT_EDGE, RIGHT_EDGE = range(4)


def syntax_tree_edges(tokens: Sequence[int], token_arity: Sequence[int]) -> list[tuple[int, int, int]]:
    """Child → parent edges of a prefix-order token row.

    :param tokens: token ids in prefix order, pads (:data:`hytl_envs.ltl.PAD`) at the end
    :param token_arity: arity of every token id
    :return: ``(edge_type, child_position, parent_position)`` triples, self edges included
    """
    length = next((i for i, t in enumerate(tokens) if t == PAD), len(tokens))
    edges = [(SELF_EDGE, i, i) for i in range(length)]

    def subtree_end(position: int) -> int:
        """Position after the subtree rooted at ``position``, adding its edges on the way."""
        if position >= length:
            return position  # truncated row: missing operands are left out
        arity = token_arity[tokens[position]]
        child = position + 1
        for operand in range(arity):
            if child >= length:
                break
            edge_type = UNARY_EDGE if arity == 1 else (LEFT_EDGE if operand == 0 else RIGHT_EDGE)
            edges.append((edge_type, child, position))
            child = subtree_end(child)
        return child

    subtree_end(0)
    return edges


class LTL2ActionGNN(nn.Module):
    """Relational GCN encoder of LTL2Action (see the module docstring).

    :param vocab_size: number of token ids ``V``
    :param token_arity: arity of every token id (length ``V``): the env's
        :attr:`hytl_envs.ltl.Vocabulary.arities`
    :param hidden_dim: node feature width (32 in LTL2Action)
    :param n_message_passing: times the weight-shared convolution is applied (8)
    :param output_dim: width of the root readout (32)
    """

    def __init__(
        self,
        vocab_size: int,
        token_arity: Sequence[int] | None = None,
        hidden_dim: int = 32,
        n_message_passing: int = 8,
        output_dim: int = 32,
    ) -> None:
        super().__init__()
        if token_arity is None:
            raise ValueError("LTL2ActionGNN needs token_arity (the arity of every token id)")
        if len(token_arity) != vocab_size:
            raise ValueError(f"token_arity has {len(token_arity)} entries for {vocab_size} token ids")
        self.token_arity = [int(a) for a in token_arity]
        self.output_dim = output_dim
        self.n_message_passing = n_message_passing
        self.node_embedding = nn.Embedding(vocab_size, hidden_dim)  # == Linear on the one-hot features
        # One weight matrix per edge type on [h, h_0], shared across the message-passing steps.
        self.relation_weights = nn.Parameter(th.empty(4, 2 * hidden_dim, hidden_dim))
        nn.init.xavier_uniform_(self.relation_weights)
        self.relation_bias = nn.Parameter(th.zeros(hidden_dim))
        self.readout = nn.Linear(hidden_dim, output_dim)
        self._edge_cache: dict[bytes, list[tuple[int, int, int]]] = {}

    def adjacency(self, tokens: th.Tensor) -> th.Tensor:
        """``(4, N, M, M)`` adjacency, ``A[r, n, parent, child] = 1`` for every edge of type ``r``."""
        rows = tokens.cpu().numpy().astype(np.int64)
        n_rows, length = rows.shape
        adjacency = th.zeros(4, n_rows, length, length)
        for row_index, row in enumerate(rows):
            key = row.tobytes()
            if key not in self._edge_cache:
                self._edge_cache[key] = syntax_tree_edges(row.tolist(), self.token_arity)
            for edge_type, child, parent in self._edge_cache[key]:
                adjacency[edge_type, row_index, parent, child] = 1.0
        return adjacency.to(tokens.device)

    def forward(self, tokens: th.Tensor) -> th.Tensor:
        """Encode token rows.

        :param tokens: ``(N, M)`` long token ids in prefix order
        :return: ``(N, output_dim)`` features of each row's root node
        """
        adjacency = self.adjacency(tokens)
        initial = self.node_embedding(tokens)
        hidden = initial
        for _ in range(self.n_message_passing):
            joint = th.cat([hidden, initial], dim=-1)  # (N, M, 2H)
            messages = th.einsum("nmi,rih->rnmh", joint, self.relation_weights)
            hidden = th.tanh(th.einsum("rnpc,rnch->nph", adjacency, messages) + self.relation_bias)
        return self.readout(hidden[:, 0])
