"""``hytl-explain``: AttCAT scores of the run's formula tokens, as a table and a heatmap.

    hytl-explain runs/cleanup-hytl --out attcat.png
    hytl-explain runs/cleanup-hytl --out attcat.png --early-checkpoint 3000
    hytl-explain runs/cleanup-hytl --out attcat.png --early-checkpoint step_000003012

The explained decision is the primitive the policy chooses in the first state of an episode
(``--seed``); the target scalar is that primitive's logit. Scores are per encoder layer and
per token of the formula (see :mod:`hytl_sb3.analysis.attcat`). The heatmap shows the raw,
signed scores, on one symmetric colour scale per panel with a labelled colour bar (not
normalised per layer: a layer's colours compare with every other layer's); a layer whose
scores are negligible beside the panel's largest is hatched and marked ``≈0``. Each panel's
title names the model's checkpoint and its low-level step, and the primitive it chooses.
``--early-checkpoint`` draws an early model beside the final one. Needs a Transformer encoder
(presets ``hytl``, ``traps-tf-ltl``).

The last layer's scores are always ≈0, whatever the training: the encoder is a pre-LN
Transformer whose output goes through a final LayerNorm, and LayerNorm gives the same output
for a token's features scaled by any factor, so the gradient at the last layer's output is
orthogonal to those features and their product, AttCAT's ``Σ_d ∇h ⊙ h``, vanishes. The earlier
layers feed the next block's residual stream, which is not scale-invariant, and carry the
explanation. A one-layer encoder therefore explains nothing through AttCAT.

Prints the scores and writes ``FILE.png`` and ``FILE.json`` (per model: its checkpoint folder
and ``low_level_steps``, the chosen primitive, the tokens and the scores).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hytl_sb3.analysis.attcat import explain_model
from hytl_sb3.cli.common import UsageError, add_verbose, console_entry
from hytl_sb3.runs import RunFolder


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytl-explain", description="AttCAT explanation of a run's formula tokens."
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    parser.add_argument(
        "--checkpoint",
        help="model to explain: a checkpoint's name (step_000045003), step count or folder "
        "(default: the final model)",
    )
    parser.add_argument(
        "--early-checkpoint",
        help="an early checkpoint drawn beside it, named the same way; a round step count such as "
        "10000 names the checkpoint written once the run reached it",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the explained episode's first state")
    add_verbose(parser)
    return parser


def run(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run ``hytl-explain``; returns the scores it prints and draws."""
    from hytl_sb3.analysis.plots import check_figure_path, plot_attcat_heatmaps
    from hytl_sb3.runs.checkpoints import checkpoint_for
    from hytl_sb3.runs.envs import make_vec_env
    from hytl_sb3.runs.models import load_run_model, read_run

    args = build_parser().parse_args(argv)
    try:
        check_figure_path(args.out)  # before any model is loaded
    except ValueError as error:
        raise UsageError(f"--out: {error}") from None
    from hytl_envs.console import quiet_robosuite

    quiet_robosuite(verbose=args.verbose)
    run_folder = RunFolder(args.run_dir)
    _, options, preset, run_id = read_run(run_folder)
    if preset.ltl_encoder != "transformer":
        raise UsageError(
            f"run {args.run_dir} uses preset {preset.name!r} without the LTL Transformer; "
            "hytl-explain explains the presets hytl and traps-tf-ltl"
        )
    models = {"final": args.checkpoint}
    if args.early_checkpoint is not None:
        models = {"early": args.early_checkpoint, **models}
    for checkpoint in filter(None, models.values()):  # a wrong name fails before robosuite starts
        checkpoint_for(run_folder, checkpoint, options.checkpoint_every)
    env = make_vec_env(options.env, preset, 1, None, options.env_kwargs, "dummy")
    results: dict[str, Any] = {}
    try:
        env.seed(args.seed)
        observation = {key: value[0] for key, value in env.reset().items()}
        for label, checkpoint in models.items():
            model, chosen = load_run_model(
                run_folder, env, checkpoint, tool="hytl-explain", recorded=(options, preset, run_id)
            )
            scores, tokens, primitive = explain_model(model, observation)
            results[label] = {
                "model": str(chosen.path),
                "low_level_steps": chosen.low_level_steps,
                "primitive": primitive,
                "tokens": tokens,
                "scores": scores,
            }
    finally:
        env.close()

    for label, result in results.items():
        tokens, scores = result["tokens"], result["scores"]
        print(
            f"AttCAT, {label} model ({result['model']}, low-level step {result['low_level_steps']}), "
            f"chosen primitive: {result['primitive']}"
        )
        width = max(12, *(len(token) + 2 for token in tokens))
        print("layer".ljust(8) + "".join(token.rjust(width) for token in tokens))
        for layer, row in enumerate(scores, start=1):
            print(f"{layer:<8d}" + "".join(f"{value:+{width}.3g}" for value in row))
        print("sum".ljust(8) + "".join(f"{value:+{width}.3g}" for value in scores.sum(axis=0)))
    panels = {panel_title(label, result): result["scores"] for label, result in results.items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot_attcat_heatmaps(panels, results["final"]["tokens"], args.out)
    serialisable = {
        label: {**result, "scores": np.asarray(result["scores"]).tolist()}
        for label, result in results.items()
    }
    args.out.with_suffix(".json").write_text(json.dumps(serialisable, indent=2))
    print(f"wrote {args.out} and {args.out.with_suffix('.json')}")
    return results


def panel_title(label: str, result: dict[str, Any]) -> str:
    """``final model, step 12,000`` over ``chooses reach``."""
    steps = result["low_level_steps"]
    where = f"step {steps:,}" if steps is not None else Path(result["model"]).name
    return f"{label} model, {where}\nchooses {result['primitive']}"


main = console_entry(run)


if __name__ == "__main__":
    main()
