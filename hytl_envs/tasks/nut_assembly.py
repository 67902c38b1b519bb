"""``HyTL-NutAssembly-v0``: the round nut onto the round peg,
specified as ``F(nut_reached & F(nut_grasped & F nut_on_peg))``."""

from __future__ import annotations

from hytl_envs.primitives import PrimitiveConfig
from hytl_envs.tasks.model_env import ModelTaskEnv
from hytl_envs.tasks.models.nut_assembly import HyTLNutAssemblyTask


class NutAssemblyEnv(ModelTaskEnv):
    """Fit the round nut over the round peg with MAPLE's primitives, under an sc-LTL formula.

    ## Description
    MAPLE's round-nut assembly on robosuite 1.5
    (:class:`~hytl_envs.tasks.models.nut_assembly.HyTLNutAssemblyTask`): robosuite's round
    nut (a ring of 8 boxes with a handle 0.06 m along its local +x) and MAPLE's arena, whose
    pegs are moved nearer and shortened: square peg half (0.016, 0.016, 0.05) at
    (0.05, 0.1, 0.85), round peg radius 0.02, half-height 0.05 at (0.05, −0.1, 0.85), so both
    stand 10 cm out of the table top (z 0.80). Grasp the handle, carry the ring over the round
    peg, lower it and let go.

    ## Action Space
    ``Tuple(Discrete(5), Box(-1, 1, (8,), float32))`` (see :mod:`hytl_envs.primitives`);
    :class:`hytl_envs.wrappers.FlattenHybridAction` gives the ``Box(-1, 1, (13,))`` form.

    ## Observation Space
    ``Dict(state=Box(25,) float32, ltl=Box(0, V-1, (max_len,), int16))``. ``state``: grip-site
    position (3), hand quaternion (4, xyzw), gripper joint positions (2) and velocities (2),
    then the nut's position (3) and quaternion (4, xyzw), and the nut's pose in the gripper
    frame, position (3) and quaternion (4). ``ltl``: token ids of the progressed formula.

    ## Rewards
    ``reward = r_env + r_aff + r_phi`` per primitive call (each term in ``info``). ``r_env =
    (on_peg + max(r_reach, r_grasp, r_lift, r_hover)) · 5`` (at most 5): r_reach = 0.1 (1 −
    tanh(10 d_handle)); r_grasp = 0.35 while grasped; r_lift = 0.35 + 0.15 (1 − tanh(15
    max(0.925 − nut_z, 0))) while grasped; r_hover = r_lift + 0.2 (1 − tanh(10 ‖peg_xy −
    nut_xy‖)); the staged terms are 0 once on the peg. ``r_aff = −15 (1 − affordance)`` (grasp
    threshold 6 cm, as MAPLE's); ``r_phi = +1`` at every call at which the formula is true, −1 when it becomes false.

    ## Starting State
    Panda at ``[0, π/16, 0, −π/2 − π/3, 0, π − 0.2, π/4]`` plus Gaussian joint noise (σ 0.02);
    the nut at world x ∈ [−0.19, −0.185], y ∈ [−0.225, −0.11], random yaw, dropped from 2 cm.

    ## Episode End
    Runs the whole budget of ``horizon`` (150) low-level steps (truncated), as MAPLE's
    episodes: success (``info["is_success"]``, which then stays ``True``) does not end it
    unless ``terminate_on_success=True``. Terminated when the formula progresses to false.

    ## Arguments
    See :class:`hytl_envs.env.HyTLEnv`: ``ltl``, ``reward_phi``, ``terminate_on_success``, ``control_freq``,
    ``horizon``, ``robot``, ``seed``, ``render_mode``, ``max_len``, ``affordance_penalty``.

    ## Task specification
    - Formula (default): ``F(nut_reached & F(nut_grasped & F nut_on_peg))``. Any co-safe
      formula over the propositions can be passed as ``ltl=``.
    - ``nut_reached``: the grip site within 3 cm of the nut's handle.
    - ``nut_grasped``: robosuite's grasp check on the nut (both finger pads touching it).
    - ``nut_on_peg``: MAPLE's success, the nut's centre within 3 cm (|dx|, |dy|) of the round
      peg's axis, below z 0.85, and the grip site more than ~4.2 cm from it (released).
    - Keypoints: grasp = [nut centre] (threshold 6 cm), reach = [(peg_x, peg_y, 0.95)],
      push = [].

    ## Differences from MAPLE
    Only the round nut is in the model (MAPLE's and stock's Round variant also build the square
    nut and throw it off the table at every reset); the lift target is MAPLE's table + 0.15
    (stock robosuite: + 0.2), a height the 0.95 m lift height of the primitives reaches. The
    reward is not halved (one nut). Grasp and release step counts are retuned for robosuite
    1.5's slower gripper.

    ## Version History
    - v0: initial version (robosuite 1.5.2, MAPLE's primitives, pegs and reward).
    """

    model_class = HyTLNutAssemblyTask
    propositions = HyTLNutAssemblyTask.propositions
    default_ltl = HyTLNutAssemblyTask.default_formula
    primitive_config = PrimitiveConfig().replace(**HyTLNutAssemblyTask.primitive_overrides)
    discrete_entropy_factor = HyTLNutAssemblyTask.discrete_entropy_factor
