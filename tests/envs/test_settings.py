"""The numeric constructor arguments of every registered HyTL env are checked before robosuite builds."""

from __future__ import annotations

import inspect
import math
import re

import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator

from hytl_envs.env import HyTLEnv
from hytl_envs.registration import ENV_IDS

REAL_SETTINGS = ("reward_phi", "affordance_penalty", "control_freq")
COUNT_SETTINGS = ("horizon", "max_len")
NOT_FINITE = (math.nan, math.inf, -math.inf, np.float32("nan"))
NOT_REAL = ("1.0", 1 + 0j, None, True)
NOT_COUNTS = (0, -5, 2.5, 150.0, True, "150", math.nan, None)


class NotBuilt:
    """Stands in for a task's robosuite model: a check that ran after the build would fail here."""

    def __init__(self, **kwargs) -> None:
        raise AssertionError("the robosuite model was built before the settings were checked")


@pytest.fixture(params=sorted(ENV_IDS))
def env_class(request, monkeypatch) -> type[HyTLEnv]:
    env_class = load_env_creator(ENV_IDS[request.param])
    monkeypatch.setattr(env_class, "model_class", NotBuilt)
    return env_class


def test_every_float_setting_is_checked() -> None:
    """The lists above cover every float- and int-valued argument of the constructor."""
    annotations = HyTLEnv.__init__.__annotations__
    assert {name for name, kind in annotations.items() if kind == "float"} == set(REAL_SETTINGS)
    assert {name for name, kind in annotations.items() if kind == "int"} == set(COUNT_SETTINGS)


@pytest.mark.parametrize("name", REAL_SETTINGS)
@pytest.mark.parametrize("value", NOT_FINITE + NOT_REAL)
def test_a_real_setting_must_be_a_finite_number(env_class, name, value) -> None:
    with pytest.raises(
        ValueError, match=f"^{name} must be a finite real number, got {re.escape(repr(value))}$"
    ):
        env_class(**{name: value})


@pytest.mark.parametrize("value", [0, -10.0])
def test_control_freq_must_be_above_zero(env_class, value) -> None:
    with pytest.raises(ValueError, match=f"^control_freq must be above 0, got {re.escape(repr(value))}$"):
        env_class(control_freq=value)


@pytest.mark.parametrize("name", COUNT_SETTINGS)
@pytest.mark.parametrize("value", NOT_COUNTS)
def test_a_count_setting_must_be_a_positive_integer(env_class, name, value) -> None:
    with pytest.raises(
        ValueError, match=f"^{name} must be a positive integer, got {re.escape(repr(value))}$"
    ):
        env_class(**{name: value})


@pytest.mark.parametrize(
    ("render_size", "match"),
    [
        ((0, 64), r"^render_size\[0\] must be a positive integer, got 0$"),
        ((64, 6.4), r"^render_size\[1\] must be a positive integer, got 6.4$"),
        ((64,), r"^render_size must be a \(height, width\) pair, got \(64,\)$"),
        (64, r"^render_size must be a \(height, width\) pair, got 64$"),
    ],
)
def test_render_size_must_be_two_pixel_counts(env_class, render_size, match) -> None:
    with pytest.raises(ValueError, match=match):
        env_class(render_size=render_size)


def test_valid_numbers_of_any_numeric_type_reach_the_model(env_class) -> None:
    """numpy scalars and ints for floats pass the checks: the model is then built (and refused here)."""
    with pytest.raises(AssertionError, match="robosuite model was built"):
        env_class(
            reward_phi=np.float32(0.5),
            affordance_penalty=0,
            control_freq=np.int64(20),
            horizon=np.int64(100),
            max_len=16,
            render_size=np.array([32, 48]),
            terminate_on_success=np.bool_(True),
            seed=np.int64(3),
            action_space="flat",
        )


#: A wrongly typed value of every constructor argument, and its one-line refusal.
WRONG_TYPES = {
    "ltl": (5, "ltl must be infix text, a Formula or None, got 5"),
    "reward_phi": ("abc", "reward_phi must be a finite real number, got 'abc'"),
    "terminate_on_success": ("maybe", "terminate_on_success must be True or False, got 'maybe'"),
    "time_feature": ("yes", "time_feature must be True or False, got 'yes'"),
    "control_freq": ("10", "control_freq must be a finite real number, got '10'"),
    "horizon": ("150", "horizon must be a positive integer, got '150'"),
    "robot": (7, "robot must be text (a str), got 7"),
    "seed": ("0", "seed must be None or a non-negative integer, got '0'"),
    "render_mode": ("human", "render_mode must be one of None, 'rgb_array', got 'human'"),
    "max_len": (32.0, "max_len must be a positive integer, got 32.0"),
    "affordance_penalty": (None, "affordance_penalty must be a finite real number, got None"),
    "render_camera": (None, "render_camera must be text (a str), got None"),
    "render_size": ("big", "render_size must be a (height, width) pair, got 'big'"),
    "fast": (1, "fast must be True or False, got 1"),
    "action_space": ("box", "action_space must be one of 'hybrid', 'flat', got 'box'"),
}


def test_every_argument_is_checked_by_type(env_class) -> None:
    """One line naming the argument, what it must be and the value, before robosuite builds."""
    assert set(WRONG_TYPES) == set(inspect.signature(HyTLEnv.__init__).parameters) - {"self"}
    for name, (value, message) in WRONG_TYPES.items():
        with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
            env_class(**{name: value})


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("terminate_on_success", "true"),
        ("terminate_on_success", 0),
        ("fast", None),
        ("seed", -1),
        ("seed", True),
        ("seed", 1.5),
        ("render_mode", np.str_("human")),
        ("action_space", "Flat"),
    ],
)
def test_flags_seeds_and_choices_take_their_type_only(env_class, name, value) -> None:
    with pytest.raises(ValueError, match=f"^{name} must be .*, got {re.escape(repr(value))}$"):
        env_class(**{name: value})


def test_a_formula_at_the_depth_limit_is_checked_like_any_other(env_class) -> None:
    """The deepest formula the LTL layer builds is checked without recursing out of the stack."""
    from hytl_envs.ltl import MAX_DEPTH, Eventually, Prop, Until

    proposition = Prop(env_class.task.propositions[0])
    deepest = proposition
    for _ in range(MAX_DEPTH):
        deepest = Until(proposition, deepest) if deepest.op == "eventually" else Eventually(deepest)
    assert deepest.depth == MAX_DEPTH
    with pytest.raises(ValueError, match="tokens, more than max_len=32"):
        env_class(ltl=deepest)
    with pytest.raises(AssertionError, match="robosuite model was built"):
        env_class(ltl=deepest, max_len=2 * MAX_DEPTH)
    with pytest.raises(ValueError, match=f"deeper than {MAX_DEPTH} levels"):
        Eventually(deepest)


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_env_kwarg_names_are_checked_against_the_constructor_before_any_build(env_id, monkeypatch) -> None:
    from hytl_envs.registration import check_env_kwargs, env_kwarg_names

    monkeypatch.setattr(load_env_creator(ENV_IDS[env_id]), "model_class", NotBuilt)
    names = env_kwarg_names(env_id)
    assert names[:2] == ("ltl", "reward_phi") and {"render_size", "max_episode_steps"} <= set(names)
    check_env_kwargs(env_id, {"ltl": "x", "horizon": 1, "disable_env_checker": True})  # names only
    with pytest.raises(ValueError) as error:
        check_env_kwargs(env_id, {"ltll": "x", "horizon": 1})
    assert str(error.value) == f"{env_id} takes no argument 'ltll'; valid: {', '.join(names)}"
    with pytest.raises(ValueError, match="unknown env id"):
        check_env_kwargs("HyTL-Lfit-v0", {})
