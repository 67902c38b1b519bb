"""``hytl-eval``: evaluation of a trained run on fresh seeds, deterministic unless ``--stochastic``.

    hytl-eval runs/lift-hytl --episodes 20 --out runs/lift-hytl/eval
    hytl-eval runs/lift-hytl --episodes 3 --out eval --checkpoint 12000 --video eval/lift.gif

Prints and writes ``eval.json`` (success rate, mean return, mean low-level steps, the
compositionality score of the task sketches, and every episode's sketch) and
``action_sketch.png`` (one row per episode, one coloured cell per primitive call, long episodes
wrapped, each episode's first success marked). With ``--video`` it renders the episodes
offscreen at the control rate, one captioned frame per low-level step
(:class:`hytl_envs.video.VideoRecorder`: the primitive and its command, the progressed formula,
the labels that hold, the step count), as a GIF at 10 fps (or an MP4 when ffmpeg is installed).
``--stochastic`` samples every action from the policy, as the training episodes do, instead of
taking its mode (the paper's protocol, the default): where the two success rates differ, the
deterministic policy is not the one the critic learned from. The draws are seeded (torch's
generator from the first episode's seed), so a stochastic evaluation repeats too.

With ``--frames 0,15,-1`` it renders them too and writes ``frames.png``: those frames of every
episode, a row per episode, each captioned as in the video (low-level steps from the episode's
start, 0 being the reset; a negative one counts back from its last frame, ``-1`` the last)::

    hytl-eval runs/lift-hytl --episodes 3 --out eval --frames 0,15,30,-1

Compositionality (see :mod:`hytl_sb3.metrics`): over the successful episodes only (undefined
with fewer than two), the mean over pairs of ``1 − Lev(a, b) / max(|a|, |b|)``, where ``a``,
``b`` are the episodes' primitive sequences cut at the first success and an ``atomic`` call
never matches anything.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from hytl_sb3.cli.common import UsageError, add_verbose, console_entry, prepare_offscreen_rendering
from hytl_sb3.runs import RunFolder

#: Episodes of an evaluation start from seeds no training or periodic evaluation used.
FRESH_SEED_OFFSET = 1_000_000


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytl-eval", description="Evaluate a hytl-train run deterministically."
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="folder for eval.json and the picture"
    )
    parser.add_argument(
        "--checkpoint",
        help="a checkpoint's name (step_000012003), step count or folder (default: the final model)",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help=f"first seed (default {FRESH_SEED_OFFSET} + run seed)"
    )
    parser.add_argument(
        "--video", type=Path, metavar="FILE", help="render the episodes to FILE (.gif or .mp4)"
    )
    parser.add_argument(
        "--stochastic",
        action="store_true",
        help="sample the actions from the policy, as in training (default: its mode, deterministic)",
    )
    parser.add_argument(
        "--frames",
        type=_frame_steps,
        metavar="STEPS",
        help="write frames.png: these low-level steps of every episode, comma-separated "
        "(0 is the reset, -1 the last frame), e.g. 0,15,-1",
    )
    parser.add_argument(
        "--frame-width", type=int, default=320, metavar="PX", help="width of each frame in frames.png"
    )
    add_verbose(parser)
    return parser


def _frame_steps(text: str) -> list[int]:
    """``"0,15,-1"`` as ``[0, 15, -1]``."""
    try:
        steps = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected low-level steps separated by commas, e.g. 0,15,-1; got {text!r}"
        ) from None
    return steps


def _without_nan(value: Any) -> Any:
    """``value`` with every NaN float replaced by ``None`` (``null`` in strict JSON)."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _without_nan(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_without_nan(item) for item in value]
    return value


def run(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run ``hytl-eval``; returns what it writes to ``eval.json``."""
    args = build_parser().parse_args(argv)
    from hytl_envs.console import quiet_robosuite

    quiet_robosuite(verbose=args.verbose)
    if args.episodes <= 0:
        raise UsageError(f"--episodes must be positive, got {args.episodes}")
    if args.frame_width < 64:
        raise UsageError(f"--frame-width must be at least 64 pixels, got {args.frame_width}")
    rendering = args.video is not None or args.frames is not None
    if args.video is not None:
        from hytl_envs.video import check_video_path

        try:
            # before any episode runs; its folder (e.g. inside --out) is made once the name passes
            check_video_path(args.video, make_folder=True)
        except ValueError as error:
            raise UsageError(f"--video {args.video}: {error}") from error
    if rendering:
        prepare_offscreen_rendering()  # before robosuite is imported
    from hytl_sb3.analysis.plots import plot_action_sketches
    from hytl_sb3.runs.checkpoints import checkpoint_for
    from hytl_sb3.runs.envs import make_vec_env
    from hytl_sb3.runs.evaluation import evaluate
    from hytl_sb3.runs.models import load_run_model, read_run

    run_folder = RunFolder(args.run_dir)
    _, options, preset, run_id = read_run(run_folder)
    if args.checkpoint is not None:  # a wrong name fails before robosuite starts
        checkpoint_for(run_folder, args.checkpoint, options.checkpoint_every)
    env_kwargs = dict(options.env_kwargs)
    if rendering:
        env_kwargs["render_mode"] = "rgb_array"
    env = make_vec_env(options.env, preset, 1, None, env_kwargs, "dummy")
    recorder = None
    try:
        model, checkpoint = load_run_model(
            run_folder, env, args.checkpoint, tool="hytl-eval", recorded=(options, preset, run_id)
        )
        path = checkpoint.path
        seed = args.seed if args.seed is not None else FRESH_SEED_OFFSET + options.seed
        if rendering:
            from hytl_envs.video import VideoRecorder

            recorder = VideoRecorder(env.envs[0])  # one captioned frame per low-level step
        if args.stochastic:
            import torch

            torch.manual_seed(seed)  # the policy's draws repeat with the episodes' seeds
        with tqdm(total=args.episodes, unit="episode", desc="hytl-eval", disable=None) as bar:
            result = evaluate(
                model,
                env,
                args.episodes,
                seed=seed,
                deterministic=not args.stochastic,
                on_episode=lambda _: bar.update(),
            )
        if recorder is not None:
            recorder.detach()
            recorder.keep_episodes(args.episodes)  # not the reset the vector env made after the last
    finally:
        env.close()

    summary = result.summary()
    args.out.mkdir(parents=True, exist_ok=True)
    report = {
        "run_dir": str(args.run_dir),
        "model": str(path),
        "env_id": options.env,
        "algo": preset.name,
        "first_seed": seed,
        "deterministic": not args.stochastic,
        **summary,
        "episodes_detail": [
            {
                "return": episode.episode_return,
                "success": episode.success,
                "low_level_steps": episode.low_level_steps,
                "primitives": episode.primitives,
                "sketch": episode.sketch,
                "waypoints": episode.waypoints,
            }
            for episode in result.episodes
        ],
    }
    (args.out / "eval.json").write_text(json.dumps(_without_nan(report), indent=2, allow_nan=False))
    plot_action_sketches(
        [episode.primitives for episode in result.episodes],
        [episode.successes for episode in result.episodes],
        args.out / "action_sketch.png",
        title=f"{preset.name} on {options.env}: primitive calls per episode",
    )
    if recorder is not None and args.video is not None:
        recorder.save(args.video, fps=10)
        megabytes = args.video.stat().st_size / 1e6
        print(f"wrote {args.video} ({len(recorder.frames)} frames at 10 fps, {megabytes:.1f} MB)")
    if recorder is not None and args.frames is not None:
        sheet = recorder.save_frames(args.out / "frames.png", args.frames, width=args.frame_width)
        steps = ", ".join(str(step) for step in args.frames)
        print(f"wrote {sheet} (steps {steps} of each of the {args.episodes} episodes)")

    policy = "stochastic" if args.stochastic else "deterministic"
    print(f"{preset.name} on {options.env} ({path}), {args.episodes} {policy} episodes from seed {seed}:")
    for key in (
        "success_rate",
        "mean_return",
        "mean_step_reward",
        "mean_low_level_steps",
        "compositionality",
    ):
        value = summary[key]
        shown = f"{value:.3f}" if np.isfinite(value) else "undefined (fewer than two successful episodes)"
        print(f"  {key:22s} {shown}")
    print(f"wrote {args.out / 'eval.json'} and {args.out / 'action_sketch.png'}")
    return report


main = console_entry(run)


if __name__ == "__main__":
    main()
