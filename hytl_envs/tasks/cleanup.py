"""``HyTL-Cleanup-v0``: spam into the bin and jello onto its spot,
specified as ``F jello_pushed & F spam_in_bin``."""

from __future__ import annotations

from hytl_envs.primitives import PrimitiveConfig
from hytl_envs.tasks.model_env import ModelTaskEnv
from hytl_envs.tasks.models.cleanup import HyTLCleanupTask


class CleanupEnv(ModelTaskEnv):
    """Tidy the table: pick-and-place one box, push the other, under an sc-LTL formula.

    ## Description
    MAPLE's Cleanup, rebuilt from robosuite 1.5's building blocks (robosuite has no Cleanup;
    :class:`~hytl_envs.tasks.models.cleanup.HyTLCleanupTask`): the table (top at z 0.80) with
    a visual storage patch (half (0.2, 0.4, 0.026) at table-local (−0.2, 0, 0)) marked with a
    disc of radius 0.10 around the push target (−0.225, 0.15), a bin fixed to the table at
    world (−0.25, −0.175, 0.775) (interior ≈ 0.18 × 0.28 m, walls to z 0.875), a red ``spam``
    box (half (0.03, 0.0165, 0.02475)) to pick and drop into the bin, and a green ``jello``
    box (half (0.042, 0.051, 0.015)), wider than the gripper opens, that can only be pushed.

    ## Action Space
    ``Tuple(Discrete(5), Box(-1, 1, (8,), float32))`` (see :mod:`hytl_envs.primitives`);
    :class:`hytl_envs.wrappers.FlattenHybridAction` gives the ``Box(-1, 1, (13,))`` form.

    ## Observation Space
    ``Dict(state=Box(25,) float32, ltl=Box(0, V-1, (max_len,), int16))``. ``state``: grip-site
    position (3), hand quaternion (4, xyzw), gripper joint positions (2) and velocities (2),
    then spam position (3), jello position (3), spam quaternion (4, xyzw), jello quaternion (4).
    ``ltl``: token ids of the progressed formula.

    ## Rewards
    ``reward = r_env + r_aff + r_phi`` per primitive call (each term in ``info``). ``r_env =
    (rew_pnp + rew_push) · 5`` (at most 10): rew_pnp = 1 with the spam in the bin, else
    max(r_reach, r_grasp, r_lift, r_hover) (r_reach = 0.1 (1 − tanh(10 ‖eef − spam‖)),
    r_grasp = 0.35 while grasped, r_lift = 0.35 + 0.15 (1 − tanh(15 max(0.925 − z, 0))) while
    grasped, r_hover = r_lift + 0.2 (1 − tanh(10 ‖bin_xy − spam_xy‖)) while grasped); rew_push = 1 − tanh(5
    ‖jello_xy − target_xy‖). ``r_aff = −15 (1 − affordance)``; ``r_phi = +1`` at every call at which
    the progressed formula is true, −1 when it becomes false.

    ## Starting State
    Panda at ``[0, π/16, 0, −π/2 − π/3, 0, π − 0.2, π/4]`` plus Gaussian joint noise (σ 0.02);
    both boxes uniformly at world x ∈ [−0.075, 0.085], y ∈ [−0.16, 0.16], random yaw, not
    overlapping, dropped from 1 cm.

    ## Episode End
    Runs the whole budget of ``horizon`` (150) low-level steps (truncated), as MAPLE's
    episodes: success (``info["is_success"]``, which then stays ``True``) does not end it
    unless ``terminate_on_success=True``. Terminated when the formula progresses to false.

    ## Arguments
    See :class:`hytl_envs.env.HyTLEnv`: ``ltl``, ``reward_phi``, ``terminate_on_success``, ``control_freq``,
    ``horizon``, ``robot``, ``seed``, ``render_mode``, ``max_len``, ``affordance_penalty``.

    ## Task specification
    - Formula (default): ``F jello_pushed & F spam_in_bin``, both, in either order. Any
      co-safe formula over the propositions can be passed as ``ltl=``, e.g.
      ``F(spam_in_bin & F jello_pushed)`` to put the spam away first.
    - ``spam_in_bin``: the spam's centre within the bin's walls (|dx| < 0.10, |dy| < 0.15 from
      the bin's centre) and below z 0.85.
    - ``jello_pushed``: the jello's centre within 0.10 m (xy) of the push target (−0.225, 0.15).
    - Keypoints: grasp = [spam], push = [jello], reach = [bin + (0, 0, 0.15)].

    ## Differences from MAPLE
    robosuite wood textures instead of MAPLE's photo textures (robosuite 1.5 ships neither);
    as MAPLE's, the lift and hover terms are paid only while the spam is grasped; the objects are dropped
    from 1 cm (MAPLE does not state it). Grasp and release step counts are retuned for
    robosuite 1.5's slower gripper.

    ## Version History
    - v0: initial version (robosuite 1.5.2, MAPLE's primitives, arena and reward).
    """

    model_class = HyTLCleanupTask
    propositions = HyTLCleanupTask.propositions
    default_ltl = HyTLCleanupTask.default_formula
    primitive_config = PrimitiveConfig().replace(**HyTLCleanupTask.primitive_overrides)
    discrete_entropy_factor = HyTLCleanupTask.discrete_entropy_factor
