"""The arm the behaviour primitives drive: a single-arm robosuite env under absolute OSC_POSE.

:func:`controller_config` is the one controller setting of every HyTL env, and
:class:`RobosuiteArm` the one place where a low-level control step is taken: in the compiled
loop of :class:`~hytl_envs.simulation.FastController` where it can run, else (the one fallback)
with robosuite's own ``env.step``.

robosuite is imported when these are called, not when this module is imported.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from hytl_envs import primitives


def controller_config(robot: str = "Panda") -> dict[str, Any]:
    """robosuite 1.5 composite controller config: OSC_POSE, absolute goals in the world frame.

    MAPLE's gains (kp 150, damping ratio 1) are robosuite's defaults. Goal clipping and the
    top-down orientation are done by the primitives, since robosuite 1.5's OSC refuses
    position and orientation limits.
    """
    from robosuite.controllers import load_composite_controller_config

    config = load_composite_controller_config(robot=robot)  # the robot's default BASIC config
    for part in config["body_parts"].values():
        if part.get("type") == "OSC_POSE":
            part["input_type"] = "absolute"
            part["input_ref_frame"] = "world"
    return config


class RobosuiteArm:
    """The :class:`hytl_envs.primitives.Arm` of a single-arm robosuite env.

    :meth:`step` takes one low-level control step. With :attr:`fast` on (the default) it runs
    :class:`hytl_envs.simulation.FastController`: the 50 MuJoCo substeps of a control step in one
    compiled function with exactly the physics of robosuite's ``env.step`` (the same OSC_POSE
    maths, gripper actuation and call sequence; tests compare joint positions), and none of the
    observables, reward or done flag robosuite also computes at every control step: the HyTL env
    reads the simulator state once per primitive call. With :attr:`fast` off it calls robosuite's
    ``env.step`` itself. The compiled loop needs Linux, numpy's bundled OpenBLAS (to reproduce
    ``np.dot`` bit for bit) and a single fixed-base arm on OSC_POSE; where it cannot be built the
    arm warns and uses ``env.step``.

    Args:
        sim_env: the robosuite env.
        fast: take control steps with the compiled loop (else with robosuite's ``env.step``).
    """

    def __init__(self, sim_env: Any, fast: bool = True) -> None:
        from hytl_envs.simulation import FastController

        self._sim_env = sim_env
        self._robot = sim_env.robots[0]
        self._site_id = self._robot.eef_site_id[self._robot.arms[0]]
        self._action = np.zeros(self._robot.action_dim)
        self._compiled: FastController | None = None
        self._unavailable = "built with fast=False"
        if fast:
            try:
                self._compiled = FastController(sim_env)
            except (RuntimeError, ValueError) as error:
                self._unavailable = str(error)
                warnings.warn(
                    f"fast low-level loop unavailable ({error}); using robosuite's env.step", stacklevel=3
                )
        self._fast = self._compiled is not None

    @property
    def fast(self) -> bool:
        """Whether control steps run in the compiled loop (``False``: robosuite's ``env.step``)."""
        return self._fast

    @fast.setter
    def fast(self, value: bool) -> None:
        if value and self._compiled is None:
            raise RuntimeError(f"the fast low-level loop is unavailable here: {self._unavailable}")
        self._fast = bool(value)

    def state(self) -> dict[str, Any]:
        """What changes as the arm steps, besides the simulator: for copies of the env."""
        compiled = None if self._compiled is None else self._compiled.state()
        return {"fast": self._fast, "compiled": compiled}

    def set_state(self, state: dict[str, Any]) -> None:
        """Take the :meth:`state` of an arm on an env built with the same arguments."""
        self.fast = state["fast"]
        if self._compiled is not None and state["compiled"] is not None:
            self._compiled.set_state(state["compiled"])

    @property
    def _data(self) -> Any:
        return self._sim_env.sim.data._data

    def eef_pos(self) -> np.ndarray:
        return self._data.site_xpos[self._site_id].copy()

    def eef_yaw(self) -> float:
        return primitives.yaw_of_rotation(self._data.site_xmat[self._site_id].reshape(3, 3))

    def step(self, goal_pos: np.ndarray, goal_yaw: float, gripper: float) -> None:
        action = self._action
        action[0:3] = goal_pos
        action[3:6] = primitives.top_down_rotvec(goal_yaw)
        action[6] = gripper
        if self._fast:
            self._compiled.step(action)  # type: ignore[union-attr]
            return
        if self._compiled is not None:
            # robosuite's env.step reads the observables the compiled steps left behind
            self._compiled.refresh_observations()
        self._sim_env.step(action)
