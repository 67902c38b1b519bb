"""Fixtures of the env tests."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import pytest


@pytest.fixture(scope="session")
def make_robosuite_env() -> Callable[..., Any]:
    """The factory of stock robosuite tasks under the HyTL controller, reset
    (:func:`hytl_envs.simulation.fast_control.stock_robosuite_env`)."""
    from hytl_envs.simulation.fast_control import stock_robosuite_env

    return stock_robosuite_env


@pytest.fixture(scope="session")
def offscreen_rendering() -> None:
    """Skip the test when this machine has no offscreen OpenGL, and only then.

    The probe makes the GL context robosuite renders with (``MUJOCO_GL``: EGL, OSMesa or GLFW,
    as robosuite's ``binding_utils`` sets it); a failure of the test's own rendering is a failure.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # as the tools do before robosuite is first imported
    from robosuite.utils import binding_utils  # noqa: F401  (sets MUJOCO_GL as robosuite renders)

    backend = os.environ.get("MUJOCO_GL", "")
    try:
        if backend == "egl":
            from robosuite.renderers.context.egl_context import EGLGLContext as GLContext
        elif backend == "osmesa":
            from robosuite.renderers.context.osmesa_context import OSMesaGLContext as GLContext
        else:
            from robosuite.renderers.context.glfw_context import GLFWGLContext as GLContext
        context = GLContext(max_width=8, max_height=8)
    except (ImportError, RuntimeError, OSError) as error:  # no GL library, device or display
        pytest.skip(f"no offscreen OpenGL ({backend or 'glfw'}) on this machine: {error}")
    context.free()
