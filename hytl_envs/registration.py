"""Gymnasium registration of the HyTL task ids (string entry points: no robosuite at import)."""

from __future__ import annotations

import gymnasium

#: id -> entry point of every task in the suite.
ENV_IDS: dict[str, str] = {
    "HyTL-Lift-v0": "hytl_envs.tasks.lift:LiftEnv",
}


def register_envs() -> None:
    """Register every HyTL id with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
