"""Train sb3-contrib's TQC on a HyTL task's flat id.

TQC (truncated quantile critics) is an off-policy algorithm for ``Box`` actions, so it takes
the flat ids' ``Box(-1, 1, (13,))`` action (``HyTL-Lift-Flat-v0``: the task built with
``action_space="flat"``) as it is. The replay buffer keeps the token ids in their int16 dtype.

One torch thread, as ``hytl-train``: the networks are small, and on a shared CPU torch's
default of one thread per core made TQC 18× slower (0.9 against 16.1 steps/s on 2 busy cores).

    python examples/sb3_contrib_tqc.py --steps 1000
"""

from __future__ import annotations

import gymnasium
import torch
from sb3_contrib import TQC

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, env_id, positive_int, quiet_robosuite


def main(
    steps: int = 1000, env_id: str = "HyTL-Lift-Flat-v0", learning_starts: int = 100, threads: int = 1
) -> TQC:
    torch.set_num_threads(threads)
    env = gymnasium.make(env_id)
    model = TQC("MultiInputPolicy", env, learning_starts=learning_starts, batch_size=64, seed=0, verbose=1)
    model.learn(total_timesteps=steps)
    env.close()
    return model


if __name__ == "__main__":
    parser = ScriptParser(description=__doc__.splitlines()[0])  # a bad argument: one line, exit 2
    parser.add_argument("--steps", type=positive_int, default=1000, help="primitive calls")
    parser.add_argument("--env", type=env_id, default="HyTL-Lift-Flat-v0")
    parser.add_argument(
        "--threads", type=positive_int, default=1, help="torch threads (default 1, as hytl-train)"
    )
    parser.add_verbose()
    arguments = parser.parse_args()
    quiet_robosuite(verbose=arguments.verbose)  # robosuite's warnings and INFO lines off the console
    main(arguments.steps, arguments.env, threads=arguments.threads)
