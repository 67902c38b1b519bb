"""Offscreen frames of a robosuite env, in a GL context of its own, made at the first frame.

robosuite 1.5.2's own offscreen renderer (``has_offscreen_renderer=True``) goes wrong in three
ways that the HyTL envs avoid by rendering through :class:`OffscreenRenderer` instead:

- It makes its GL context current once, when it creates it. An env then renders in whichever
  context was made current last: another env's, or, once that env is closed (its context
  destroyed), none, which reads back noise. Here every frame makes its own context current.
- Closing an env frees its MuJoCo render context in whatever GL context is current, possibly
  another env's. Here :meth:`OffscreenRenderer.close` makes its own context current first.
- It creates the context when the env is built. Gymnasium's ``AsyncVectorEnv`` builds one env in
  the parent process to read its spaces; with the parent's EGL initialised, a worker forked from
  it then blocks forever in its first ``MjrContext`` (measured under Mesa's EGL, whether or not
  the parent's contexts were freed first). Made at the first frame, no context is made in the
  parent, and each worker makes its own. A process forked from one that had already rendered
  with EGL cannot render at all: :meth:`OffscreenRenderer.render` refuses there, naming the
  start method to use instead, rather than hang.

robosuite is imported at the first frame, not when this module is imported.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

#: robosuite's EGL context module, whose ``EGL_DISPLAY`` is set once EGL is initialised.
_EGL_MODULE = "robosuite.renderers.context.egl_context"
#: Whether this process was forked from one that had initialised EGL (set in the forked child).
_forked_after_egl = False

#: The one line a process forked after EGL was initialised answers a frame with.
FORKED_AFTER_EGL = (
    "cannot render in this process: it was forked from a process that had already rendered with "
    "EGL, and a new EGL context blocks forever there; start worker processes with 'spawn' or "
    "'forkserver' instead of 'fork', e.g. gymnasium.make_vec(..., vectorization_mode=\"async\", "
    'vector_kwargs={"context": "spawn"})'
)


def _note_fork() -> None:
    """In a forked child: remember whether the parent had initialised EGL."""
    global _forked_after_egl
    egl = sys.modules.get(_EGL_MODULE)
    if egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None:
        _forked_after_egl = True


os.register_at_fork(after_in_child=_note_fork)


class OffscreenRenderer:
    """RGB frames of one robosuite env's cameras (see the module docstring).

    Args:
        sim_env: the robosuite env, built without robosuite's offscreen renderer; its
            ``render_collision_mesh``, ``render_visual_mesh`` and ``render_gpu_device_id`` settings
            are those of the frames.
    """

    def __init__(self, sim_env: Any) -> None:
        self._sim_env = sim_env
        #: robosuite's ``MjRenderContextOffscreen``, made at the first frame.
        self._context: Any = None

    def render(self, camera: str, height: int, width: int) -> np.ndarray:
        """A ``(height, width, 3)`` uint8 frame of ``camera``, top row first.

        Raises:
            RuntimeError: in a process forked from one that had already rendered with EGL.
        """
        if _forked_after_egl:
            raise RuntimeError(FORKED_AFTER_EGL)
        if self._context is None:
            self._context = self._make_context()
        self._context.gl_ctx.make_current()
        frame = self._sim_env.sim.render(width=width, height=height, camera_name=camera)
        return frame[::-1].copy()  # MuJoCo's offscreen buffer is bottom-up

    def close(self) -> None:
        """Free the MuJoCo and GL resources, in this renderer's own GL context (a second call does nothing)."""
        context, self._context = self._context, None
        if context is None:
            return
        context.gl_ctx.make_current()  # MuJoCo frees its objects in the current context
        context.con.free()
        context.gl_ctx.free()
        self._sim_env.sim._render_context_offscreen = None

    def _make_context(self) -> Any:
        from robosuite.utils.binding_utils import MjRenderContextOffscreen

        sim_env = self._sim_env
        # The context registers itself with the simulator, as robosuite's reset would make it.
        context = MjRenderContextOffscreen(sim_env.sim, device_id=sim_env.render_gpu_device_id)
        context.vopt.geomgroup[0] = 1 if sim_env.render_collision_mesh else 0
        context.vopt.geomgroup[1] = 1 if sim_env.render_visual_mesh else 0
        return context
