"""Roll out a HyTL task in torchrl: ``GymEnv`` on a flat id, with typed info values.

torchrl's ``GymEnv`` takes the flat ids (``HyTL-Lift-Flat-v0``: a ``Box(-1, 1, (13,))``
action) as they are; its specs pass ``check_env_specs``. ``info`` keys are read with
``default_info_dict_reader``, given each key's spec: the envs return ``is_success`` as a 0-d
``bool`` array and ``low_level_steps`` as an ``int64`` (the reader needs numpy values: it reads
their ``dtype``). The token ids arrive as ``int16`` (``ltl``):
cast them (``DTypeCastTransform``) before a ``CatTensors`` that joins them to the float state.
One torch thread, as ``hytl-train`` (small networks on a shared CPU).

    python examples/torchrl_rollout.py --calls 20
"""

from __future__ import annotations

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, env_id, positive_int, quiet_robosuite


def main(calls: int = 20, env_id: str = "HyTL-Lift-Flat-v0", threads: int = 1) -> dict[str, float]:
    # torchrl is an extra (pip install -e ".[torchrl]"): imported here, so --help and a bad
    # argument answer without it.
    import torch
    from torchrl.data import Unbounded
    from torchrl.envs import GymEnv, check_env_specs
    from torchrl.envs.libs.gym import default_info_dict_reader

    torch.set_num_threads(threads)
    env = GymEnv(env_id)
    reader = default_info_dict_reader(
        ["is_success", "low_level_steps"],
        spec=[Unbounded((), dtype=torch.bool), Unbounded((), dtype=torch.int64)],
    )
    env.set_info_dict_reader(reader)
    check_env_specs(env, seed=0)
    env.set_seed(0)
    rollout = env.rollout(calls)  # random actions from the action spec
    summary = {
        "calls": rollout.batch_size[0],
        "low_level_steps": int(rollout["next", "low_level_steps"].sum()),
        "successes": int(rollout["next", "is_success"].sum()),
        "return": float(rollout["next", "reward"].sum()),
    }
    print(summary)
    env.close()
    return summary


if __name__ == "__main__":
    parser = ScriptParser(description=__doc__.splitlines()[0])  # a bad argument: one line, exit 2
    parser.add_argument("--calls", type=positive_int, default=20, help="primitive calls")
    parser.add_argument("--env", type=env_id, default="HyTL-Lift-Flat-v0")
    parser.add_argument(
        "--threads", type=positive_int, default=1, help="torch threads (default 1, as hytl-train)"
    )
    parser.add_verbose()
    arguments = parser.parse_args()
    quiet_robosuite(verbose=arguments.verbose)
    main(arguments.calls, arguments.env, arguments.threads)
