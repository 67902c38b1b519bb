"""Tests of the method presets and ``make_model``; a short run of every preset on HyTL-Lift-v0."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from small_models import small_model_settings

from hytl_sb3.presets import (
    PRESETS,
    PROFILES,
    MethodPreset,
    env_facts,
    get_preset,
    hyperparameter_types,
    make_model,
    required_env_kwargs,
    waypoint_shaping_weight,
)
from hytl_sb3.task_representation import LTL2ActionGNN, LTLTransformer

TINY = small_model_settings(learning_starts=20)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_the_six_methods_are_documented_dataclasses() -> None:
    assert list(PRESETS) == ["sac", "maple", "maple-way", "maple-ltl2action", "traps-tf-ltl", "hytl"]
    table = {name: (p.primitives, p.ltl_encoder, p.use_waypoints) for name, p in PRESETS.items()}
    assert table == {
        "sac": (("atomic",), None, False),
        "maple": (None, None, False),
        "maple-way": (None, None, True),
        "maple-ltl2action": (None, "ltl2action", False),
        "traps-tf-ltl": (None, "transformer", False),
        "hytl": (None, "transformer", True),
    }
    assert dataclasses.is_dataclass(MethodPreset) and MethodPreset.__doc__
    hytl = PRESETS["hytl"]
    assert hytl.net_arch == (256, 256)
    learner = hytl.hyperparameters
    assert (learner["learning_rate"], learner["batch_size"], learner["tau"]) == (3e-5, 1024, 1e-3)


def test_make_model_builds_each_preset_with_overrides(fake_env_class) -> None:
    for name in PRESETS:
        model = make_model(name, fake_env_class(), seed=1, **TINY)  # flattened by make_model
        extractor = model.policy.features_extractor
        assert model.batch_size == 32 and model.learning_starts == 20 and model.seed == 1
        assert model.use_waypoints == PRESETS[name].use_waypoints
        assert (model.policy.planner is not None) == PRESETS[name].use_waypoints
        encoder = {None: type(None), "transformer": LTLTransformer, "ltl2action": LTL2ActionGNN}
        assert isinstance(extractor.ltl_encoder, encoder[PRESETS[name].ltl_encoder])


def test_unknown_preset_or_field_lists_the_valid_ones(make_env) -> None:
    with pytest.raises(ValueError, match="valid presets: sac, maple"):
        get_preset("dqn")
    with pytest.raises(ValueError, match=r"valid fields: .*batch_size"):
        make_model("hytl", make_env(), batchsize=3)


def test_the_r_gcn_reads_the_token_arities_of_the_envs_vocabulary(make_env) -> None:
    env = make_env()
    model = make_model("maple-ltl2action", env, seed=0, **TINY)
    encoder = model.policy.features_extractor.ltl_encoder
    assert encoder.token_arity == list(env.unwrapped.vocabulary.arities)


def _lift_env():
    import gymnasium

    import hytl_envs  # noqa: F401  (registers the ids)

    return gymnasium.make("HyTL-Lift-v0")


@pytest.mark.parametrize("preset", list(PRESETS))
def test_short_run_of_every_preset_on_lift(preset: str) -> None:
    env = _lift_env()
    model = make_model(preset, env, seed=0, **{**TINY, "learning_starts": 8})
    model.learn(16)
    assert model.num_timesteps == 16 and model._n_updates > 0
    observation, _ = env.reset(seed=1)
    action, _ = model.predict(observation, deterministic=True)
    assert model.action_space.contains(action.astype(np.float32))
    if PRESETS[preset].primitives == ("atomic",):
        names = env_facts(model.env).primitive_names
        assert names[int(np.argmax(action[: model.num_primitives]))] == "atomic"
    env.close()


def test_a_tasks_discrete_entropy_factor_sets_the_second_phase_target(fake_env_class, make_env) -> None:
    class PegLikeEnv(fake_env_class):
        task = dataclasses.replace(
            fake_env_class.task, discrete_entropy_factor=0.375
        )  # MAPLE's Peg Insertion

    assert make_model("maple", PegLikeEnv(), seed=0, **TINY).discrete_entropy_scales == (0.97, 0.375)
    explicit = make_model("maple", PegLikeEnv(), seed=0, discrete_entropy_scales=(0.9, 0.6), **TINY)
    assert explicit.discrete_entropy_scales == (0.9, 0.6)
    # MAPLE's own scales, given explicitly, are kept on a task with its own factor.
    maples = make_model("maple", PegLikeEnv(), seed=0, discrete_entropy_scales=(0.97, 0.5), **TINY)
    assert maples.discrete_entropy_scales == (0.97, 0.5)
    assert make_model("maple", make_env(), seed=0, **TINY).discrete_entropy_scales == (0.97, 0.5)
    # the cpu profile sets its own second-phase target on every task, Peg Insertion's included
    for env in (PegLikeEnv(), make_env()):
        cpu = make_model("maple", env, profile="cpu", seed=0, **TINY)
        assert cpu.discrete_entropy_scales == (0.97, 0.25)
        cpu._n_updates = cpu.entropy_switch_steps
        assert cpu.target_entropies()[0] == pytest.approx(0.25 * np.log(5))


def test_every_hybrid_sac_argument_is_a_preset_field_passed_unchanged(fake_env_class) -> None:
    # target_update_interval and planner_baseline_window are named nowhere in the presets module.
    types = hyperparameter_types()
    assert {"target_update_interval", "planner_baseline_window", "critic_layer_norm"} <= set(types)
    assert not {"env", "policy", "num_primitives", "policy_kwargs", "use_waypoints"} & set(types)
    preset = get_preset("hytl", target_update_interval=2, planner_baseline_window=7)
    assert preset.hyperparameters["target_update_interval"] == 2
    model = make_model(preset, fake_env_class(), seed=1, **TINY)
    assert (model.target_update_interval, model.planner_baseline_window) == (2, 7)
    with pytest.raises(ValueError, match=r"unknown preset field\(s\) \['batch_sise'\].*batch_size"):
        get_preset("hytl", batch_sise=3)


def test_profiles_apply_before_the_callers_overrides() -> None:
    paper = get_preset("hytl").hyperparameters
    assert paper["batch_size"] == 1024 and paper["low_level_steps_per_gradient_step"] == 3.0
    assert paper["entropy_switch_steps"] == 200_000 and paper["learning_rate"] == 3e-5
    cpu = get_preset("hytl", "cpu")
    assert {name: cpu.hyperparameters[name] for name in PROFILES["cpu"]} == PROFILES["cpu"]
    assert cpu.use_waypoints and cpu.ltl_encoder == "transformer"  # the method is untouched
    # The waypoint fields apply to the presets that plan waypoints only: maple has none to keep
    # out of its parameter head, and is refused the field when a caller names it.
    assert get_preset("maple-way", "cpu").hyperparameters["waypoint_in_parameters"] is False
    for name in ("maple", "sac", "traps-tf-ltl", "maple-ltl2action"):
        assert "waypoint_in_parameters" not in get_preset(name, "cpu").hyperparameters, name
    assert get_preset("maple", "cpu", use_waypoints=True).hyperparameters["waypoint_in_parameters"] is False
    assert get_preset("hytl", "cpu", waypoint_in_parameters=True).hyperparameters["waypoint_in_parameters"]
    assert get_preset("hytl", "cpu", batch_size=64).hyperparameters["batch_size"] == 64
    for profile in PROFILES.values():
        assert set(profile) <= set(hyperparameter_types())
    with pytest.raises(ValueError, match="valid profiles: paper, cpu"):
        get_preset("hytl", "gpu")


def test_waypoint_guidance_weight_per_task() -> None:
    shaped = get_preset("hytl", waypoint_guidance="potential")
    weights = {
        task: waypoint_shaping_weight(shaped, task)
        for task in (
            "HyTL-Stack-v0",
            "HyTL-NutAssembly-v0",
            "HyTL-Cleanup-v0",
            "HyTL-PegInsertion-v0",
            "HyTL-Lift-v0",
        )
    }
    assert weights == {
        "HyTL-Stack-v0": 10.0,
        "HyTL-NutAssembly-v0": 5.0,
        "HyTL-Cleanup-v0": 10.0,
        "HyTL-PegInsertion-v0": 2.0,
        "HyTL-Lift-v0": 2.0,
    }
    released = get_preset("maple-way", waypoint_guidance="released")
    assert waypoint_shaping_weight(released, "HyTL-Stack-v0") == 10.0
    assert waypoint_shaping_weight(get_preset("hytl"), "HyTL-Stack-v0") == 0.0  # the paper's: none
    assert waypoint_shaping_weight(get_preset("maple", waypoint_guidance="potential"), "HyTL-Stack-v0") == 0.0
    assert waypoint_shaping_weight(get_preset("hytl", waypoint_shaping_weight=0.0), "HyTL-Stack-v0") == 0.0
    env = _lift_env()
    assert make_model("hytl", env, seed=0, **TINY).waypoint_shaping_weight == 0.0
    assert (
        make_model("hytl", env, seed=0, waypoint_guidance="released", **TINY).waypoint_shaping_weight == 2.0
    )
    assert make_model("traps-tf-ltl", env, seed=0, **TINY).waypoint_shaping_weight == 0.0
    env.close()


def test_the_cpu_profile_ends_stacks_critic_target_at_the_time_limit_and_shows_the_time() -> None:
    stack, lift = get_preset("hytl", "cpu", "HyTL-Stack-v0"), get_preset("hytl", "cpu", "HyTL-Lift-v0")
    assert stack.hyperparameters["bootstrap_time_limits"] is False
    assert "bootstrap_time_limits" not in lift.hyperparameters  # Lift keeps what was measured on it
    assert required_env_kwargs(stack, "HyTL-Stack-v0") == {"time_feature": True}
    assert required_env_kwargs(lift, "HyTL-Lift-v0") == {}
    assert required_env_kwargs(stack, "CartPole-v1") == {}  # not a HyTL id: the caller's env
    kept = get_preset("maple", "cpu", "HyTL-Stack-v0", bootstrap_time_limits=True)
    assert required_env_kwargs(kept, "HyTL-Stack-v0") == {}


def test_make_model_applies_the_profiles_task_fields_and_makes_the_env_they_need() -> None:
    import gymnasium

    import hytl_envs  # noqa: F401  (registers the ids)

    # Given the id, make_model makes the env with the time feature the profile's target needs.
    by_id = make_model("maple", "HyTL-Stack-v0", profile="cpu", seed=0, **TINY)
    assert by_id.entropy_switch_steps == 30_000 and by_id.bootstrap_time_limits is False
    assert by_id.discrete_entropy_scales == (0.97, 0.5)  # MAPLE's target after the switch
    assert by_id.env.get_attr("time_feature") == [True]
    # Given an env, the task's fields apply too; one without the time feature is refused.
    with pytest.raises(ValueError, match="time_feature=True"):
        make_model("maple", gymnasium.make("HyTL-Stack-v0"), profile="cpu", seed=0, **TINY)
    shown = make_model("maple", gymnasium.make("HyTL-Stack-v0", time_feature=True), profile="cpu", **TINY)
    assert shown.entropy_switch_steps == 30_000 and shown.bootstrap_time_limits is False
    lift = make_model("maple", _lift_env(), profile="cpu", seed=0, **TINY)
    assert lift.entropy_switch_steps == 8_000 and lift.bootstrap_time_limits is True
    assert lift.discrete_entropy_scales == (0.97, 0.25)
