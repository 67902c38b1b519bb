"""Dependency direction: ``import hytl_envs`` stays cheap and free of torch, SB3, robosuite and numba."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium


def test_import_hytl_envs_pulls_no_heavy_dependency() -> None:
    code = (
        "import json, sys; import hytl_envs, hytl_envs.console, hytl_envs.ltl, hytl_envs.env, hytl_envs.primitives, "
        "hytl_envs.registration, hytl_envs.scripted, hytl_envs.simulation, hytl_envs.tasks, hytl_envs.wrappers; "
        "heavy = ('torch', 'stable_baselines3', 'robosuite', 'mujoco', 'numba', 'hytl_sb3'); "
        "print(json.dumps(sorted(m for m in heavy if m in sys.modules)))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def test_ids_are_registered_on_import() -> None:
    import hytl_envs
    from hytl_envs.registration import ENV_IDS

    assert ENV_IDS
    for env_id, entry_point in ENV_IDS.items():
        assert gymnasium.registry[env_id].entry_point == entry_point
        assert isinstance(entry_point, str)
    hytl_envs.register_envs()  # idempotent
    assert hytl_envs.__version__


def test_the_registry_reads_the_task_declarations() -> None:
    from hytl_envs.registration import ENV_IDS, MAX_TASK_REWARD
    from hytl_envs.scripted import POLICIES
    from hytl_envs.tasks import TASKS

    assert list(ENV_IDS) == list(MAX_TASK_REWARD) == list(POLICIES) == list(TASKS)
    assert MAX_TASK_REWARD == {
        "HyTL-Lift-v0": 5.0,
        "HyTL-Stack-v0": 7.5,
        "HyTL-NutAssembly-v0": 5.0,
        "HyTL-Cleanup-v0": 10.0,
        "HyTL-PegInsertion-v0": 5.0,
    }
    for env_id, task in TASKS.items():
        assert ENV_IDS[env_id] == task.entry_point
        assert POLICIES[env_id].__name__ == task.scripted_policy
