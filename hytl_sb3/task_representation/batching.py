"""Unique-row batching: encode each distinct formula of a batch once.

Within one task a batch holds only a handful of distinct formulas, so :func:`encode_unique_rows`
encodes each distinct token row once and gathers the result back (exact: same outputs, same
gradients).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import torch as th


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
    if len(tokens) == 1:  # one row (a single observation's predict) is its own unique row
        return encoder(tokens)
    rows, inverse = unique_rows(tokens)
    return encoder(rows)[inverse]
