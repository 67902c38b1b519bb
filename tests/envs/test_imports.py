"""Dependency direction: ``import hytl_envs`` stays cheap and free of torch, SB3, robosuite and numba."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium
from gymnasium.envs.registration import load_env_creator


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


#: What the registry must hold, written out (not rebuilt from ``TASKS``, which would compare
#: the registry with itself): the ids, in order, with their entry points and scripted policies.
REGISTERED = {
    "HyTL-Lift-v0": ("hytl_envs.tasks.lift:LiftEnv", "LiftPolicy", 5.0),
    "HyTL-Stack-v0": ("hytl_envs.tasks.stack:StackEnv", "StackPolicy", 7.5),
    "HyTL-NutAssembly-v0": ("hytl_envs.tasks.nut_assembly:NutAssemblyEnv", "NutAssemblyPolicy", 5.0),
    "HyTL-Cleanup-v0": ("hytl_envs.tasks.cleanup:CleanupEnv", "CleanupPolicy", 10.0),
    "HyTL-PegInsertion-v0": ("hytl_envs.tasks.peg_insertion:PegInsertionEnv", "PegInsertionPolicy", 5.0),
}


def test_the_registry_holds_every_task_with_its_entry_point_policy_and_reward() -> None:
    from hytl_envs.registration import ENV_IDS, MAX_TASK_REWARD
    from hytl_envs.scripted import POLICIES

    assert list(ENV_IDS) == list(MAX_TASK_REWARD) == list(POLICIES) == list(REGISTERED)
    for env_id, (entry_point, policy, max_reward) in REGISTERED.items():
        assert ENV_IDS[env_id] == entry_point
        assert POLICIES[env_id].__name__ == policy
        assert MAX_TASK_REWARD[env_id] == max_reward
        # the entry point resolves to the task's env class, which declares this id
        assert load_env_creator(entry_point).task.env_id == env_id
