"""RL Baselines3 Zoo hyperparameters for the HyTL flat ids (``HyTL-<Task>-Flat-v0``).

RL Zoo reads a Python module's ``hyperparams`` (one entry per env id) with ``--conf-file``::

    python -m rl_zoo3.train --algo sac --env HyTL-Lift-Flat-v0 --gym-packages hytl_envs \\
        --conf-file hytl_sb3.rl_zoo.sac --num-threads 1

:mod:`hytl_sb3.rl_zoo.sac` is SB3's SAC, :mod:`hytl_sb3.rl_zoo.tqc` sb3-contrib's TQC, both with
``MultiInputPolicy`` on the Dict observation. The settings are this project's CPU profile for
the learning side (``hytl-train --profile cpu``, ``docs/performance.md``): batch 256, learning
rate 3e-4, τ 5e-3, γ 0.99 per primitive call, a 500-call warm-up, 256×256 networks, one
gradient step per primitive call. They are baselines over the flat action (the primitive is
the argmax of five scores, SAC's entropy target is −13), not HyTL's method, which is
``hytl-train --algo hytl``. Plain data, so importing a module imports nothing heavy.
"""

from __future__ import annotations

from typing import Any

from hytl_envs.registration import FLAT_ENV_IDS

#: What SAC and TQC share, per flat id.
OFF_POLICY: dict[str, Any] = {
    "policy": "MultiInputPolicy",
    "n_timesteps": 100_000,  # primitive calls (about 1M low-level steps)
    "learning_rate": 3e-4,
    "buffer_size": 1_000_000,
    "batch_size": 256,
    "learning_starts": 500,
    "tau": 5e-3,
    "gamma": 0.99,
    "train_freq": 1,
    "gradient_steps": 1,
    "policy_kwargs": {"net_arch": [256, 256]},
}


def for_every_flat_id(settings: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """RL Zoo's ``hyperparams``: a copy of ``settings`` for each flat id."""
    return {env_id: {**settings, "policy_kwargs": dict(settings["policy_kwargs"])} for env_id in FLAT_ENV_IDS}
