"""The observation features extractor of the hybrid policy: robot state, formula and waypoint.

In inference the extractor keeps the formula encodings it computed (:class:`HybridFeaturesExtractor`,
``formula_cache_size``): the progressed formula changes only a few times per episode, and
re-encoding it dominated the time of ``predict`` (``docs/performance.md``).
"""

from __future__ import annotations

import math
from collections import OrderedDict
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
#: Observation key of the share of the waypoint plan reached (with potential-based guidance).
WAYPOINT_PROGRESS_KEY = "waypoint_progress"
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
    :param formula_cache_size: in inference, how many encoded batches of token rows to keep
        (least recently used dropped first); ``0`` disables the cache. Also settable afterwards
        as :attr:`formula_cache_size`.

    **Formula cache.** In evaluation mode with gradients disabled (SB3's ``predict``, which calls
    ``set_training_mode(False)`` and runs under ``th.no_grad()``) the encoder's output for a batch
    of token rows (the distinct rows with ``unique_rows``) is kept, keyed by the exact tokens, and
    reused while they do not change: the output is bit-identical, since it is the one the same
    call computed before. It is never used in training mode or with gradients enabled (training
    and AttCAT's gradients are computed as without it). It is dropped when weights may change:
    on entering training mode (``train()``, ``set_training_mode(True)``, which ``HybridSAC.train``
    calls before its optimizer steps), after ``load_state_dict`` (SB3's ``set_parameters`` and
    ``load``), and whenever an encoder parameter or buffer was modified in place or replaced
    since it was filled (each tensor's version counter and storage); weights changed through
    ``tensor.data`` leave no trace there: call :meth:`clear_formula_cache` after such a change.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        ltl_encoder: str | None = "transformer",
        ltl_encoder_kwargs: dict[str, Any] | None = None,
        unique_rows: bool = True,
        eef_slice: Sequence[int] | None = None,
        formula_cache_size: int = 64,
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
        has_progress = WAYPOINT_PROGRESS_KEY in observation_space.spaces
        features_dim += int(has_progress)
        super().__init__(observation_space, features_dim)
        self.ltl_encoder = encoder
        self.has_waypoint = has_waypoint
        self.has_progress = has_progress
        self.unique_rows = unique_rows
        self.eef_slice = (EEF_POS.start, EEF_POS.stop) if eef_slice is None else tuple(eef_slice)
        self._formula_cache: OrderedDict[tuple[tuple[int, ...], bytes], th.Tensor] = OrderedDict()
        self._cached_weights: tuple[tuple[int, int], ...] = ()
        self.formula_cache_size = formula_cache_size
        self.register_load_state_dict_post_hook(_clear_cache_after_load)

    @property
    def formula_cache_size(self) -> int:
        """Encoded batches of token rows kept in inference (``0``: no cache)."""
        return self._formula_cache_size

    @formula_cache_size.setter
    def formula_cache_size(self, size: int) -> None:
        if size < 0:
            raise ValueError(f"formula_cache_size must be >= 0, got {size}")
        self._formula_cache_size = int(size)
        while len(self._formula_cache) > size:
            self._formula_cache.popitem(last=False)

    def clear_formula_cache(self) -> None:
        """Drop the kept formula encodings."""
        self._formula_cache.clear()

    def train(self, mode: bool = True) -> HybridFeaturesExtractor:
        """``nn.Module.train``: the same flags set on the same modules, in less time.

        SB3's ``predict`` calls ``set_training_mode(False)`` on every call, and ``nn.Module.train``
        walks the encoder's 40 modules through ``children()`` and ``Module.__setattr__`` (a fifth
        of a ``predict`` of the ``hytl`` preset); :func:`_set_training_flags` walks them directly.
        Entering training mode drops the formula cache (weights change only there).
        """
        if not isinstance(mode, bool):
            raise ValueError("training mode is expected to be boolean")
        if mode:
            self.clear_formula_cache()
        _set_training_flags(self, mode)
        return self

    def _weights_fingerprint(self) -> tuple[tuple[int, int], ...]:
        """Storage and in-place version counter of every encoder tensor: changes when one is updated."""
        assert self.ltl_encoder is not None
        return tuple((tensor.data_ptr(), tensor._version) for tensor in _module_tensors(self.ltl_encoder))

    def _encode_cached(self, tokens: th.Tensor) -> th.Tensor:
        """``ltl_encoder(tokens)``, computed once per distinct ``tokens`` while the weights stay."""
        assert self.ltl_encoder is not None
        weights = self._weights_fingerprint()
        if weights != self._cached_weights:
            self.clear_formula_cache()
            self._cached_weights = weights
        key = (tuple(tokens.shape), tokens.cpu().numpy().tobytes())
        encoded = self._formula_cache.get(key)
        if encoded is None:
            encoded = self.ltl_encoder(tokens)
            self._formula_cache[key] = encoded
            if len(self._formula_cache) > self.formula_cache_size:
                self._formula_cache.popitem(last=False)
        else:
            self._formula_cache.move_to_end(key)
        return encoded.clone()  # the caller may modify its result in place; the cache must not change

    def encode_formula(self, ltl: th.Tensor) -> th.Tensor:
        """Formula features ``φ_θ`` of a batch of token rows (float or int tensor of ids)."""
        assert self.ltl_encoder is not None
        tokens = ltl.long()  # preprocess_obs (SB3) turns the Box's int16 ids into floats
        use_cache = self.formula_cache_size > 0 and not self.training and not th.is_grad_enabled()
        encoder = self._encode_cached if use_cache else self.ltl_encoder
        if self.unique_rows:
            return encode_unique_rows(encoder, tokens)
        return encoder(tokens)

    def waypoint_columns(self) -> th.Tensor:
        """``(features_dim,)`` mask of the feature columns that come from the waypoint plan.

        True at the waypoint, its offset from the end effector and the share of the plan reached
        (where present): the columns a network must not read to ignore the plan.
        """
        mask = th.zeros(self.features_dim, dtype=th.bool)
        width = 2 * WAYPOINT_DIM * int(self.has_waypoint) + int(self.has_progress)
        if width:
            mask[self.features_dim - width :] = True
        return mask

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        state = observations["state"].flatten(start_dim=1).float()
        parts = [state]
        if self.ltl_encoder is not None:
            parts.append(self.encode_formula(observations["ltl"]))
        if self.has_waypoint:
            waypoint = observations[WAYPOINT_KEY].float()
            parts += [waypoint, waypoint - state[:, self.eef_slice[0] : self.eef_slice[1]]]
        if self.has_progress:
            parts.append(observations[WAYPOINT_PROGRESS_KEY].float().reshape(len(state), 1))
        return th.cat(parts, dim=1)


def _submodules(module: nn.Module) -> list[nn.Module]:
    """``module`` and every module below it, read from the live ``_modules`` tables (a replaced
    submodule is seen at once); with repeats where a module is shared, which the callers allow."""
    found, pending = [], [module]
    while pending:
        current = pending.pop()
        found.append(current)
        pending.extend(child for child in current._modules.values() if child is not None)
    return found


def _module_tensors(module: nn.Module) -> list[th.Tensor]:
    """Every parameter and buffer of ``module`` and its submodules (``parameters()`` and
    ``buffers()`` without their name bookkeeping: one pass over the live tables)."""
    return [
        tensor
        for current in _submodules(module)
        for table in (current._parameters, current._buffers)
        for tensor in table.values()
        if tensor is not None
    ]


def _set_training_flags(module: nn.Module, mode: bool) -> None:
    """Set ``training`` on ``module`` and below it exactly as ``module.train(mode)`` does.

    A submodule that overrides ``train`` or ``__setattr__`` gets its own ``train(mode)``; every
    other one has its flag written directly, which is what ``nn.Module.__setattr__`` ends in for a
    plain attribute.
    """
    module.__dict__["training"] = mode
    for child in module._modules.values():
        if child is None:
            continue
        if type(child).train is nn.Module.train and type(child).__setattr__ is nn.Module.__setattr__:
            _set_training_flags(child, mode)
        else:
            child.train(mode)


def _clear_cache_after_load(module: nn.Module, incompatible_keys: object) -> None:
    """Load-state-dict post hook of :class:`HybridFeaturesExtractor`: loaded weights, no cache."""
    assert isinstance(module, HybridFeaturesExtractor)
    module.clear_formula_cache()
