"""The paper's six methods as complete HybridSAC configurations, and :func:`make_model`.

======================  ==============  ===================  =========
preset                  primitives      LTL encoder          waypoints
======================  ==============  ===================  =========
``sac``                 atomic only     none                 no
``maple``               all five        none                 no
``maple-way``           all five        none                 yes
``maple-ltl2action``    all five        LTL2Action R-GCN     no
``traps-tf-ltl``        all five        Transformer          no
``hytl``                all five        Transformer          yes
======================  ==============  ===================  =========

Defaults are MAPLE's hyperparameters (its paper and code, :data:`MAPLE_HYPERPARAMETERS`):
256×256 ReLU networks, learning rate 3e-5, batch 1024, τ 1e-3, buffer 1e6, γ 0.99 per primitive
call, one gradient step per 3 low-level steps, 30k warm-up low-level steps, two auto-tuned
temperatures with MAPLE's entropy schedule. A preset holds its method's fields and passes every
other HybridSAC argument through unchanged (:class:`MethodPreset`). How waypoints guide the
learner is ``waypoint_guidance`` (``"none"``: the paper's equations, the waypoint an input only;
``"potential"``: potential-based shaping; ``"released"``: HyTL's released-code term, which can
be farmed); a shaping mode weighs its term with the task's weight
(:data:`WAYPOINT_SHAPING_WEIGHTS`) unless ``waypoint_shaping_weight`` is set.

A *profile* is a named set of learning fields applied on top of a preset (:data:`PROFILES`),
then its per-task values (:data:`PROFILE_TASK_FIELDS`, e.g. the entropy switch of each task):
``"paper"`` is MAPLE's scale with the paper's guidance (for a GPU and days), ``"cpu"`` is the
measured setting for a few CPU cores, with the fixes that make learning dependable across seeds,
and ``"cpu-maple"`` MAPLE's own update at that scale (``docs/learning/ablations.md``). Example::

    import gymnasium, hytl_envs
    from hytl_sb3.presets import make_model

    model = make_model("hytl", gymnasium.make("HyTL-Lift-v0"), profile="cpu", seed=0)
    model.learn(10_000)
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.hybrid_sac.env_facts import EnvFacts, env_facts

#: Weight of the waypoint guidance term per task id (``"potential"`` and ``"released"``
#: guidance), from HyTL's released code; other tasks get :data:`DEFAULT_WAYPOINT_SHAPING_WEIGHT`.
WAYPOINT_SHAPING_WEIGHTS: dict[str, float] = {
    "HyTL-Stack-v0": 10.0,
    "HyTL-NutAssembly-v0": 5.0,
    "HyTL-Cleanup-v0": 10.0,
}
DEFAULT_WAYPOINT_SHAPING_WEIGHT = 2.0


#: MAPLE's hyperparameters (its paper and code) where they differ from HybridSAC's defaults,
#: which are SB3's SAC's: every preset starts from these.
MAPLE_HYPERPARAMETERS: dict[str, Any] = {
    "learning_rate": 3e-5,
    "buffer_size": 1_000_000,
    # MAPLE warms up for 30k low-level steps, about 3k primitive calls at ~10 low-level steps each.
    "learning_starts": 3_000,
    "batch_size": 1024,
    "tau": 1e-3,
    "gamma": 0.99,
    # 1000 gradient steps per 3000-step epoch: about 3 per primitive call.
    "low_level_steps_per_gradient_step": 3.0,
    # 200 epochs of 1000 gradient steps (600k low-level steps).
    "entropy_switch_steps": 200_000,
}

#: HybridSAC arguments no preset holds: :func:`make_model` derives them from the env and the
#: method fields (``target_entropy`` is unused, kept for SAC's signature).
DERIVED_ARGUMENTS = frozenset(
    {
        "self",
        "policy",
        "env",
        "num_primitives",
        "allowed_primitives",
        "use_waypoints",
        "waypoint_shaping_weight",
        "policy_kwargs",
        "target_entropy",
        "_init_setup_model",
    }
)


def hyperparameter_types() -> dict[str, Any]:
    """Every :class:`~hytl_sb3.HybridSAC` argument a preset may hold, with its annotation.

    This is the one list of the learner's options: a new ``HybridSAC`` argument is a preset
    field, a profile entry, a ``hytl-train --name VALUE`` flag and a config-file key at once.
    """
    # SB3's GymEnv alias names VecEnv as a forward reference.
    hints = typing.get_type_hints(HybridSAC.__init__, localns={"VecEnv": VecEnv})
    parameters = inspect.signature(HybridSAC.__init__).parameters
    return {name: hints[name] for name in parameters if name not in DERIVED_ARGUMENTS}


@dataclass(frozen=True)
class MethodPreset:
    """One of the paper's methods: what it is, and the HybridSAC arguments it is trained with.

    RL Zoo's pattern: the method fields below say what the policy sees and chooses (they become
    ``policy_kwargs`` and the derived HybridSAC arguments); :attr:`hyperparameters` holds the
    rest, passed to :class:`hytl_sb3.HybridSAC` unchanged, and each of them is documented there.
    :meth:`with_fields` sets both kinds by name, as the command line and config files do.

    :param name: preset name
    :param primitives: primitive names the policy may choose (``None``: all of the env's)
    :param ltl_encoder: ``"transformer"`` (HyTL, TRAPs), ``"ltl2action"`` (R-GCN) or ``None``
        (the policy does not see the formula)
    :param use_waypoints: plan waypoints with the GRU planner and append the current one
    :param transformer_kwargs: :class:`hytl_sb3.task_representation.LTLTransformer` arguments
    :param ltl2action_kwargs: :class:`hytl_sb3.task_representation.LTL2ActionGNN` arguments
        (the token arities come from the env's vocabulary)
    :param n_waypoints: waypoints per episode (6; 4 for Peg Insertion)
    :param planner_hidden_dim: GRU hidden width (64)
    :param planner_learning_rate: learning rate of the planner
    :param waypoint_shaping_weight: weight of the waypoint guidance term added to the reward
        the learner sees (``waypoint_guidance`` says which term); ``None``: the task's weight in
        :data:`WAYPOINT_SHAPING_WEIGHTS` for the waypoint presets with a shaping guidance, 0
        otherwise (:func:`waypoint_shaping_weight`)
    :param net_arch: hidden layers of actor networks and Q-networks
    :param n_critics: number of Q-networks
    :param policy_kwargs: further :class:`hytl_sb3.HybridSACPolicy` arguments
    :param hyperparameters: HybridSAC arguments by name (:func:`hyperparameter_types`), MAPLE's
        by default (:data:`MAPLE_HYPERPARAMETERS`); an argument not given keeps HybridSAC's
        default, e.g. ``discrete_entropy_scales=None``, the task's own scales
    """

    name: str
    primitives: tuple[str, ...] | None = None
    ltl_encoder: str | None = "transformer"
    use_waypoints: bool = False
    transformer_kwargs: dict[str, Any] = field(
        default_factory=lambda: {"d_model": 64, "n_heads": 8, "n_layers": 4, "dim_feedforward": 256}
    )
    ltl2action_kwargs: dict[str, Any] = field(
        default_factory=lambda: {"hidden_dim": 32, "n_message_passing": 8, "output_dim": 32}
    )
    n_waypoints: int = 6
    planner_hidden_dim: int = 64
    planner_learning_rate: float = 3e-4
    waypoint_shaping_weight: float | None = None
    net_arch: tuple[int, ...] = (256, 256)
    n_critics: int = 2
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparameters: dict[str, Any] = field(default_factory=lambda: dict(MAPLE_HYPERPARAMETERS))

    @classmethod
    def method_field_types(cls) -> dict[str, Any]:
        """The method fields (every dataclass field but ``name`` and ``hyperparameters``) and their types."""
        hints = typing.get_type_hints(cls)
        return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.name not in _NOT_SETTABLE}

    @classmethod
    def field_types(cls) -> dict[str, Any]:
        """Every name :meth:`with_fields` accepts: the method fields and the HybridSAC arguments."""
        return {**cls.method_field_types(), **hyperparameter_types()}

    def with_fields(self, values: Mapping[str, Any]) -> MethodPreset:
        """A copy with method fields and HybridSAC arguments set by name.

        Values are taken as given (HybridSAC checks its own arguments); text from a command line
        or a file is converted first by :func:`hytl_sb3.config.check_values` against
        :meth:`field_types`.

        :raises ValueError: for a name that is neither, listing the valid ones
        """
        method_names = self.method_field_types()
        learner_names = hyperparameter_types()
        unknown = sorted(set(values) - set(method_names) - set(learner_names))
        if unknown:
            valid = sorted({*method_names, *learner_names})
            raise ValueError(f"unknown preset field(s) {unknown}; valid fields: {', '.join(valid)}")
        method = {name: value for name, value in values.items() if name in method_names}
        learner = {name: value for name, value in values.items() if name in learner_names}
        return dataclasses.replace(self, **method, hyperparameters={**self.hyperparameters, **learner})

    def fields(self) -> dict[str, Any]:
        """The preset as one flat table: ``name``, the method fields, then the HybridSAC arguments."""
        method = {name: getattr(self, name) for name in self.method_field_types()}
        return {"name": self.name, **method, **self.hyperparameters}


_NOT_SETTABLE = ("name", "hyperparameters")


PRESETS: dict[str, MethodPreset] = {
    # atomic reads 5 of the 8 parameter slots (Δxyz, Δyaw, gripper): its second-phase target is −5.
    "sac": MethodPreset(
        "sac",
        primitives=("atomic",),
        ltl_encoder=None,
        hyperparameters={**MAPLE_HYPERPARAMETERS, "continuous_entropy_targets": (0.0, -5.0)},
    ),
    "maple": MethodPreset("maple", ltl_encoder=None),
    "maple-way": MethodPreset("maple-way", ltl_encoder=None, use_waypoints=True),
    "maple-ltl2action": MethodPreset("maple-ltl2action", ltl_encoder="ltl2action"),
    "traps-tf-ltl": MethodPreset("traps-tf-ltl", ltl_encoder="transformer"),
    "hytl": MethodPreset("hytl", ltl_encoder="transformer", use_waypoints=True),
}


#: MAPLE's hybrid SAC at the scale of a few CPU cores: a 256 batch at a 10× learning rate, one
#: gradient step per 4 low-level steps, a 500-call warm-up, and MAPLE's entropy schedule
#: compressed (0.97 ln K for the first 8000 gradient steps, ~37k low-level steps, then 0.5 ln K).
_CPU_SCALE: dict[str, Any] = {
    "batch_size": 256,
    "learning_rate": 3e-4,
    "learning_starts": 500,
    "buffer_size": 300_000,
    "tau": 5e-3,
    "low_level_steps_per_gradient_step": 4.0,
    "entropy_switch_steps": 8_000,
}

#: Named sets of learning fields applied on top of a preset (before the caller's overrides).
#:
#: - ``"paper"``: MAPLE's method and scale unchanged (for a GPU and days).
#: - ``"cpu-maple"``: MAPLE's method at CPU scale (:data:`_CPU_SCALE`). Measured on Lift: the
#:   primitive choice collapses onto the two primitives without an affordance penalty (release,
#:   atomic) within the first gradient steps, the discrete temperature climbs at Adam's pace
#:   (``log α`` by about the learning rate per step) and needs ~25k low-level steps to restore
#:   it, and whether a seed learns depends on the draw.
#: - ``"cpu"``: the same scale with the measured fixes (``docs/learning/ablations.md``); these
#:   deviate from MAPLE: every primitive's parameters trained with the same weight (a primitive
#:   the policy stopped choosing keeps learning where to aim, so its Q-value can recover), the
#:   exact expectation over next primitives in the critic target, the temperatures at a 10× learning
#:   rate (they answer a collapse within a few hundred gradient steps), the discrete temperature
#:   kept out of the critic target (holding the near-uniform choice takes α_k ≈ 15, whose entropy
#:   bonus would inflate Q to ~700 and leave it deflating long after the switch), LayerNorm in
#:   the critics, the networks' learning rate cut to 1e-4 once the entropy targets switch, and
#:   a discrete entropy target of 0.25 ln K after the switch (MAPLE: 0.5 ln K, 0.375 ln K on
#:   Peg Insertion; Stack keeps MAPLE's, :data:`PROFILE_TASK_FIELDS`), so that the training
#:   episodes' primitive choice is close to the one the deterministic policy makes; and in the
#:   presets that plan waypoints, the waypoint kept out of the parameter policy ``π_p``
#:   (``waypoint_in_parameters=False``; ``π_k`` and the critics still read it): measured on
#:   Lift (4 of 5 seeds meet the main job's target, against 0 of 3 with the waypoint in
#:   ``π_p``) and on Stack (ahead of ``maple`` from 200k on both seeds), because a waypoint
#:   sampled before the episode says nothing about where the cube is and ``π_p`` learned to
#:   aim at it (docs/learning/stack.md).
#:
#: Every profile uses the paper's waypoint guidance, ``"none"`` (HybridSAC's default; ``"cpu"``
#: says so explicitly): the waypoint is an input of the policy and the critic and nothing is
#: added to the reward (docs/learning/stack.md measures the alternatives). ``"paper"`` is empty,
#: so :func:`make_model` applying it to a preset that already holds a profile changes nothing.
PROFILES: dict[str, dict[str, Any]] = {
    "paper": {},
    "cpu-maple": dict(_CPU_SCALE),
    "cpu": {
        **_CPU_SCALE,
        "parameter_loss_weighting": "uniform",
        "target_expectation": "exact",
        "ent_coef_learning_rate": 3e-3,
        "discrete_entropy_backup": False,
        "critic_layer_norm": True,
        "learning_rate_after_switch": 1e-4,
        "discrete_entropy_scales": (0.97, 0.25),
        "waypoint_guidance": "none",
        "waypoint_in_parameters": False,
    },
}

#: Profile fields that only mean something with waypoints: a profile sets them on the presets
#: that plan waypoints (``hytl``, ``maple-way``) and leaves the others as they are.
WAYPOINT_PROFILE_FIELDS = frozenset({"waypoint_in_parameters"})

#: Per task, the fields a profile sets differently from its own table (applied after it, before
#: the caller's overrides), as the guidance weights are per task. ``"cpu"`` on Stack: the
#: entropy switch comes later than Lift's 8,000 gradient steps, which on Stack ends the
#: exploration of ``grasp`` before it has learned to aim; and the critic's target ends at the
#: time limit (``bootstrap_time_limits=False``, with the time left in the state:
#: :func:`required_env_kwargs`), where bootstrapping through it let Q climb 200-250 above the
#: returns that followed (docs/learning/stack.md); and after the switch the discrete target is
#: MAPLE's 0.5 ln K, not the profile's 0.25 ln K, which on Stack stopped the exploration of the
#: primitive choice (a missed grasp never tried again): with it a run of each seed stacks in half
#: of its evaluation episodes within 450k low-level steps. Lift keeps what was measured on it.
PROFILE_TASK_FIELDS: dict[str, dict[str, dict[str, Any]]] = {
    "cpu": {
        "HyTL-Stack-v0": {
            "entropy_switch_steps": 30_000,
            "bootstrap_time_limits": False,
            "discrete_entropy_scales": (0.97, 0.5),
        }
    },
}


def get_preset(
    preset: str | MethodPreset, profile: str = "paper", env_id: str | None = None, **overrides: Any
) -> MethodPreset:
    """The preset of that name (or the given one), with a profile's fields, then ``overrides``.

    :param profile: a name of :data:`PROFILES` (its :data:`WAYPOINT_PROFILE_FIELDS` apply only
        to a preset that plans waypoints)
    :param env_id: the task the preset is for: the profile's values for it
        (:data:`PROFILE_TASK_FIELDS`) apply, and the guidance weight is resolved
        (:func:`waypoint_shaping_weight`), so that the preset records what the run uses
    :param overrides: method fields and HybridSAC arguments (:meth:`MethodPreset.with_fields`)
    :raises ValueError: unknown preset, profile or field, with the valid ones
    """
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
        preset = PRESETS[preset]
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; valid profiles: {', '.join(PROFILES)}")
    profile_fields = {**PROFILES[profile], **PROFILE_TASK_FIELDS.get(profile, {}).get(env_id or "", {})}
    if not overrides.get("use_waypoints", preset.use_waypoints):
        profile_fields = {
            name: value for name, value in profile_fields.items() if name not in WAYPOINT_PROFILE_FIELDS
        }
    config = preset.with_fields({**profile_fields, **overrides})
    if env_id is None:
        return config
    return dataclasses.replace(config, waypoint_shaping_weight=waypoint_shaping_weight(config, env_id))


def waypoint_guidance(config: MethodPreset) -> str:
    """The guidance mode of a preset (HybridSAC's default, ``"none"``, if it sets none)."""
    return str(config.hyperparameters.get("waypoint_guidance", "none"))


def waypoint_shaping_weight(config: MethodPreset, env_id: str | None) -> float:
    """The guidance weight a preset uses on a task (``config.waypoint_shaping_weight`` if set):
    0 without waypoints or with ``"none"`` guidance, else the task's weight."""
    if config.waypoint_shaping_weight is not None:
        return float(config.waypoint_shaping_weight)
    if not config.use_waypoints or waypoint_guidance(config) == "none":
        return 0.0
    return WAYPOINT_SHAPING_WEIGHTS.get(env_id or "", DEFAULT_WAYPOINT_SHAPING_WEIGHT)


def required_env_kwargs(config: MethodPreset, env_id: str | None) -> dict[str, Any]:
    """The env arguments a preset needs on a task: ``time_feature=True`` where it ends the
    critic's target at the time limit (``bootstrap_time_limits=False``: the state must show the
    time left) and the task takes the argument; ``{}`` otherwise.

    ``hytl-train`` and :func:`make_model` (given an env id) add them unless the caller set them.
    """
    if config.hyperparameters.get("bootstrap_time_limits", True) or env_id is None:
        return {}
    from hytl_envs.registration import env_kwarg_names

    try:
        names = env_kwarg_names(env_id)
    except ValueError:  # not a HyTL id: the env is the caller's to make
        return {}
    return {"time_feature": True} if "time_feature" in names else {}


def flatten_env(env: gymnasium.Env, primitives: Sequence[str] | None) -> gymnasium.Env:
    """Wrap a Tuple-action HyTL env in ``FlattenHybridAction``, restricted to ``primitives`` if given."""
    from hytl_envs.wrappers import FlattenHybridAction

    return FlattenHybridAction(env, primitives=None if primitives is None else tuple(primitives))


def make_model(
    preset: str | MethodPreset, env: gymnasium.Env | VecEnv | str, profile: str = "paper", **overrides: Any
) -> HybridSAC:
    """Build the HybridSAC model of a preset.

    :param preset: a name of :data:`PRESETS` or a :class:`MethodPreset`
    :param profile: a name of :data:`PROFILES` applied before ``overrides``, with its values for
        the env's task (:data:`PROFILE_TASK_FIELDS`)
    :param env: an env id (made with the arguments the preset needs on it,
        :func:`required_env_kwargs`), an env with the Tuple hybrid action (wrapped in
        ``FlattenHybridAction`` here), one already flattened, or a VecEnv of flattened envs
    :param overrides: method fields and HybridSAC arguments (``learning_rate``, ``batch_size``,
        ``learning_starts``, ``seed``, ...; :meth:`MethodPreset.with_fields`)
    :return: the model, ready to ``learn``
    """
    if isinstance(env, str):
        import hytl_envs  # noqa: F401  (registers the ids)

        config = get_preset(preset, profile, env, **overrides)
        env = gymnasium.make(env, **required_env_kwargs(config, env))
    else:
        config = get_preset(preset, profile, env_facts(env).env_id, **overrides)
    if not isinstance(env, VecEnv) and isinstance(env.action_space, spaces.Tuple):
        env = flatten_env(env, config.primitives)

    facts = env_facts(env)
    names = facts.primitive_names
    num_primitives = facts.num_primitives
    allowed = None
    if config.primitives is not None:
        missing = [p for p in config.primitives if p not in names]
        if missing:
            raise ValueError(f"env has no primitive(s) {missing}; it has {names}")
        if set(names[:num_primitives]) != set(config.primitives):
            allowed = [names.index(p) for p in config.primitives]

    extractor_kwargs: dict[str, Any] = {"ltl_encoder": config.ltl_encoder}
    if config.ltl_encoder == "transformer":
        extractor_kwargs["ltl_encoder_kwargs"] = dict(config.transformer_kwargs)
    elif config.ltl_encoder == "ltl2action":
        extractor_kwargs["ltl_encoder_kwargs"] = {
            **config.ltl2action_kwargs,
            "token_arity": facts.token_arities,
        }
    policy_kwargs = {
        "net_arch": list(config.net_arch),
        "n_critics": config.n_critics,
        "features_extractor_kwargs": extractor_kwargs,
        "planner_kwargs": {"n_waypoints": config.n_waypoints, "hidden_dim": config.planner_hidden_dim},
        "planner_learning_rate": config.planner_learning_rate,
        **config.policy_kwargs,
    }
    return HybridSAC(
        "MultiInputPolicy",
        env,
        num_primitives=num_primitives,
        allowed_primitives=allowed,
        use_waypoints=config.use_waypoints,
        waypoint_shaping_weight=waypoint_shaping_weight(config, facts.env_id),
        policy_kwargs=policy_kwargs,
        **config.hyperparameters,
    )


__all__ = [
    "MAPLE_HYPERPARAMETERS",
    "PRESETS",
    "PROFILES",
    "PROFILE_TASK_FIELDS",
    "WAYPOINT_PROFILE_FIELDS",
    "WAYPOINT_SHAPING_WEIGHTS",
    "EnvFacts",
    "MethodPreset",
    "env_facts",
    "flatten_env",
    "get_preset",
    "hyperparameter_types",
    "make_model",
    "required_env_kwargs",
    "waypoint_guidance",
    "waypoint_shaping_weight",
]
