"""Train SB3's PPO on a HyTL task's flat id: the envs need nothing from ``hytl_sb3``.

``HyTL-Lift-Flat-v0`` is the task with the flat ``Box(-1, 1, (13,))`` action
(:mod:`hytl_envs.actions`: five primitive scores, argmax picks the primitive, then eight
parameters) and the Dict observation (``MultiInputPolicy``; SB3 feeds the formula's token ids to
its MLP as numbers). One torch thread, as ``hytl-train`` (small networks on a shared CPU).

    python examples/sb3_ppo.py --steps 2048
"""

from __future__ import annotations

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, env_id, positive_int, quiet_robosuite


def main(steps: int = 2048, env_id: str = "HyTL-Lift-Flat-v0", n_steps: int = 256, threads: int = 1) -> PPO:
    torch.set_num_threads(threads)
    env = make_vec_env(env_id, n_envs=1, seed=0)
    model = PPO("MultiInputPolicy", env, n_steps=n_steps, batch_size=64, seed=0, verbose=1)
    model.learn(total_timesteps=steps)
    env.close()
    return model


if __name__ == "__main__":
    parser = ScriptParser(description=__doc__.splitlines()[0])  # a bad argument: one line, exit 2
    parser.add_argument("--steps", type=positive_int, default=2048, help="primitive calls")
    parser.add_argument("--env", type=env_id, default="HyTL-Lift-Flat-v0")
    parser.add_argument(
        "--threads", type=positive_int, default=1, help="torch threads (default 1, as hytl-train)"
    )
    parser.add_verbose()
    arguments = parser.parse_args()
    quiet_robosuite(verbose=arguments.verbose)  # robosuite's warnings and INFO lines off the console
    main(arguments.steps, arguments.env, threads=arguments.threads)
