"""Gymnasium registration of the HyTL task ids (string entry points: no robosuite at import)."""

from __future__ import annotations

import gymnasium

#: id -> entry point of every task in the suite.
ENV_IDS: dict[str, str] = {
    "HyTL-Lift-v0": "hytl_envs.tasks.lift:LiftEnv",
    "HyTL-Stack-v0": "hytl_envs.tasks.stack:StackEnv",
    "HyTL-NutAssembly-v0": "hytl_envs.tasks.nut_assembly:NutAssemblyEnv",
    "HyTL-Cleanup-v0": "hytl_envs.tasks.cleanup:CleanupEnv",
    "HyTL-PegInsertion-v0": "hytl_envs.tasks.peg_insertion:PegInsertionEnv",
}


def register_envs() -> None:
    """Register every HyTL id with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


#: Largest shaped task reward ``r_env`` of each task (tasks.md), used to normalise learning curves.
MAX_TASK_REWARD: dict[str, float] = {
    "HyTL-Lift-v0": 5.0,
    "HyTL-Stack-v0": 7.5,
    "HyTL-NutAssembly-v0": 5.0,
    "HyTL-Cleanup-v0": 10.0,
    "HyTL-PegInsertion-v0": 5.0,
}
