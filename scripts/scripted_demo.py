"""Run the scripted solution of every HyTL task and print its success rate.

The policies (:func:`hytl_envs.scripted.make_policy`) read only the env's public interface.
Seeds 0-9 were used to write them; the default seeds 100-109 are unseen.

Usage::

    python scripts/scripted_demo.py                          # every task, seeds 100-109
    python scripts/scripted_demo.py --tasks HyTL-Cleanup-v0 --ltl "F(spam_in_bin & F jello_pushed)"
    python scripts/scripted_demo.py --tasks HyTL-Stack-v0 --episodes 1 --video runs/stack.gif

``--video`` renders offscreen (``MUJOCO_GL=egl`` unless set) one captioned frame per low-level
control step (:class:`hytl_envs.video.VideoRecorder`), played at the control rate; a ``.gif``
needs nothing more, an ``.mp4`` the ffmpeg program. Its folder is created if need be.
robosuite's warnings and INFO lines are hidden unless ``--verbose``; a bad argument is one line,
``error: ...``, with exit status 2.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import gymnasium
import numpy as np

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.console import ScriptParser, env_id, formula, positive_int, quiet_robosuite
from hytl_envs.registration import ENV_IDS
from hytl_envs.scripted import make_policy
from hytl_envs.tasks import TASKS
from hytl_envs.video import VideoRecorder, check_video_path


def run(task: str, seeds: range, ltl: str | None, video: Path | None) -> tuple[float, float, float, float]:
    """Success rate, mean low-level steps to success, mean reward per primitive call over whole
    episodes (the paper's y-axis), and seconds per episode of the scripted policy."""
    kwargs = {"seed": seeds.start} if ltl is None else {"seed": seeds.start, "ltl": ltl}
    if video:
        kwargs["render_mode"] = "rgb_array"
    env = gymnasium.make(task, **kwargs)
    policy = make_policy(env)
    recorder = VideoRecorder(env) if video else None
    successes, steps, rewards = [], [], []
    start = time.perf_counter()
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        success_at = None
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            rewards.append(float(reward))
            if info["is_success"] and success_at is None:
                success_at = info["episode_low_level_steps"]
            if terminated or truncated:
                break
        successes.append(info["is_success"])
        if success_at is not None:
            steps.append(success_at)
        outcome = f"success at low-level step {success_at}" if success_at is not None else "failure"
        print(f"  {task} seed {seed}: {outcome}, formula at the end: {info['ltl']}")
    elapsed = (time.perf_counter() - start) / len(seeds)
    if recorder is not None:
        recorder.detach()
        recorder.save(video, fps=env.metadata["render_fps"])
        print(f"  {len(recorder.frames)} frames written to {video} ({video.stat().st_size / 1e6:.1f} MB)")
    env.close()
    mean_steps = float(np.mean(steps)) if steps else float("nan")
    return float(np.mean(successes)), mean_steps, float(np.mean(rewards)), elapsed


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", type=env_id, default=list(ENV_IDS), help="HyTL ids to run")
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_argument("--ltl", type=formula, default=None, help="a custom formula (for a single task)")
    parser.add_argument(
        "--video",
        type=Path,
        default=None,
        help="save the episodes at the control rate to this .gif or .mp4 (one task), e.g. runs/stack.gif",
    )
    parser.add_verbose()
    args = parser.parse_args()
    quiet_robosuite(verbose=args.verbose)
    if args.ltl is not None:
        if len(args.tasks) != 1:
            parser.error("--ltl is a formula over one task's propositions: name the task with --tasks")
        propositions = TASKS[args.tasks[0]].propositions
        unknown = sorted(args.ltl.propositions - set(propositions))
        if unknown:
            parser.error(
                f"--ltl: {', '.join(unknown)} is not a proposition of {args.tasks[0]} "
                f"(its propositions: {', '.join(propositions)})"
            )
    video = None
    if args.video is not None:
        if len(args.tasks) != 1:
            parser.error("--video records one task: name it with --tasks")
        try:
            video = check_video_path(args.video, make_folder=True)  # before any episode runs
        except ValueError as error:
            parser.error(str(error))
        os.environ.setdefault("MUJOCO_GL", "egl")  # before robosuite is imported

    seeds = range(args.first_seed, args.first_seed + args.episodes)
    ltl = None if args.ltl is None else str(args.ltl)
    rows = [(task, *run(task, seeds, ltl, video)) for task in args.tasks]
    print(f"\nscripted policy, seeds {seeds.start}-{seeds.stop - 1}")
    print(f"{'task':<22}{'success':>9}{'steps to success':>18}{'reward per call':>17}{'s/episode':>11}")
    for task, rate, steps, reward, seconds in rows:
        print(f"{task:<22}{rate:>8.0%}{steps:>18.1f}{reward:>17.2f}{seconds:>11.2f}")


if __name__ == "__main__":
    main()
