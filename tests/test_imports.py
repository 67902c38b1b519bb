"""Dependency direction: ``import hytl_envs`` stays cheap and free of torch, SB3 and robosuite."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium


def test_import_hytl_envs_pulls_no_heavy_dependency() -> None:
    code = (
        "import json, sys; import hytl_envs, hytl_envs.ltl; "
        "print(json.dumps(sorted(m for m in ('torch', 'stable_baselines3', 'robosuite', 'mujoco', 'hytl_sb3') "
        "if m in sys.modules)))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def test_ids_are_registered_on_import() -> None:
    import hytl_envs
    from hytl_envs.registration import ENV_IDS

    assert ENV_IDS
    for env_id, entry_point in ENV_IDS.items():
        assert gymnasium.registry[env_id].entry_point == entry_point
    hytl_envs.register_envs()  # idempotent
