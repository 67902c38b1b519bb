"""Tests of the formula cache of :class:`HybridFeaturesExtractor`: exact, inference only, invalidated."""

from __future__ import annotations

import copy
from collections.abc import Callable

import gymnasium
import numpy as np
import pytest
import torch as th
from small_models import small_model_settings

from hytl_envs.ltl import parse
from hytl_sb3 import HybridSAC
from hytl_sb3.presets import make_model
from hytl_sb3.task_representation import HybridFeaturesExtractor

pytestmark = pytest.mark.usefixtures("one_torch_thread")

#: Small networks, short warm-up: a few hundred steps train the model.
SMALL = small_model_settings(n_waypoints=2, low_level_steps_per_gradient_step=None)
FORMULAS = ("F a", "F b", "F(a & F b)", "true")


def count_calls(module: th.nn.Module) -> list[int]:
    """A one-item list counting the module's forward calls."""
    calls = [0]
    module.register_forward_hook(lambda *_: calls.__setitem__(0, calls[0] + 1))
    return calls


@pytest.fixture
def extractor(fake_env_class) -> HybridFeaturesExtractor:
    """An extractor with the paper-scale Transformer over the fake env's observations."""
    th.manual_seed(0)
    return HybridFeaturesExtractor(fake_env_class().observation_space)


def token_rows(env: gymnasium.Env, *formulas: str) -> th.Tensor:
    vocabulary, max_len = env.get_wrapper_attr("vocabulary"), env.get_wrapper_attr("max_len")
    return th.tensor(np.stack([vocabulary.encode(parse(formula), max_len) for formula in formulas])).float()


def observations(env: gymnasium.Env, *formulas: str) -> list[dict[str, np.ndarray]]:
    """One observation of ``env`` per formula (the env's state, the formula's tokens)."""
    observation, _ = env.reset(seed=0)
    tokens = token_rows(env, *formulas).numpy().astype(np.int16)
    return [{"state": observation["state"], "ltl": row} for row in tokens]


def predictions(model: HybridSAC, batch: list[dict[str, np.ndarray]]) -> np.ndarray:
    return np.stack([model.predict(observation, deterministic=True)[0] for observation in batch])


def test_a_cache_hit_gives_the_uncached_encoding(extractor, fake_env_class) -> None:
    ltl = token_rows(fake_env_class(), "F a", "F b", "F a", "F(a & F b)")
    calls = count_calls(extractor.ltl_encoder)
    extractor.eval()
    with th.no_grad():
        first = extractor.encode_formula(ltl)
        second = extractor.encode_formula(ltl)
        assert calls[0] == 1  # the three distinct rows, encoded once
        extractor.formula_cache_size = 0
        plain = extractor.encode_formula(ltl)
    assert calls[0] == 2
    assert th.equal(first, plain) and th.equal(second, plain)
    second += 1.0  # a caller's in-place change does not reach the cache
    extractor.formula_cache_size = 4
    with th.no_grad():
        extractor.encode_formula(ltl)
        assert th.equal(extractor.encode_formula(ltl), plain)


def test_the_cache_keeps_the_least_recently_used_batches(extractor, fake_env_class) -> None:
    env = fake_env_class()
    batches = [token_rows(env, formula) for formula in ("F a", "F b", "true")]
    calls = count_calls(extractor.ltl_encoder)
    extractor.formula_cache_size = 2
    extractor.eval()
    with th.no_grad():
        for ltl in (batches[0], batches[1], batches[0], batches[2]):  # "F b" is the least recent
            extractor.encode_formula(ltl)
        assert calls[0] == 3
        extractor.encode_formula(batches[0])
        assert calls[0] == 3
        extractor.encode_formula(batches[1])
        assert calls[0] == 4
    with pytest.raises(ValueError, match="formula_cache_size"):
        extractor.formula_cache_size = -1


def test_no_cache_in_training_mode_or_with_gradients(extractor, fake_env_class) -> None:
    ltl = token_rows(fake_env_class(), "F a", "F b")
    calls = count_calls(extractor.ltl_encoder)
    with th.no_grad():  # training mode
        extractor.encode_formula(ltl)
        extractor.encode_formula(ltl)
    assert calls[0] == 2
    extractor.eval()
    with th.no_grad():
        extractor.encode_formula(ltl)
    features = extractor.encode_formula(ltl)  # gradients enabled (AttCAT's case): encoded afresh
    assert calls[0] == 4 and features.requires_grad
    features.sum().backward()
    assert extractor.ltl_encoder.token_embedding.weight.grad is not None


def test_weight_changes_invalidate_the_cache(extractor, fake_env_class) -> None:
    ltl = token_rows(fake_env_class(), "F a", "F b")
    calls = count_calls(extractor.ltl_encoder)
    extractor.eval()

    def encode() -> th.Tensor:
        with th.no_grad():
            return extractor.encode_formula(ltl)

    def uncached() -> th.Tensor:
        size, extractor.formula_cache_size = extractor.formula_cache_size, 0
        features = encode()
        extractor.formula_cache_size = size
        return features

    before = encode()
    extractor.train()  # entering training mode drops it
    extractor.eval()
    encode()
    assert calls[0] == 2
    with th.no_grad():  # an in-place update outside training mode (a hand-written loop's step)
        extractor.ltl_encoder.final_norm.bias.add_(0.5)
    changed = encode()
    assert calls[0] == 3 and not th.allclose(changed, before) and th.equal(changed, uncached())
    other = HybridFeaturesExtractor(fake_env_class().observation_space)
    extractor.load_state_dict(other.state_dict())
    loaded = encode()
    other.eval()
    with th.no_grad():
        assert th.equal(loaded, other.encode_formula(ltl)) and th.equal(loaded, uncached())


def test_a_replaced_parameter_or_block_invalidates_the_cache(extractor, fake_env_class) -> None:
    ltl = token_rows(fake_env_class(), "F a", "F b")
    calls = count_calls(extractor.ltl_encoder)
    extractor.eval()
    with th.no_grad():
        before = extractor.encode_formula(ltl)
        extractor.encode_formula(ltl)
        assert calls[0] == 1
        norm = extractor.ltl_encoder.final_norm
        norm.bias = th.nn.Parameter(norm.bias + 0.5)  # a new tensor, not an in-place update
        assert not th.allclose(extractor.encode_formula(ltl), before) and calls[0] == 2
        blocks = extractor.ltl_encoder.blocks
        blocks[0] = type(blocks[0])(16 * 4, 8, 256)  # a new submodule
        blocks[0].eval()
        extractor.encode_formula(ltl)
        assert calls[0] == 3


def test_train_and_eval_set_the_flags_nn_module_sets(extractor) -> None:
    reference = copy.deepcopy(extractor)
    extractor.ltl_encoder.blocks[1].train(False)  # mixed flags before: train sets them all
    reference.ltl_encoder.blocks[1].train(False)
    for mode in (False, True, False):
        assert extractor.train(mode) is extractor
        th.nn.Module.train(reference, mode)
        assert [m.training for m in extractor.modules()] == [m.training for m in reference.modules()]
        assert all(m.training is mode for m in extractor.modules())
    with pytest.raises(ValueError, match="boolean"):
        extractor.train("yes")  # type: ignore[arg-type]


def test_predictions_equal_uncached_ones_across_formulas_training_and_loading(
    make_env: Callable[[], gymnasium.Env],
) -> None:
    model = make_model("hytl", make_env(), seed=0, **SMALL)
    extractor = model.policy.features_extractor
    calls = count_calls(extractor.ltl_encoder)
    batch = observations(make_env(), *FORMULAS, "F a", "true", "F b")

    def check_cached_equals_uncached() -> None:
        extractor.formula_cache_size = 64
        predictions(model, batch)
        before = calls[0]
        cached = predictions(model, batch)
        assert calls[0] == before  # every formula served from the cache
        extractor.formula_cache_size = 0
        assert np.array_equal(cached, predictions(model, batch))
        extractor.formula_cache_size = 64

    check_cached_equals_uncached()
    predictions(model, batch)  # fills the cache with the untrained weights
    untrained = predictions(model, batch)
    model.learn(60)  # collects with the cache (predict), trains without it
    assert model.num_timesteps == 60 and model._n_updates > 0
    assert not np.array_equal(predictions(model, batch), untrained)
    check_cached_equals_uncached()

    other = make_model("hytl", make_env(), seed=1, **SMALL)
    expected = predictions(other, batch)
    predictions(model, batch)
    model.set_parameters(other.get_parameters())
    assert np.array_equal(predictions(model, batch), expected)
    check_cached_equals_uncached()


def test_training_is_bit_identical_with_and_without_the_cache(make_env) -> None:
    models, encoder_calls = {}, {}
    for size in (0, 64):  # built and trained one after the other: the same global RNG stream
        model = models[size] = make_model("hytl", make_env(), seed=3, **SMALL)
        model.policy.features_extractor.formula_cache_size = size
        encoder_calls[size] = count_calls(model.policy.features_extractor.ltl_encoder)
        model.learn(80)
    assert encoder_calls[64][0] < encoder_calls[0][0]  # the cache served the rollouts' predictions
    plain, cached = (model.policy.state_dict() for model in models.values())
    assert plain.keys() == cached.keys()
    assert all(th.equal(plain[key], cached[key]) for key in plain)
    plain_buffer, cached_buffer = (model.replay_buffer for model in models.values())
    assert np.array_equal(plain_buffer.actions, cached_buffer.actions)
