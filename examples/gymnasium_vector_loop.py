"""A plain Gymnasium vector-env loop over a HyTL task, with the natural hybrid action.

No wrapper and no RL library: ``gymnasium.make_vec`` batches the Dict observation and the
``Tuple(Discrete(5), Box(8))`` action; each sub-env resets itself when its episode ends
(``autoreset_mode`` NEXT_STEP, Gymnasium's default). The step after an episode's end is that
sub-env's reset: its ``info`` is the reset's, in which the step counts are 0, so
``infos["low_level_steps"]`` is there even when every sub-env resets at once. No torch here,
so no threads to set.

    python examples/gymnasium_vector_loop.py --envs 2 --calls 50
"""

from __future__ import annotations

import gymnasium
import numpy as np

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, env_id, positive_int, quiet_robosuite


def main(envs: int = 2, calls: int = 50, env_id: str = "HyTL-Lift-v0") -> dict[str, float]:
    vector_env = gymnasium.make_vec(env_id, num_envs=envs, vectorization_mode="sync")
    observations, _ = vector_env.reset(seed=0)
    vector_env.action_space.seed(0)
    low_level_steps, episodes, successes, returns = 0, 0, 0, np.zeros(envs)
    for _ in range(calls):
        primitives, parameters = vector_env.action_space.sample()
        observations, rewards, terminated, truncated, infos = vector_env.step((primitives, parameters))
        returns += rewards
        low_level_steps += int(np.sum(infos["low_level_steps"]))
        for index in np.flatnonzero(terminated | truncated):
            episodes += 1
            successes += bool(infos["is_success"][index])
            print(f"env {index}: episode return {returns[index]:.2f}, formula {infos['ltl'][index]}")
            returns[index] = 0.0
    print(f"token ids of env 0's progressed formula: {observations['ltl'][0].tolist()}")
    vector_env.close()
    summary = {"low_level_steps": low_level_steps, "episodes": episodes, "successes": successes}
    print(summary)
    return summary


if __name__ == "__main__":
    parser = ScriptParser(description=__doc__.splitlines()[0])  # a bad argument: one line, exit 2
    parser.add_argument("--envs", type=positive_int, default=2)
    parser.add_argument(
        "--calls", type=positive_int, default=50, help="vector steps (primitive calls per env)"
    )
    parser.add_argument("--env", type=env_id, default="HyTL-Lift-v0")
    parser.add_verbose()
    arguments = parser.parse_args()
    quiet_robosuite(verbose=arguments.verbose)  # robosuite's warnings and INFO lines off the console
    main(arguments.envs, arguments.calls, arguments.env)
