"""Benchmark: ``predict`` of the ``hytl`` preset beside ``maple``'s, and its formula cache off vs on.

The model is ``make_model("hytl", HyTL-Lift-v0)`` with the paper-scale LTL Transformer (64 wide,
8 heads, 4 blocks) and waypoints, untrained (the cache's effect does not depend on the weights).
The baseline is the same model with ``features_extractor.formula_cache_size = 0``. Three figures,
each measured in rounds that run baseline and cached one after the other (which goes first
alternates); the median and the fastest round are reported (the machine's speed drifts, so
compare ratios; on a shared machine the fastest round is the least disturbed):

* ``predict``: one deterministic ``model.predict`` of one observation, the waypoint plan passed
  back as ``state`` (as ``hytl_sb3.runs.evaluation.evaluate`` does);
* evaluation: ``evaluate`` of ``--episodes`` episodes on HyTL-Lift-v0 (simulation included);
* the policy's share of that evaluation: the same episodes' ``predict`` calls replayed on their
  recorded observations, without simulation.

Beside them, in the same rounds, ``predict`` of a fresh ``maple`` model (the same hybrid policy
without formula encoder or waypoints) on the same observation: ``hytl``'s (cached) time over
``maple``'s is the cost of HyTL's task representation and waypoints at inference.

Every round checks that both settings give bit-identical actions (``predict`` and the replay)
and the same episodes (the simulation itself is reproducible to float noise only), and that each
timed part did its work: as many actions as calls, as many episodes as asked.

Each figure is measured at each ``--threads`` count in turn, and a last table puts the
``predict`` medians of ``hytl`` and ``maple`` and their ratio side by side, one column per count.
By default: torch's default first (the cores: the thread count ``hytl-eval`` runs with), then
one thread. That order measures the default as a process started with it runs: a process that
goes back to more threads after running on one can be several times slower at first.

Usage::

    python scripts/bench_predict.py [--calls 100] [--rounds 5] [--episodes 2] [--threads 1 2]
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch as th

from hytl_envs.console import ScriptParser, positive_int, quiet_robosuite
from hytl_sb3.hybrid_sac import HybridSAC
from hytl_sb3.presets import get_preset, make_model
from hytl_sb3.runs.envs import make_vec_env
from hytl_sb3.runs.evaluation import Episode, evaluate

CACHE_SIZE = 64


def timed(function: Callable[[], object]) -> tuple[float, object]:
    start = time.perf_counter()
    result = function()
    return time.perf_counter() - start, result


def record_evaluation(model: HybridSAC, env, episodes: int, seed: int) -> list[tuple[dict, bool]]:
    """The observations ``evaluate`` feeds ``predict``, with their episode-start flags."""
    recorded: list[tuple[dict, bool]] = []
    predict = model.predict

    def recording_predict(observation, state=None, episode_start=None, deterministic=False):
        recorded.append(({key: value.copy() for key, value in observation.items()}, bool(episode_start[0])))
        return predict(observation, state, episode_start, deterministic)

    model.predict = recording_predict  # type: ignore[method-assign]
    try:
        evaluate(model, env, episodes, seed=seed)
    finally:
        del model.predict
    return recorded


def replay(model: HybridSAC, recorded: list[tuple[dict, bool]]) -> list[np.ndarray]:
    """The recorded evaluation's ``predict`` calls, state threaded as ``evaluate`` threads it."""
    actions, state = [], None
    for observation, starting in recorded:
        action, state = model.predict(
            observation, state=state, episode_start=np.array([starting]), deterministic=True
        )
        actions.append(action)
    return actions


def same_episodes(first: list[Episode], second: list[Episode]) -> bool:
    """Same primitives and low-level steps, returns equal up to the simulation's float noise
    (two evaluations of one seed differ in the 7th digit of the return, cache or not)."""
    return all(
        a.primitives == b.primitives
        and a.low_level_steps == b.low_level_steps
        and np.isclose(a.episode_return, b.episode_return, rtol=1e-5)
        for a, b in zip(first, second, strict=True)
    )


def measure(args, threads: int) -> dict[str, float]:
    """Every figure of the module doc at ``threads`` torch threads; prints its block of lines and
    returns the ``predict`` medians of ``hytl`` (cached) and ``maple``, in ms."""
    th.set_num_threads(threads)
    env = make_vec_env("HyTL-Lift-v0", get_preset("hytl"), 1, None, None, "dummy")
    model = make_model("hytl", env, seed=args.seed)
    extractor = model.policy.features_extractor
    encoder_calls = [0]
    extractor.ltl_encoder.register_forward_hook(lambda *_: encoder_calls.__setitem__(0, encoder_calls[0] + 1))
    settings = {"baseline": 0, "cached": CACHE_SIZE}

    maple = make_model("maple", make_vec_env("HyTL-Lift-v0", get_preset("maple"), 1, None, None, "dummy"))

    observation = env.reset()
    _, state = model.predict(observation, episode_start=np.ones(1, bool), deterministic=True)
    not_starting = np.zeros(1, bool)

    def predict_calls(predicting: HybridSAC = model) -> np.ndarray:
        actions = [
            predicting.predict(observation, state=state, episode_start=not_starting, deterministic=True)[0]
            for _ in range(args.calls)
        ]
        if len(actions) != args.calls or actions[0].shape != (1, *predicting.action_space.shape):
            raise SystemExit(f"bench_predict: {len(actions)} predict calls of {args.calls} asked")
        return np.stack(actions)

    recorded = record_evaluation(model, env, args.episodes, args.seed)
    formulas = {observation["ltl"].tobytes() for observation, _ in recorded}
    times: dict[str, dict[str, list[float]]] = {
        part: {name: [] for name in settings} for part in ("predict", "evaluation", "replay")
    }
    calls: dict[str, dict[str, int]] = {part: {} for part in times}
    maple_times: list[float] = []
    for round_index in range(args.rounds):
        outputs: dict[str, dict[str, object]] = {part: {} for part in times}
        order = list(settings) if round_index % 2 == 0 else list(settings)[::-1]  # neither always first
        maple_seconds, _ = timed(lambda: predict_calls(maple))
        maple_times.append(maple_seconds)
        for name in order:
            extractor.formula_cache_size = settings[name]
            for part, run in (
                ("predict", predict_calls),
                ("evaluation", lambda: evaluate(model, env, args.episodes, seed=args.seed).episodes),
                ("replay", lambda: replay(model, recorded)),
            ):
                encoder_calls[0] = 0
                seconds, outputs[part][name] = timed(run)
                times[part][name].append(seconds)
                calls[part][name] = encoder_calls[0]
        for name in settings:
            if len(outputs["evaluation"][name]) != args.episodes:  # type: ignore[arg-type]
                raise SystemExit(
                    f"bench_predict: {name} evaluated {len(outputs['evaluation'][name])} episodes"
                )
        assert np.array_equal(outputs["predict"]["baseline"], outputs["predict"]["cached"])
        assert same_episodes(outputs["evaluation"]["baseline"], outputs["evaluation"]["cached"])
        assert np.array_equal(np.stack(outputs["replay"]["baseline"]), np.stack(outputs["replay"]["cached"]))

    print(
        f"HyTL-Lift-v0, hytl preset (paper-scale Transformer), torch threads {th.get_num_threads()}, "
        f"{args.rounds} rounds, medians; cache size {CACHE_SIZE} vs 0"
    )
    print(
        f"evaluation: {args.episodes} episodes, {len(recorded)} predict calls, {len(formulas)} distinct formulas"
    )
    scales = {"predict": (1e3 / args.calls, "ms per predict"), "evaluation": (1.0, "s"), "replay": (1.0, "s")}
    labels = {
        "predict": "predict (1 obs)",
        "evaluation": "evaluation",
        "replay": "evaluation, policy only",
    }
    for part, (scale, unit) in scales.items():
        baseline, cached = (float(np.median(times[part][name])) * scale for name in settings)
        fastest_baseline, fastest_cached = (float(np.min(times[part][name])) * scale for name in settings)
        print(
            f"{labels[part]:24s}: baseline {baseline:8.3f} {unit}, cached {cached:8.3f} {unit}, "
            f"ratio {baseline / cached:5.2f}; fastest rounds {fastest_baseline:.3f} vs "
            f"{fastest_cached:.3f}, ratio {fastest_baseline / fastest_cached:5.2f}  (encoder calls per "
            f"round: {calls[part]['baseline']} vs {calls[part]['cached']})"
        )
    hytl_ms = float(np.median(times["predict"]["cached"])) * 1e3 / args.calls
    maple_ms = float(np.median(maple_times)) * 1e3 / args.calls
    fastest_hytl = float(np.min(times["predict"]["cached"])) * 1e3 / args.calls
    fastest_maple = float(np.min(maple_times)) * 1e3 / args.calls
    print(
        f"predict (1 obs), hytl vs maple: hytl {hytl_ms:.3f} ms, maple {maple_ms:.3f} ms, ratio "
        f"{hytl_ms / maple_ms:.2f}; fastest rounds {fastest_hytl:.3f} vs {fastest_maple:.3f}, ratio "
        f"{fastest_hytl / fastest_maple:.2f}  (target <= 2)"
    )
    print("outputs identical with and without the cache: yes (checked every round)")
    return {"hytl": hytl_ms, "maple": maple_ms}


def main() -> None:
    default_threads = th.get_num_threads()  # torch's default, as hytl-eval runs
    parser = ScriptParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=positive_int, default=100, help="predict calls per round and setting")
    parser.add_argument("--rounds", type=positive_int, default=5)
    parser.add_argument("--episodes", type=positive_int, default=2, help="evaluation episodes per round")
    parser.add_argument(
        "--threads",
        type=positive_int,
        nargs="+",
        default=sorted({1, default_threads}, reverse=True),
        help=f"torch thread counts, each measured in turn (default: torch's default, {default_threads}, then 1)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_verbose()
    args = parser.parse_args()
    quiet_robosuite(verbose=args.verbose)

    medians = {}
    for threads in args.threads:
        medians[threads] = measure(args, threads)
        print()
    medians = dict(sorted(medians.items()))
    columns = [f"{threads} thread{'s' if threads > 1 else ''}" for threads in medians]
    print(f"predict (1 obs), cached, medians by torch threads: {'  '.join(f'{c:>10s}' for c in columns)}")
    for label, value in (
        ("hytl (ms)", lambda m: f"{m['hytl']:.3f}"),
        ("maple (ms)", lambda m: f"{m['maple']:.3f}"),
        ("hytl / maple", lambda m: f"{m['hytl'] / m['maple']:.2f}"),
    ):
        print(f"{label:>49s}: {'  '.join(f'{value(m):>10s}' for m in medians.values())}")


if __name__ == "__main__":
    main()
