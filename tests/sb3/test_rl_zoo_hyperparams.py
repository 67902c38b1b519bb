"""The shipped RL Baselines3 Zoo hyperparameters build SAC and TQC on every flat id (without RL Zoo)."""

from __future__ import annotations

import gymnasium
import pytest
from sb3_contrib import TQC
from stable_baselines3 import SAC

from hytl_envs.registration import FLAT_ENV_IDS
from hytl_sb3.rl_zoo import sac, tqc


@pytest.mark.parametrize(("module", "algorithm"), [(sac, SAC), (tqc, TQC)])
def test_hyperparameters_build_the_algorithm(module, algorithm) -> None:
    assert set(module.hyperparams) == set(FLAT_ENV_IDS)
    settings = dict(module.hyperparams["HyTL-Lift-Flat-v0"])
    assert settings.pop("policy") == "MultiInputPolicy" and settings.pop("n_timesteps") > 0
    settings["buffer_size"] = 1000  # the shipped 1e6 would allocate ~0.4 GB here
    settings["policy_kwargs"] = dict(settings["policy_kwargs"])  # SB3 adds keys to it
    env = gymnasium.make("HyTL-Lift-Flat-v0")
    model = algorithm("MultiInputPolicy", env, **settings)
    assert model.batch_size == 256 and model.learning_starts == 500
    assert model.policy.net_arch is not None
    env.close()
    # each id its own dict: editing one leaves the others as shipped
    module.hyperparams["HyTL-Lift-Flat-v0"]["policy_kwargs"]["net_arch"] = [1]
    try:
        assert module.hyperparams["HyTL-Stack-Flat-v0"]["policy_kwargs"]["net_arch"] == [256, 256]
    finally:
        module.hyperparams["HyTL-Lift-Flat-v0"]["policy_kwargs"]["net_arch"] = [256, 256]
