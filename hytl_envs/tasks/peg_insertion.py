"""``HyTL-PegInsertion-v0``: a handled peg into a square hole,
specified as ``F(peg_grasped & F(hole_reached & F peg_inserted))``."""

from __future__ import annotations

from hytl_envs.primitives import PrimitiveConfig
from hytl_envs.tasks.model_env import ModelTaskEnv
from hytl_envs.tasks.models.peg_insertion import HyTLPegInsertionTask


class PegInsertionEnv(ModelTaskEnv):
    """Insert a peg into a hole with MAPLE's primitives, under an sc-LTL task formula.

    ## Description
    MAPLE's single-arm peg-in-hole, rebuilt from robosuite 1.5's building blocks (robosuite
    has only a two-arm version; :class:`~hytl_envs.tasks.models.peg_insertion.HyTLPegInsertionTask`):
    a block fixed to the table at world (−0.075, −0.30, 0.90) with a square 6 × 6 cm hole
    running 16 cm through it along world −y (hole centre z 0.90), and a free peg, 20 cm long,
    4 × 4 cm (1 cm clearance per side), with a green handle at its −x end. Grasp the handle,
    bring the peg in line in front of the hole, slide it in.

    ## Action Space
    ``Tuple(Discrete(5), Box(-1, 1, (8,), float32))`` (see :mod:`hytl_envs.primitives`);
    controller goals are clipped to z ≤ 1.00 in this task (MAPLE's setting).
    :class:`hytl_envs.wrappers.FlattenHybridAction` gives the ``Box(-1, 1, (13,))`` form.

    ## Observation Space
    ``Dict(state=Box(27,) float32, ltl=Box(0, V-1, (max_len,), int16))``. ``state``: grip-site
    position (3), hand quaternion (4, xyzw), gripper joint positions (2) and velocities (2),
    then peg position (3), peg quaternion (4, xyzw), handle − grip site (3), hole position
    (3) and the alignment cos, t, d (see Rewards). ``ltl``: token ids of the progressed formula.

    ## Rewards
    With n the hole axis (0, −1, 0), c the hole centre, p the peg centre, v the peg axis:
    t = (c − p) · n, d = ‖n × (p − c)‖, cos = n · v / ‖v‖. ``reward = r_env + r_aff + r_phi``
    per primitive call (each term in ``info``): ``r_env = max(r_reach, r_grasp, r_align,
    r_insert) · 5`` (at most 5), r_reach = 0.10 (1 − tanh(10 ‖eef − handle‖)); r_grasp =
    0.15 while the handle is grasped; r_align = 0.15 + 0.70 (cos_rew + d_rew + 5 t_rew) / 7
    while grasped; r_insert = 1 on success. ``r_aff = −15 (1 − affordance)``; ``r_phi = +1``
    at every call at which the formula is true, −1 when it becomes false.

    ## Starting State
    Panda at ``[0, π/16, 0, −π/2 − π/3, 0, π − 0.2, π/4]`` plus Gaussian joint noise (σ 0.02);
    the peg with x, y ∈ [−0.08, 0.08] around the table centre, yaw ∈ [−157.5°, −22.5°] (its
    far end roughly toward the hole), dropped from 1 cm.

    ## Episode End
    Runs the whole budget of ``horizon`` (150) low-level steps (truncated), as MAPLE's
    episodes: success (``info["is_success"]``, which then stays ``True``) does not end it
    unless ``terminate_on_success=True``. Terminated when the formula progresses to false.

    ## Arguments
    See :class:`hytl_envs.env.HyTLEnv`: ``ltl``, ``reward_phi``, ``terminate_on_success``, ``control_freq``,
    ``horizon``, ``robot``, ``seed``, ``render_mode``, ``max_len``, ``affordance_penalty``.

    ## Task specification
    - Formula (default): ``F(peg_grasped & F(hole_reached & F peg_inserted))``. Any co-safe
      formula over the propositions can be passed as ``ltl=``.
    - ``peg_grasped``: robosuite's grasp check on the handle's geom only.
    - ``hole_reached``: grasped and lined up in front of the hole, cos > 0.95, d < 0.05,
      0.05 < t ≤ 0.35.
    - ``peg_inserted``: MAPLE's success, d < 0.05, −0.05 ≤ t ≤ 0.05, cos > 0.95 (no release
      needed).
    - Keypoints: grasp = [handle] (threshold 3 cm), reach = [hole + 0.3 m along −n] =
      (−0.075, 0, 0.90), push = [].
    - MAPLE's discrete entropy factor for this task, 0.375, is
      :attr:`discrete_entropy_factor`.

    ## Differences from MAPLE
    robosuite wood textures; the peg is dropped from 1 cm (MAPLE does not state it); MAPLE's
    own propositions for this task were not released, so ``hole_reached`` is defined here from
    MAPLE's alignment terms. Grasp and release step counts are retuned for robosuite 1.5's
    slower gripper.

    ## Version History
    - v0: initial version (robosuite 1.5.2, MAPLE's primitives, block, peg and reward).
    """

    model_class = HyTLPegInsertionTask
    propositions = HyTLPegInsertionTask.propositions
    default_ltl = HyTLPegInsertionTask.default_formula
    primitive_config = PrimitiveConfig().replace(**HyTLPegInsertionTask.primitive_overrides)
    discrete_entropy_factor = HyTLPegInsertionTask.discrete_entropy_factor
