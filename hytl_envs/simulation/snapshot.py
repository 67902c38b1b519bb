"""Snapshots of a robosuite env's dynamic state, for exact copies of a HyTL env.

A HyTL env is copied (``copy.deepcopy``) or pickled by rebuilding it from its constructor
arguments and then writing back what changed since it was built: the simulator state and the
Python-side state of robosuite's env, robot, controllers and grippers (:func:`capture`,
:func:`restore`). The copy then continues bit-identically (``tests/envs/test_copy.py``).

Why not copy robosuite's objects themselves: robosuite's observables are local functions, which
``pickle`` refuses, and the compiled low-level loop holds views of the simulator's arrays,
which a deep copy turns into separate, stale arrays.

The simulator state is every array of MuJoCo's ``MjData`` whose size is fixed by the model:
the integration state (``qpos``, ``qvel``, ``act``, ``ctrl``, the solver's warm start, ...) and
every quantity derived from it (positions, mass matrix, bias forces: after a step they are those
of the last substep's start, which the next step's controller and the labels read). Contacts,
which live in MuJoCo's arena, are recomputed from the restored positions with ``mj_collision``,
as the last substep computed them; constraint rows (``efc_*``) are recomputed by the next step.

One part of the model changes too: the site colours (``MjModel.site_rgba``), where robosuite's
visualisation toggles hide or show the gripper and robot markers (its ``reset`` hides them).
A copy is rebuilt without a reset, so without them it would draw the markers its original hides.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

#: Scalar fields of ``MjData`` carried along with its arrays.
_DATA_SCALARS = ("time",)


def _is_plain(value: Any) -> bool:
    """Data with no behaviour and no references into robosuite or MuJoCo objects."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype != object
    if isinstance(value, (list, tuple)):
        return all(_is_plain(item) for item in value)
    if isinstance(value, dict):
        return all(isinstance(key, (str, int)) and _is_plain(item) for key, item in value.items())
    return False


def _plain_attributes(obj: Any) -> dict[str, Any]:
    return {name: copy.deepcopy(value) for name, value in vars(obj).items() if _is_plain(value)}


def _restore_attributes(obj: Any, attributes: dict[str, Any]) -> None:
    for name, value in attributes.items():
        current = getattr(obj, name, None)
        if (
            isinstance(current, np.ndarray)
            and isinstance(value, np.ndarray)
            and current.shape == value.shape
            and current.dtype == value.dtype
            and current.flags.writeable
        ):
            # In place: an array that other objects hold (a view, a shared buffer) stays shared.
            np.copyto(current, value)
        else:
            setattr(obj, name, copy.deepcopy(value))


def _stateful_objects(sim_env: Any) -> list[Any]:
    """The robosuite objects whose attributes change while an episode runs, in a fixed order."""
    from robosuite.utils.buffers import Buffer

    objects: list[Any] = [sim_env]
    for robot in sim_env.robots:
        composite = robot.composite_controller
        objects += [robot, composite, *composite.part_controllers.values()]
        objects += [robot.gripper[arm] for arm in sorted(robot.gripper)]
        objects += [value for _, value in sorted(vars(robot).items()) if isinstance(value, Buffer)]
    return objects


def _data_arrays(data: Any) -> dict[str, np.ndarray]:
    arrays = {}
    for name in dir(data):
        if name.startswith("_"):
            continue
        try:
            value = getattr(data, name)
        except Exception:  # properties MuJoCo refuses for this model
            continue
        if isinstance(value, np.ndarray) and value.dtype != object:
            arrays[name] = value
    return arrays


def capture(sim_env: Any) -> dict[str, Any]:
    """The dynamic state of a robosuite env: simulator arrays and robosuite's Python-side state.

    Plain data only (numpy arrays, numbers, strings and containers of them), so it pickles.
    """
    data = sim_env.sim.data._data
    return {
        "data": {name: value.copy() for name, value in _data_arrays(data).items()},
        "site_rgba": sim_env.sim.model._model.site_rgba.copy(),
        "data_scalars": {name: getattr(data, name) for name in _DATA_SCALARS},
        "objects": [_plain_attributes(obj) for obj in _stateful_objects(sim_env)],
        "rng": copy.deepcopy(sim_env.rng.bit_generator.state),
    }


def restore(sim_env: Any, state: dict[str, Any]) -> None:
    """Write a :func:`capture` of an env built with the same arguments into ``sim_env``."""
    import mujoco

    model, data = sim_env.sim.model._model, sim_env.sim.data._data
    current = _data_arrays(data)
    for name, value in state["data"].items():
        target = current.get(name)
        # Arena arrays (contacts, constraint rows) are sized by the current state: skipped.
        if target is not None and target.shape == value.shape and target.dtype == value.dtype:
            np.copyto(target, value)
    for name, value in state["data_scalars"].items():
        setattr(data, name, value)
    np.copyto(model.site_rgba, state["site_rgba"])
    mujoco.mj_collision(model, data)
    objects = _stateful_objects(sim_env)
    if len(objects) != len(state["objects"]):
        raise ValueError("the snapshot is of a robosuite env with other robots")
    for obj, attributes in zip(objects, state["objects"], strict=True):
        _restore_attributes(obj, attributes)
    # In place: the placement samplers hold the same generator object as the env.
    sim_env.rng.bit_generator.state = copy.deepcopy(state["rng"])
