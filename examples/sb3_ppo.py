"""Train SB3's PPO on a HyTL task: the envs need nothing from ``hytl_sb3``.

PPO gets the flattened hybrid action (``FlattenHybridAction``: five primitive scores, argmax
picks the primitive, then eight parameters) and the Dict observation (``MultiInputPolicy``;
SB3 feeds the formula's token ids to its MLP as numbers).

    python examples/sb3_ppo.py --steps 2048
"""

from __future__ import annotations

import gymnasium
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, env_id, positive_int, quiet_robosuite
from hytl_envs.wrappers import FlattenHybridAction


def main(steps: int = 2048, env_id: str = "HyTL-Lift-v0", n_steps: int = 256) -> PPO:
    env = make_vec_env(lambda: FlattenHybridAction(gymnasium.make(env_id)), n_envs=1, seed=0)
    model = PPO("MultiInputPolicy", env, n_steps=n_steps, batch_size=64, seed=0, verbose=1)
    model.learn(total_timesteps=steps)
    env.close()
    return model


if __name__ == "__main__":
    parser = ScriptParser(description=__doc__.splitlines()[0])  # a bad argument: one line, exit 2
    parser.add_argument("--steps", type=positive_int, default=2048, help="primitive calls")
    parser.add_argument("--env", type=env_id, default="HyTL-Lift-v0")
    parser.add_verbose()
    arguments = parser.parse_args()
    quiet_robosuite(verbose=arguments.verbose)  # robosuite's warnings and INFO lines off the console
    main(arguments.steps, arguments.env)
