"""``HyTL-Stack-v0``: put cubeA on cubeB, specified as ``F(cube_grasped & F cube_stacked)``."""

from __future__ import annotations

from hytl_envs.primitives import PrimitiveConfig
from hytl_envs.tasks.model_env import ModelTaskEnv
from hytl_envs.tasks.models.stack import HyTLStackTask


class StackEnv(ModelTaskEnv):
    """Stack a red cube on a green one with MAPLE's primitives, under an sc-LTL task formula.

    ## Description
    robosuite 1.5's Stack (a Panda arm, cubeA of half-size 0.02 m, cubeB of half-size
    0.025 m) on MAPLE's table (offset (-0.075, 0, 0.8): table top at z = 0.80), with MAPLE's
    staged reward and success test (:class:`~hytl_envs.tasks.models.stack.HyTLStackTask`).
    A grasp, a reach over cubeB and a release solve it.

    ## Action Space
    ``Tuple(Discrete(5), Box(-1, 1, (8,), float32))``: the primitive (atomic, reach, grasp,
    push, release) and its padded parameters (see :mod:`hytl_envs.primitives`);
    :class:`hytl_envs.wrappers.FlattenHybridAction` gives the ``Box(-1, 1, (13,))`` form.

    ## Observation Space
    ``Dict(state=Box(34,) float32, ltl=Box(0, V-1, (max_len,), int16))``. ``state``: grip-site
    position (3), hand quaternion (4, xyzw), gripper joint positions (2) and velocities (2),
    then cubeA position (3), cubeA quaternion (4), cubeB position (3), cubeB quaternion (4),
    cubeA − grip site (3), cubeB − grip site (3), cubeB − cubeA (3). ``ltl``: token ids of the
    *progressed* formula, padded with 0.

    ## Rewards
    ``reward = r_env + r_aff + r_phi`` per primitive call (each term in ``info``). ``r_env`` is
    MAPLE's staged reward at the primitive's last low-level step, ``max(r_reach, r_lift,
    r_stack) · 5 / 3`` (at most 7.5): r_reach = 0.25 (1 − tanh(10 ‖eef − A‖)) + 0.25 while A
    is grasped; r_lift = 1 + 0.5 (1 − tanh(‖A_xy − B_xy‖)) once A's centre is above z 0.84;
    r_stack = 2.5 when lifted and touching B, + 2.0 once released. ``r_aff = −15 (1 −
    affordance)``; ``r_phi = +1`` at every call at which the formula is true, −1 when it becomes false.

    ## Starting State
    Panda at ``[0, π/16, 0, −π/2 − π/3, 0, π − 0.2, π/4]`` plus Gaussian joint noise (σ 0.02);
    both cubes uniformly with x, y ∈ [−0.08, 0.08] around the table centre, random yaw, not
    overlapping, dropped from 1 cm.

    ## Episode End
    Runs the whole budget of ``horizon`` (150) low-level steps (truncated), as MAPLE's
    episodes: success (``info["is_success"]``, which then stays ``True``) does not end it
    unless ``terminate_on_success=True``. Terminated when the formula progresses to false.

    ## Arguments
    See :class:`hytl_envs.env.HyTLEnv`: ``ltl``, ``reward_phi``, ``terminate_on_success``, ``control_freq``,
    ``horizon``, ``robot``, ``seed``, ``render_mode``, ``max_len``, ``affordance_penalty``.

    ## Task specification
    - Formula (default): ``F(cube_grasped & F cube_stacked)``. Any co-safe formula over the
      propositions can be passed as ``ltl=``.
    - ``cube_grasped``: robosuite's grasp check on cubeA (both finger pads touching it).
    - ``cube_stacked``: MAPLE's success, cubeA lifted (centre above z 0.84), touching cubeB
      and not grasped (``r_stack > 2.5``).
    - Keypoints: grasp = [cubeA], reach = [cubeB], push = [].

    ## Differences from MAPLE
    None in geometry, reward or success. robosuite 1.5's stock Stack differs from MAPLE's (its
    stack stage pays 2.0 only once released, and it scales by ``/ 2``): MAPLE's is used, since
    the paper's numbers are on it. The grasp and release step counts are retuned for
    robosuite 1.5's slower gripper (:class:`~hytl_envs.primitives.PrimitiveConfig`).

    ## Version History
    - v0: initial version (robosuite 1.5.2, MAPLE's primitives, geometry and reward).
    """

    model_class = HyTLStackTask
    propositions = HyTLStackTask.propositions
    default_ltl = HyTLStackTask.default_formula
    primitive_config = PrimitiveConfig().replace(**HyTLStackTask.primitive_overrides)
    discrete_entropy_factor = HyTLStackTask.discrete_entropy_factor
