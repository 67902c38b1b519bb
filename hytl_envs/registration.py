"""Gymnasium registration of the HyTL task ids, read from the task declarations.

Every entry comes from :data:`hytl_envs.tasks.TASKS`; entry points are strings, so registering
imports no robosuite.
"""

from __future__ import annotations

import gymnasium

from hytl_envs.tasks import TASKS

#: id -> entry point of every task in the suite.
ENV_IDS: dict[str, str] = {env_id: task.entry_point for env_id, task in TASKS.items()}

#: Largest shaped task reward ``r_env`` of each task, used to normalise learning curves.
MAX_TASK_REWARD: dict[str, float] = {env_id: task.max_task_reward for env_id, task in TASKS.items()}


def register_envs() -> None:
    """Register every HyTL id with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
