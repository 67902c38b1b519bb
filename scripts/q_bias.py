"""Does the critic over- or underestimate? Q on stored transitions against the return that followed.

Loads a checkpoint of a ``hytl-train`` run (one that holds its replay buffer: the newest
``--keep-checkpoints`` do), takes the newest ``--transitions`` stored transitions whose episode
ended inside the buffer, and prints the critic's value of each (the minimum over the Q-networks,
as the learner's target takes it) beside the discounted return that followed it in its episode
(γ per primitive call, the learner's ``gamma``)::

    python scripts/q_bias.py ~/hytl-runs/stack-bonus-once/HyTL-Stack-v0/hytl/seed_0 \\
        --checkpoint step_000070000

The return stops at the episode's end, while the learner bootstraps through a time limit, so
where rewards go on after it the return is lower than a correct Q by up to about
``reward per call / (1 − γ)``; the script prints that bound too. A gap far beyond it is an
overestimate.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch as th

from hytl_envs.console import ScriptParser, positive_int, quiet_robosuite
from hytl_sb3.runs import RunError, RunFolder
from hytl_sb3.runs.envs import make_vec_env
from hytl_sb3.runs.models import load_run_model, read_run


def returns_that_followed(
    rewards: np.ndarray, dones: np.ndarray, gamma: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per stored row and env column: the discounted return to its episode's end, and whether
    that end is in the buffer (rows in the order they were stored)."""
    returns = np.zeros(rewards.shape, dtype=np.float64)
    ended = np.zeros(rewards.shape, dtype=bool)
    following = np.zeros(rewards.shape[1], dtype=np.float64)
    end_seen = np.zeros(rewards.shape[1], dtype=bool)
    for row in range(len(rewards) - 1, -1, -1):
        done = dones[row] > 0
        following = np.where(done, 0.0, following)
        end_seen |= done
        following = rewards[row] + gamma * following
        returns[row], ended[row] = following, end_seen
    return returns, ended


def q_bias(run_dir: Path, checkpoint: str | None, transitions: int) -> dict[str, float]:
    """Mean reward per call, mean return that followed, mean min-Q and their gap (see the module doc)."""
    run = RunFolder(run_dir)
    _, options, preset, run_id = read_run(run)
    env = make_vec_env(options.env, preset, 1, None, dict(options.env_kwargs), "dummy")
    try:
        model, chosen = load_run_model(
            run, env, checkpoint, tool="q_bias", recorded=(options, preset, run_id)
        )
    finally:
        env.close()
    if not chosen.replay_buffer.is_file():
        raise RunError(f"{chosen.path} holds no replay buffer (only the newest checkpoints keep theirs)")
    with np.load(chosen.replay_buffer, allow_pickle=False) as stored:
        meta = stored["__meta__"]
        if bool(meta[1]):
            raise RunError(f"{chosen.path}: the replay buffer has wrapped around; its rows are out of order")
        arrays = {name: stored[name] for name in stored.files if name != "__meta__"}
    returns, ended = returns_that_followed(arrays["rewards"], arrays["dones"], model.gamma)
    rows, columns = np.nonzero(ended)
    newest = np.argsort(rows, kind="stable")[-transitions:]
    rows, columns = rows[newest], columns[newest]
    if len(rows) == 0:
        raise RunError(f"{chosen.path}: no episode ended inside the replay buffer")
    policy = model.policy
    observation = {
        name.split("/", 1)[1]: array[rows, columns]
        for name, array in arrays.items()
        if name.startswith("observations/")
    }
    with th.no_grad():
        obs_tensor, _ = policy.obs_to_tensor(observation)
        features = policy.extract_features(obs_tensor, policy.features_extractor)
        actions = policy.critic_actions(th.as_tensor(arrays["actions"][rows, columns], device=policy.device))
        q = policy.critic.from_features_part(policy.critic.features_part(features), actions)
        q = q.min(dim=0).values.cpu().numpy()
    reward_per_call = float(arrays["rewards"][rows, columns].mean())
    followed = returns[rows, columns]
    return {
        "checkpoint": chosen.name,
        "transitions": len(rows),
        "reward_per_call": reward_per_call,
        "return": float(followed.mean()),
        "q": float(q.mean()),
        "gap": float((q - followed).mean()),
        "tail_bound": abs(reward_per_call) / (1 - model.gamma),
    }


def main(argv: list[str] | None = None) -> int:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a hytl-train run folder")
    parser.add_argument("--checkpoint", help="checkpoint name or step count (default: the newest)")
    parser.add_argument("--transitions", type=positive_int, default=3000, help="newest transitions (3000)")
    parser.add_verbose()
    args = parser.parse_args(argv)
    quiet_robosuite(verbose=args.verbose)
    th.set_num_threads(1)
    try:
        result = q_bias(args.run_dir, args.checkpoint, args.transitions)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"{args.run_dir} {result['checkpoint']}: {result['transitions']} transitions, "
        f"reward per call {result['reward_per_call']:.3f}, return that followed {result['return']:.2f}, "
        f"min-Q {result['q']:.2f}, Q − return {result['gap']:+.2f} "
        f"(a time limit hides at most about {result['tail_bound']:.1f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
