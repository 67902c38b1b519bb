"""The Gymnasium docstring of a HyTL task env: the sections every task shares, written once."""

from __future__ import annotations

import inspect
import textwrap

_ACTION_SPACE = """\
``Tuple(Discrete(5), Box(-1, 1, (8,), float32))``: the primitive (atomic, reach, grasp,
push, release) and its padded parameters (see :mod:`hytl_envs.primitives`); parameters
outside [-1, 1] are clipped, NaN/inf raise ``ValueError``.{note}
Every task is also registered as ``HyTL-<Task>-Flat-v0`` (e.g. ``HyTL-Lift-Flat-v0``), the
same env built with ``action_space="flat"``: its action space is ``Box(-1, 1, (13,),
float32)``, five primitive scores (the argmax picks the primitive) then the eight parameters
(:mod:`hytl_envs.actions`), and ``env.unwrapped.action_space`` is that ``Box`` too. Use that id
with tools that take an id and a ``Box`` action (SB3's algorithms, RL Baselines3 Zoo,
torchrl's ``GymEnv``, Tianshou). :class:`hytl_envs.wrappers.FlattenHybridAction` flattens a
hybrid env the same way. SB3's ``check_env`` fails on this ``Tuple`` action (a numpy
``inhomogeneous shape`` error: SB3 supports no ``Tuple`` actions) and passes on the flat id."""

_OBSERVATION_SPACE = """\
``Dict(state=Box({state_dim},) float32, ltl=Box(0, V-1, (max_len,), int16))``. ``state``:
grip-site position (3, world frame), hand quaternion (4, xyzw), gripper joint positions (2)
and velocities (2), then {objects}. ``ltl``: token ids of the *progressed* formula, padded
with 0. With ``time_feature=True``, ``state`` has one value more at its end: the share of the
low-level budget left."""

_AFFORDANCE_AND_FORMULA_REWARDS = """\
``r_aff = −15 (1 − affordance)``; ``r_phi = +1`` at every call at which the progressed
formula is true, −1 when it becomes false."""

_STARTING_ROBOT = """\
Panda at ``[0, π/16, 0, −π/2 − π/3, 0, π − 0.2, π/4]`` plus Gaussian joint noise (σ 0.02);"""

_EPISODE_END = """\
Runs the whole budget of ``horizon`` (150) low-level steps (truncated), as MAPLE's
episodes: success (``info["is_success"]``, which then stays ``True``) does not end it
unless ``terminate_on_success=True``. Terminated when the formula progresses to false."""

#: The *Info* section of every task's docstring: what each of :data:`hytl_envs.env.INFO_KEYS` holds.
INFO = """\
The same keys after :meth:`reset` and after every step (``hytl_envs.env.INFO_KEYS``), so that
a vector env merges them into one typed array per key and Minari's
``DataCollector(record_infos=True)`` records them:

- ``r_env``, ``r_aff``, ``r_phi``: the reward's three terms (``float64``, summing to it);
- ``affordance``: the primitive's affordance score in [0, 1] (``float64``);
- ``label_vector``: the propositions that hold, a ``bool`` array with one value per proposition
  in ``env.unwrapped.propositions``' order (``env.unwrapped.label_names(vector)`` gives the
  names);
- ``ltl``: the progressed formula, as text; ``primitive``: the primitive's name;
- ``primitive_reached``: whether the primitive reached its target; ``is_success``: whether the
  formula is true (each a 0-d ``bool`` array: ``bool(info["is_success"])``);
- ``low_level_steps``: this call's low-level control steps; ``episode_low_level_steps``: the
  episode's so far (``int64``);
- ``eef_pos``: the grip site's position (``float64`` array of 3, world frame).

After :meth:`reset`, where no primitive has run: ``r_env``, ``r_aff``, ``r_phi`` and
``affordance`` are 0, ``primitive`` is ``""``, both flags are false and both counts are 0."""

_ARGUMENTS = """\
See :class:`hytl_envs.env.HyTLEnv`: ``ltl``, ``reward_phi``, ``terminate_on_success``,
``time_feature``, ``control_freq``, ``horizon``, ``robot``, ``seed``, ``render_mode``, ``max_len``,
``affordance_penalty``, ``render_camera``, ``render_size``, ``fast``, ``action_space``."""


def env_docstring(
    summary: str,
    *,
    description: str,
    state_dim: int,
    objects: str,
    rewards: str,
    starting_state: str,
    specification: str,
    differences: str | None = None,
    version: str,
    action_note: str = "",
) -> str:
    """The Gymnasium docstring of a task env, its sections in Gymnasium's order.

    The task gives what is its own; the rest (the action space, the robot part of the state,
    ``r_aff`` and ``r_phi``, the robot's start, the episode end, the info, the arguments) is the same
    in every task and written once here.

    Args:
        summary: the first line.
        description: the scene and what solves the task.
        state_dim: the size of the state vector.
        objects: the task's object state, after the robot part.
        rewards: ``r_env`` and anything task-specific about the reward.
        starting_state: where the objects start.
        specification: the formula, the propositions and the keypoints.
        differences: the differences from MAPLE's task, if any.
        version: what the first version is built on, after "robosuite 1.5.2, ".
        action_note: a task-specific note on the action space.
    """
    sections = {
        "Description": description,
        "Action Space": _ACTION_SPACE.format(note=f"\n{action_note}" if action_note else ""),
        "Observation Space": textwrap.fill(
            " ".join(_OBSERVATION_SPACE.format(state_dim=state_dim, objects=objects).split()), width=92
        ),
        "Rewards": f"{inspect.cleandoc(rewards)}\n{_AFFORDANCE_AND_FORMULA_REWARDS}",
        "Starting State": f"{_STARTING_ROBOT}\n{inspect.cleandoc(starting_state)}",
        "Episode End": _EPISODE_END,
        "Info": INFO,
        "Arguments": _ARGUMENTS,
        "Task specification": specification,
        "Differences from MAPLE": differences,
        "Version History": f"- v0: initial version (robosuite 1.5.2, {version}).",
    }
    parts = [summary]
    parts += [f"## {title}\n{inspect.cleandoc(text)}" for title, text in sections.items() if text is not None]
    return "\n\n".join(parts)
