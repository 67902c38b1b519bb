"""Does the critic over- or underestimate? Q on stored transitions against the return that followed.

Loads a checkpoint of a ``hytl-train`` run (one that holds its replay buffer: the newest
``--keep-checkpoints`` do), takes the newest ``--transitions`` stored transitions whose episode
ended inside the buffer, and prints the critic's value of each (the minimum over the Q-networks,
as the learner's target takes it) beside the discounted return that followed it in its episode
(γ per primitive call, the learner's ``gamma``)::

    python scripts/q_bias.py ~/hytl-runs/stack-bonus-once/HyTL-Stack-v0/hytl/seed_0 \\
        --checkpoint step_000070000

The return stops at the episode's end, while the learner bootstraps through a time limit (and
every Stack episode ends at one). For an episode cut by a time limit the script therefore also
prints the return with a tail: the reward rate of the episode's last ``--tail-calls`` calls,
held forever, ``γⁿ · rate / (1 − γ)`` for a transition ``n`` calls before the cut. That is the
value of staying where the episode ended; a Q far above both is an overestimate. A run trained
with ``bootstrap_time_limits=False`` ends its target at the time limit (its buffer records no
time limits): its return is the whole of what Q estimates, and no tail is added.

``--csv FILE`` appends the summary as one row (the header written with the first), so that
several runs' comparisons collect in one table.
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from hytl_envs.console import ScriptParser, positive_int, quiet_robosuite
from hytl_envs.primitives import PRIMITIVE_NAMES
from hytl_sb3.hybrid_sac.env_facts import env_facts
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


def time_limit_tails(
    rewards: np.ndarray, dones: np.ndarray, timeouts: np.ndarray, gamma: float, tail_calls: int
) -> np.ndarray:
    """Per stored row and env column: ``γⁿ · rate / (1 − γ)``, where the row's episode was cut by a
    time limit ``n`` rows later and ``rate`` is its mean reward over its last ``tail_calls`` rows;
    0 where the episode terminated or has not ended in the buffer."""
    tails = np.zeros(rewards.shape, dtype=np.float64)
    for column in range(rewards.shape[1]):
        ends = np.nonzero(dones[:, column] > 0)[0]
        start = 0
        for end in ends:
            if timeouts[end, column] > 0:
                last = rewards[max(start, end + 1 - tail_calls) : end + 1, column]
                calls_to_cut = np.arange(end + 1 - start, 0, -1)
                tails[start : end + 1, column] = gamma**calls_to_cut * float(last.mean()) / (1 - gamma)
            start = end + 1
    return tails


def q_bias(run_dir: Path, checkpoint: str | None, transitions: int, tail_calls: int = 5) -> dict[str, Any]:
    """Mean reward per call, mean return that followed (without and with the tail past a time
    limit), mean min-Q and their gaps, in all and per primitive taken (see the module doc)."""
    run = RunFolder(run_dir)
    _, options, preset, run_id = read_run(run)
    env = make_vec_env(options.env, preset, 1, None, dict(options.env_kwargs), "dummy")
    primitive_names = env_facts(env).primitive_names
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
        taken = actions[:, : len(primitive_names)].argmax(dim=1).cpu().numpy()
        q = policy.critic.from_features_part(policy.critic.features_part(features), actions)
        q = q.min(dim=0).values.cpu().numpy()
    timeouts = arrays.get("timeouts", np.zeros_like(arrays["dones"]))
    tails = time_limit_tails(arrays["rewards"], arrays["dones"], timeouts, model.gamma, tail_calls)
    followed = returns[rows, columns]
    with_tail = followed + tails[rows, columns]
    episode_ends = arrays["dones"][: rows.max() + 1] > 0
    return {
        "checkpoint": chosen.name,
        "transitions": len(rows),
        "reward_per_call": float(arrays["rewards"][rows, columns].mean()),
        "return": float(followed.mean()),
        "return_with_tail": float(with_tail.mean()),
        "q": float(q.mean()),
        "gap": float((q - followed).mean()),
        "gap_with_tail": float((q - with_tail).mean()),
        "time_limit_share": float((timeouts[: rows.max() + 1] > 0)[episode_ends].mean()),
        "bootstrap_time_limits": bool(getattr(model, "bootstrap_time_limits", True)),
        "by_primitive": {
            name: {
                "share": float((taken == k).mean()),
                "q": float(q[taken == k].mean()),
                "return_with_tail": float(with_tail[taken == k].mean()),
            }
            for k, name in enumerate(primitive_names)
            if (taken == k).any()
        },
    }


#: The columns of ``--csv``: the summary, then each primitive's share, Q and return with tail.
CSV_COLUMNS = (
    "run",
    "checkpoint",
    "transitions",
    "reward_per_call",
    "return",
    "return_with_tail",
    "q",
    "gap",
    "gap_with_tail",
    "time_limit_share",
    "bootstrap_time_limits",
)


def append_csv(path: Path, run_dir: Path, result: dict[str, Any], primitive_names: Sequence[str]) -> None:
    """Append ``result`` as one row of ``path`` (the header first where the file is new or empty)."""
    header = list(CSV_COLUMNS) + [
        f"{name}_{field}" for name in primitive_names for field in ("share", "q", "return_with_tail")
    ]
    row = [str(run_dir)] + [result[column] for column in CSV_COLUMNS[1:]]
    for name in primitive_names:
        part = result["by_primitive"].get(name)
        row += [""] * 3 if part is None else [part["share"], part["q"], part["return_with_tail"]]
    new = not path.is_file() or path.stat().st_size == 0
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", newline="") as handle:
        writer = csv.writer(handle)
        if new:
            writer.writerow(header)
        writer.writerow([f"{value:.4f}" if isinstance(value, float) else value for value in row])


def main(argv: list[str] | None = None) -> int:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a hytl-train run folder")
    parser.add_argument("--checkpoint", help="checkpoint name or step count (default: the newest)")
    parser.add_argument("--transitions", type=positive_int, default=3000, help="newest transitions (3000)")
    parser.add_argument(
        "--tail-calls", type=positive_int, default=5, help="calls whose reward rate a cut episode holds (5)"
    )
    parser.add_argument("--csv", type=Path, help="also append the summary as one row to this CSV file")
    parser.add_verbose()
    args = parser.parse_args(argv)
    quiet_robosuite(verbose=args.verbose)
    th.set_num_threads(1)
    try:
        result = q_bias(args.run_dir, args.checkpoint, args.transitions, args.tail_calls)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"{args.run_dir} {result['checkpoint']}: {result['transitions']} transitions, "
        f"reward per call {result['reward_per_call']:.3f}, return that followed {result['return']:.2f}, "
        f"with the tail past a time limit {result['return_with_tail']:.2f}; min-Q {result['q']:.2f}, "
        f"Q − return {result['gap']:+.2f}, Q − return with tail {result['gap_with_tail']:+.2f} "
        + (
            f"({result['time_limit_share']:.0%} of the episodes ended by a time limit)"
            if result["bootstrap_time_limits"]
            else "(the critic ends its target at the time limit: no tail)"
        )
    )
    for name, part in result["by_primitive"].items():
        print(
            f"  {name:<8} {part['share']:6.1%} of the transitions: min-Q {part['q']:8.2f}, "
            f"return with tail {part['return_with_tail']:8.2f}"
        )
    if args.csv is not None:
        append_csv(args.csv, args.run_dir, result, PRIMITIVE_NAMES)
        print(f"appended to {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
