"""The paper's six methods as complete HybridSAC configurations, and :func:`make_model`.

==================  ==============  ===================  =========
preset              primitives      LTL encoder          waypoints
==================  ==============  ===================  =========
``sac``             atomic only     none                 no
``maple``           all five        none                 no
``maple-way``       all five        none                 yes
``maple-ltl2action``all five        LTL2Action R-GCN     no
``traps-tf-ltl``    all five        Transformer          no
``hytl``            all five        Transformer          yes
==================  ==============  ===================  =========

Defaults are MAPLE's hyperparameters (its paper and code): 256×256 ReLU networks, learning
rate 3e-5, batch 1024, τ 1e-3, buffer 1e6, γ 0.99 per primitive call, one gradient step per 3
low-level steps, 30k warm-up low-level steps, two auto-tuned temperatures with MAPLE's entropy
schedule. The waypoint presets add the guidance term with the weight of the task
(:data:`WAYPOINT_SHAPING_WEIGHTS`).

A *profile* is a named set of learning fields applied on top of a preset (:data:`PROFILES`):
``"paper"`` changes nothing (MAPLE's scale, for a GPU and days), ``"cpu"`` is the measured
setting for a few CPU cores, with the fixes that make learning dependable across seeds, and
``"cpu-maple"`` MAPLE's own update at that scale (``docs/learning/ablations.md``). Example::

    import gymnasium, hytl_envs
    from hytl_sb3.presets import make_model

    model = make_model("hytl", gymnasium.make("HyTL-Lift-v0"), profile="cpu", seed=0)
    model.learn(10_000)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import gymnasium
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.hybrid_sac.env_facts import EnvFacts, env_facts

#: Weight of the waypoint guidance term per task id, from HyTL's released code; other tasks
#: get :data:`DEFAULT_WAYPOINT_SHAPING_WEIGHT`.
WAYPOINT_SHAPING_WEIGHTS: dict[str, float] = {
    "HyTL-Stack-v0": 10.0,
    "HyTL-NutAssembly-v0": 5.0,
    "HyTL-Cleanup-v0": 10.0,
}
DEFAULT_WAYPOINT_SHAPING_WEIGHT = 2.0


@dataclass(frozen=True)
class MethodPreset:
    """A complete HybridSAC configuration of one of the paper's methods.

    Method fields:

    :param name: preset name
    :param primitives: primitive names the policy may choose (``None``: all of the env's)
    :param ltl_encoder: ``"transformer"`` (HyTL, TRAPs), ``"ltl2action"`` (R-GCN) or ``None``
        (the policy does not see the formula)
    :param use_waypoints: plan waypoints with the GRU planner and append the current one
    :param transformer_kwargs: :class:`hytl_sb3.task_representation.LTLTransformer` arguments
    :param ltl2action_kwargs: :class:`hytl_sb3.task_representation.LTL2ActionGNN` arguments
        (the token arities come from the env's vocabulary)
    :param n_waypoints: waypoints per episode (6; 4 for Peg Insertion)
    :param way_dist: distance (m) at which guidance moves to the next waypoint (0.1)
    :param planner_hidden_dim: GRU hidden width (64)
    :param planner_learning_rate: learning rate of the planner
    :param waypoint_shaping_weight: weight of the waypoint guidance term added to the reward
        the learner sees (1 within ``way_dist`` of the current waypoint, else the decrease in
        distance to it); ``None``: the task's weight in :data:`WAYPOINT_SHAPING_WEIGHTS` for
        the waypoint presets, 0 for the others

    Learning fields (SB3's names, passed to :class:`hytl_sb3.HybridSAC`):

    :param learning_rate: learning rate of networks and temperatures (MAPLE: 3e-5)
    :param buffer_size: replay buffer size (1e6)
    :param learning_starts: random-action env steps (primitive calls) before learning; MAPLE
        warms up for 30k low-level steps, about 3k primitive calls at ~10 low-level steps each
    :param batch_size: minibatch size (1024)
    :param tau: target critic update coefficient (1e-3)
    :param gamma: discount per primitive call (0.99)
    :param train_freq: env steps between updates
    :param gradient_steps: gradient steps per update when ``low_level_steps_per_gradient_step``
        is ``None`` (SB3's per-primitive-call ratio)
    :param low_level_steps_per_gradient_step: the update ratio in low-level steps: MAPLE takes
        1000 gradient steps per 3000-step epoch (3), about 3 per primitive call
    :param ent_coef: ``"auto"`` or ``"auto_<init>"`` for both temperatures
    :param discrete_entropy_scales: ``H̄_k = scale · ln K`` before/after the switch (0.97, 0.5);
        left at the default, :func:`make_model` takes the second from the task's
        ``discrete_entropy_factor`` when it has one (Peg Insertion: 0.375, MAPLE's)
    :param continuous_entropy_targets: ``H̄_p`` before/after the switch (``None``: ``(0, −P)``)
    :param entropy_switch_steps: gradient steps before the switch: MAPLE switches after 200
        epochs of 1000 gradient steps (600k low-level steps)
    :param ent_coef_learning_rate: learning rate of the temperatures (``None``: ``learning_rate``)
    :param parameter_loss_weighting: ``"policy"`` (MAPLE: each primitive's parameters trained
        with weight ``π_k``) or ``"uniform"`` (every allowed primitive's parameters equally)
    :param target_expectation: ``"sample"`` (MAPLE: one sampled next primitive in the critic
        target) or ``"exact"`` (the expectation over the next primitives)
    :param discrete_entropy_backup: ``−α_k log π_k`` in the critic target (MAPLE: ``True``)
    :param critic_layer_norm: LayerNorm in the Q-networks' hidden layers
    :param max_grad_norm: gradient-norm clipping of the networks (``None``: off)
    :param learning_rate_after_switch: the networks' learning rate after the entropy switch
        (``None``: unchanged)
    :param net_arch: hidden layers of actor networks and Q-networks
    :param n_critics: number of Q-networks
    :param policy_kwargs: further :class:`hytl_sb3.HybridSACPolicy` arguments
    :param seed: random seed
    :param verbose: verbosity
    :param device: torch device
    :param tensorboard_log: tensorboard folder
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
    way_dist: float = 0.1
    planner_hidden_dim: int = 64
    planner_learning_rate: float = 3e-4
    waypoint_shaping_weight: float | None = None
    learning_rate: float = 3e-5
    buffer_size: int = 1_000_000
    learning_starts: int = 3_000
    batch_size: int = 1024
    tau: float = 1e-3
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    low_level_steps_per_gradient_step: float | None = 3.0
    ent_coef: str = "auto"
    discrete_entropy_scales: tuple[float, float] = (0.97, 0.5)
    continuous_entropy_targets: tuple[float, float] | None = None
    entropy_switch_steps: int = 200_000
    ent_coef_learning_rate: float | None = None
    parameter_loss_weighting: Literal["policy", "uniform"] = "policy"
    target_expectation: Literal["sample", "exact"] = "sample"
    discrete_entropy_backup: bool = True
    critic_layer_norm: bool = False
    max_grad_norm: float | None = None
    learning_rate_after_switch: float | None = None
    net_arch: tuple[int, ...] = (256, 256)
    n_critics: int = 2
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    verbose: int = 0
    device: str = "auto"
    tensorboard_log: str | None = None


PRESETS: dict[str, MethodPreset] = {
    # atomic reads 5 of the 8 parameter slots (Δxyz, Δyaw, gripper): its second-phase target is −5.
    "sac": MethodPreset(
        "sac", primitives=("atomic",), ltl_encoder=None, continuous_entropy_targets=(0.0, -5.0)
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
#:   the critics, and the networks' learning rate cut to 1e-4 once the entropy targets switch.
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
    },
}


def get_preset(preset: str | MethodPreset, profile: str = "paper", **overrides: Any) -> MethodPreset:
    """The preset of that name (or the given one), with a profile's fields, then ``overrides``.

    :param profile: a name of :data:`PROFILES`
    :raises ValueError: unknown preset, profile or field, with the valid ones
    """
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
        preset = PRESETS[preset]
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; valid profiles: {', '.join(PROFILES)}")
    valid = {f.name for f in dataclasses.fields(MethodPreset)} - {"name"}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise ValueError(f"unknown preset field(s) {unknown}; valid fields: {', '.join(sorted(valid))}")
    return dataclasses.replace(preset, **{**PROFILES[profile], **overrides})


def waypoint_shaping_weight(config: MethodPreset, env_id: str | None) -> float:
    """The guidance weight a preset uses on a task (``config.waypoint_shaping_weight`` if set)."""
    if config.waypoint_shaping_weight is not None:
        return float(config.waypoint_shaping_weight)
    if not config.use_waypoints:
        return 0.0
    return WAYPOINT_SHAPING_WEIGHTS.get(env_id or "", DEFAULT_WAYPOINT_SHAPING_WEIGHT)


def flatten_env(env: gymnasium.Env, primitives: Sequence[str] | None) -> gymnasium.Env:
    """Wrap a Tuple-action HyTL env in ``FlattenHybridAction``, restricted to ``primitives`` if given."""
    from hytl_envs.wrappers import FlattenHybridAction

    return FlattenHybridAction(env, primitives=None if primitives is None else tuple(primitives))


def make_model(
    preset: str | MethodPreset, env: gymnasium.Env | VecEnv | str, profile: str = "paper", **overrides: Any
) -> HybridSAC:
    """Build the HybridSAC model of a preset.

    :param preset: a name of :data:`PRESETS` or a :class:`MethodPreset`
    :param profile: a name of :data:`PROFILES` applied before ``overrides``
    :param env: an env id, an env with the Tuple hybrid action (wrapped in
        ``FlattenHybridAction`` here), one already flattened, or a VecEnv of flattened envs
    :param overrides: preset fields, SB3's argument names included (``learning_rate``,
        ``batch_size``, ``learning_starts``, ``seed``, ...)
    :return: the model, ready to ``learn``
    """
    config = get_preset(preset, profile, **overrides)
    if isinstance(env, str):
        import hytl_envs  # noqa: F401  (registers the ids)

        env = gymnasium.make(env)
    if not isinstance(env, VecEnv) and isinstance(env.action_space, spaces.Tuple):
        env = flatten_env(env, config.primitives)

    facts = env_facts(env)
    # A task's own discrete entropy factor (MAPLE: 0.375 for Peg Insertion) replaces the default
    # second-phase scale unless the scales were set explicitly.
    factor = facts.discrete_entropy_factor
    default_scales = MethodPreset.__dataclass_fields__["discrete_entropy_scales"].default
    if factor is not None and config.discrete_entropy_scales == default_scales:
        config = dataclasses.replace(config, discrete_entropy_scales=(default_scales[0], factor))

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
        learning_rate=config.learning_rate,
        buffer_size=config.buffer_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=config.train_freq,
        gradient_steps=config.gradient_steps,
        ent_coef=config.ent_coef,
        num_primitives=num_primitives,
        allowed_primitives=allowed,
        discrete_entropy_scales=config.discrete_entropy_scales,
        continuous_entropy_targets=config.continuous_entropy_targets,
        entropy_switch_steps=config.entropy_switch_steps,
        use_waypoints=config.use_waypoints,
        way_dist=config.way_dist,
        waypoint_shaping_weight=waypoint_shaping_weight(config, facts.env_id),
        low_level_steps_per_gradient_step=config.low_level_steps_per_gradient_step,
        ent_coef_learning_rate=config.ent_coef_learning_rate,
        parameter_loss_weighting=config.parameter_loss_weighting,
        target_expectation=config.target_expectation,
        discrete_entropy_backup=config.discrete_entropy_backup,
        critic_layer_norm=config.critic_layer_norm,
        max_grad_norm=config.max_grad_norm,
        learning_rate_after_switch=config.learning_rate_after_switch,
        policy_kwargs=policy_kwargs,
        seed=config.seed,
        verbose=config.verbose,
        device=config.device,
        tensorboard_log=config.tensorboard_log,
    )


__all__ = [
    "PRESETS",
    "PROFILES",
    "WAYPOINT_SHAPING_WEIGHTS",
    "EnvFacts",
    "MethodPreset",
    "env_facts",
    "flatten_env",
    "get_preset",
    "make_model",
    "waypoint_shaping_weight",
]
