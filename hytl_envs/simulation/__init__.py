"""Fast simulation of the HyTL envs: a compiled low-level control step with robosuite's physics.

Importing this package is cheap; robosuite and numba are imported when a
:class:`FastController` is built.
"""

from hytl_envs.simulation.fast_control import FastController

__all__ = ["FastController"]
