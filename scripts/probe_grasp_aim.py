"""Where does the grasp head aim, and which input moves its aim? A probe on a run's stored states.

Loads a checkpoint of a ``hytl-train`` run that holds its replay buffer (the newest
``--keep-checkpoints`` do), takes its newest ``--rows`` stored states (the states the run called
a primitive in), and prints, for the deterministic grasp (the squashed mean of the grasp head):

- **the aim error**: the distance of the grasp target from the first object of the task's
  object state (the one its formula grasps first: Lift's cube, Stack's cubeA, ...) in x, y and
  z, and the share of states whose target lies inside the grasp affordance box around it (±3 cm
  on each axis: a grasp there earns no affordance penalty, what ``rollout/grasp_hits`` counts
  for the sampled grasps);
- **what moves the aim**: the mean change of the grasp target when one input is taken from
  another stored state (the rows permuted) and the rest kept: the object state, the robot
  state, the formula tokens and, where the run plans waypoints, the waypoint. An input the
  networks do not read moves it by exactly 0;
- **what the waypoint tells** (runs with waypoints): R² of a linear fit of the object's x and y
  on the waypoint, which is near 0 when the waypoint carries nothing about where the object is;
- **the critic's preference**: ``Q(grasp, aim) − Q(atomic, its mean)``, the minimum over the
  Q-networks, on the same states;
- **the same per group of states, with the deterministic choice**: the states are split into
  the first call of an episode (where the run has the time left in its state, ``time_feature``:
  its value 1), and of the later ones those where the first object rests (its centre below
  ``--lifted-z``, Stack's lift height by default: a state where the task needs a grasp, the
  first having missed or not been tried) and those where it is lifted. For each group: its
  share of the states, the aim's share inside the box, the Q gap, and each primitive's share as
  the mode of ``π_k``.

``--weights`` reads the networks from another checkpoint of the run (one whose replay buffer was
dropped, an older milestone) and probes them on the states of ``--checkpoint``; ``--states-of``
takes the states from another run of the task, so that two runs are probed on the same states
(the observation keys the probed run does not read are dropped)::

    python scripts/probe_grasp_aim.py RUN_DIR --checkpoint 283121 --weights 50013 100008 --csv aim.csv
    python scripts/probe_grasp_aim.py MAPLE_RUN --weights 100012 --states-of RUN_DIR --checkpoint 283121

docs/learning/stack.md ("Why `hytl` aims worse than `maple`") has the numbers of the Stack runs.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from hytl_envs.console import ScriptParser, positive_int, quiet_robosuite
from hytl_envs.env import OBJECT_STATE, ROBOT_STATE
from hytl_envs.primitives import PRIMITIVE_NAMES, PrimitiveConfig, decode
from hytl_sb3.runs import RunError, RunFolder
from hytl_sb3.runs.checkpoints import checkpoint_for, newest_intact, validate_checkpoint
from hytl_sb3.runs.envs import make_vec_env
from hytl_sb3.runs.folder import Checkpoint
from hytl_sb3.runs.models import load_run_model, read_run, report_skipped

#: ``"state"`` columns of the first object's position: every task's object state begins with it.
FIRST_OBJECT_POS = slice(OBJECT_STATE.start, OBJECT_STATE.start + 3)
#: Half-width of the grasp affordance box (the default primitive geometry's, every task's).
GRASP_BOX = PrimitiveConfig().affordance_thresholds["grasp"]
#: World z above which the first object counts as lifted: Stack's lift height (MAPLE's reward:
#: the table top at 0.80 plus 4 cm), where a 2 cm cube resting on the table has its centre at 0.82.
LIFTED_Z = 0.84


def _heads(policy: Any, observations: dict[str, th.Tensor]) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """The features of each state, ``log π_k`` ``(N, K)`` and the mean ``(N, K, P)`` of every
    primitive's parameters."""
    with th.no_grad():
        features = policy.extract_features(observations, policy.features_extractor)
        log_pi_k, mean, _ = policy.actor.heads(features)
        return features, log_pi_k, mean


def _targets(mean: th.Tensor) -> np.ndarray:
    """``(N, 3)`` world-frame targets of the deterministic grasp (its squashed mean)."""
    grasp = PRIMITIVE_NAMES.index("grasp")
    parameters = th.tanh(mean[:, grasp]).cpu().numpy().astype(np.float64)
    config = PrimitiveConfig()
    return np.stack([decode(grasp, row, config).target for row in parameters])


def grasp_targets(policy: Any, observations: dict[str, th.Tensor]) -> np.ndarray:
    """``(N, 3)`` world-frame targets of the deterministic grasp in each state."""
    return _targets(_heads(policy, observations)[2])


def _swapped(observations: dict[str, th.Tensor], key: str, columns: slice | None, order: th.Tensor):
    """The observations with ``key`` (its ``columns``, or all of it) taken from the rows ``order``."""
    value = observations[key].clone()
    if columns is None:
        value = value[order]
    else:
        value[:, columns] = observations[key][order][:, columns]
    return {**observations, key: value}


#: The groups of states the probe reports on their own (:func:`state_groups`).
GROUPS = ("first", "resting", "lifted")


def state_groups(state: np.ndarray, lifted_z: float, time_feature: bool) -> dict[str, np.ndarray]:
    """Row masks of :data:`GROUPS`: the first call of an episode (the time left, the last column
    of ``state`` with ``time_feature``, is 1; no row without it), then the other rows by whether
    the first object's centre is below ``lifted_z`` (resting) or not (lifted)."""
    first = state[:, -1] == 1.0 if time_feature else np.zeros(len(state), dtype=bool)
    resting = state[:, FIRST_OBJECT_POS][:, 2] < lifted_z
    return {"first": first, "resting": ~first & resting, "lifted": ~first & ~resting}


def _choice_shares(mode: np.ndarray, allowed: th.Tensor) -> dict[str, float]:
    """The share of each allowed primitive among ``mode`` (empty: no share)."""
    if not len(mode):
        return {}
    return {
        name: float((mode == index).mean())
        for index, name in enumerate(PRIMITIVE_NAMES)
        if bool(allowed[index])
    }


def probe_aim(
    policy: Any,
    observations: dict[str, th.Tensor],
    seed: int = 0,
    lifted_z: float = LIFTED_Z,
    time_feature: bool = False,
) -> dict[str, Any]:
    """The probe's numbers (see the module docstring) for a policy on a batch of observations."""
    features, log_pi_k, mean = _heads(policy, observations)
    targets = _targets(mean)
    first_object = observations["state"][:, FIRST_OBJECT_POS].cpu().numpy().astype(np.float64)
    error = np.abs(targets - first_object)
    inside = (error <= np.asarray(GRASP_BOX)).all(axis=1)
    result: dict[str, Any] = {
        "states": len(targets),
        "median_error": np.median(error, axis=0),
        "inside_share": float(inside.mean()),
    }
    order = th.as_tensor(np.random.default_rng(seed).permutation(len(targets)))
    inputs: dict[str, tuple[str, slice | None]] = {
        "objects": ("state", OBJECT_STATE),
        "robot": ("state", ROBOT_STATE),
    }
    inputs.update({key: (key, None) for key in observations if key != "state"})
    result["moved"] = {
        name: float(
            np.linalg.norm(
                grasp_targets(policy, _swapped(observations, key, columns, order)) - targets, axis=1
            ).mean()
        )
        for name, (key, columns) in inputs.items()
    }
    if "waypoint" in observations:
        waypoint = observations["waypoint"].cpu().numpy().astype(np.float64)
        design = np.column_stack([waypoint, np.ones(len(waypoint))])
        xy = first_object[:, :2]
        fitted = design @ np.linalg.lstsq(design, xy, rcond=None)[0]
        result["waypoint_r2"] = 1.0 - ((xy - fitted) ** 2).sum(0) / ((xy - xy.mean(0)) ** 2).sum(0)
    with th.no_grad():
        minimum_q = []
        for name in ("grasp", "atomic"):
            primitive = PRIMITIVE_NAMES.index(name)
            one_hot = th.zeros(len(targets), policy.num_primitives)  # the critic reads a 0/1 one-hot
            one_hot[:, primitive] = 1.0
            actions = th.cat([one_hot, th.tanh(mean[:, primitive])], dim=1)
            minimum_q.append(policy.critic(features, actions).min(dim=0).values.cpu().numpy())
    gap = minimum_q[0] - minimum_q[1]
    result["q_gap"], result["q_gap_positive"] = float(gap.mean()), float((gap > 0).mean())
    allowed = policy.actor.allowed_mask.reshape(-1).cpu()
    mode = log_pi_k.masked_fill(~allowed, -float("inf")).argmax(dim=1).cpu().numpy()
    state = observations["state"].cpu().numpy().astype(np.float64)
    result["groups"] = {
        name: {
            "share": float(rows.mean()),
            "inside_share": float(inside[rows].mean()) if rows.any() else float("nan"),
            "q_gap": float(gap[rows].mean()) if rows.any() else float("nan"),
            "choice": _choice_shares(mode[rows], allowed),
        }
        for name, rows in state_groups(state, lifted_z, time_feature).items()
    }
    return result


def stored_states(
    run: RunFolder, checkpoint: str | None, rows: int
) -> tuple[Checkpoint, dict[str, np.ndarray]]:
    """A checkpoint of ``run`` (``None``: the newest) and the newest ``rows`` observations of its
    replay buffer, oldest first, one row per stored state.

    :raises RunError: for a damaged run or checkpoint, or one that holds no replay buffer
    """
    options, _, run_id = read_run(run)[1:]
    if checkpoint is None:
        chosen, _ = newest_intact(run, run_id, on_skip=report_skipped("probe_grasp_aim"))
    else:
        chosen = checkpoint_for(run, checkpoint, interval=options.checkpoint_every)
        validate_checkpoint(chosen.path, run_id)
    if not chosen.replay_buffer.is_file():
        raise RunError(f"{chosen.path} holds no replay buffer (only the newest checkpoints keep theirs)")
    with np.load(chosen.replay_buffer, allow_pickle=False) as stored:
        position, wrapped = int(stored["__meta__"][0]), bool(stored["__meta__"][1])
        arrays = {
            name.split("/", 1)[1]: stored[name] for name in stored.files if name.startswith("observations/")
        }
    if wrapped:  # a wrapped buffer's oldest row is at its write position
        arrays = {key: np.roll(value, -position, axis=0) for key, value in arrays.items()}
    return chosen, {key: value.reshape(-1, *value.shape[2:])[-rows:] for key, value in arrays.items()}


def probe_run(
    run_dir: Path,
    checkpoint: str | None,
    weights: str | None,
    rows: int,
    seed: int = 0,
    states_of: Path | None = None,
    lifted_z: float = LIFTED_Z,
) -> dict[str, Any]:
    """:func:`probe_aim` of a run's networks on stored states.

    :param checkpoint: the checkpoint whose replay buffer holds the states (``None``: the newest)
    :param weights: the checkpoint whose networks are probed (``None``: the states' checkpoint,
        or the newest one of ``run_dir`` when the states come from another run)
    :param states_of: another run folder of the same task to take the states from (so that two
        runs are probed on the same states); observation keys the probed run does not read are
        dropped
    :param lifted_z: world z above which the first object counts as lifted
    :raises RunError: for a damaged run, a checkpoint without replay buffer, or states that lack
        an observation the probed run reads
    """
    run = RunFolder(run_dir)
    recorded = read_run(run)[1:]
    options, preset, _ = recorded
    states_from, states = stored_states(RunFolder(states_of or run_dir), checkpoint, rows)
    env = make_vec_env(options.env, preset, 1, None, dict(options.env_kwargs), "dummy")
    try:
        chosen = weights if weights is not None or states_of is not None else states_from.name
        model, weights_from = load_run_model(run, env, chosen, tool="probe_grasp_aim", recorded=recorded)
    finally:
        env.close()
    policy = model.policy
    missing = sorted(set(policy.observation_space.spaces) - set(states))
    if missing:
        raise RunError(
            f"the states of {states_of or run_dir} lack {', '.join(missing)}, which {run_dir} reads"
        )
    policy.set_training_mode(False)
    observations, _ = policy.obs_to_tensor({key: states[key] for key in policy.observation_space.spaces})
    time_feature = bool(dict(options.env_kwargs).get("time_feature", False))
    result = probe_aim(policy, observations, seed, lifted_z, time_feature)
    result["checkpoint"] = states_from.name
    result["weights"] = weights_from.name
    result["preset"] = preset.name
    return result


#: How the console names each group of states.
GROUP_TITLES = {
    "first": "first call",
    "resting": "later, the object resting",
    "lifted": "later, the object lifted",
}


def _group_cells(numbers: dict[str, Any]) -> list[str]:
    """One group's CSV cells: its share, aim share inside the box, Q gap and choice shares."""
    cells = [f"{numbers['share']:.4f}", f"{numbers['inside_share']:.4f}", f"{numbers['q_gap']:.3f}"]
    return cells + [
        f"{numbers['choice'][name]:.4f}" if name in numbers["choice"] else "" for name in PRIMITIVE_NAMES
    ]


def write_csv(path: Path, results: list[dict[str, Any]]) -> None:
    """One row per probe result: the checkpoints, the aim, the inputs' moves (cm) and the Q gap."""
    moved = sorted({name for result in results for name in result["moved"]})
    header = ["preset", "weights", "states_checkpoint", "states", "inside_share"]
    header += [f"median_error_{axis}_cm" for axis in "xyz"] + [f"moved_by_{name}_cm" for name in moved]
    header += ["waypoint_r2_x", "waypoint_r2_y", "q_gap", "q_gap_positive"]
    for group in GROUPS:
        header += [f"{group}_share", f"{group}_inside_share", f"{group}_q_gap"]
        header += [f"{group}_choice_{name}" for name in PRIMITIVE_NAMES]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for result in results:
            r2 = result.get("waypoint_r2", [float("nan")] * 2)
            writer.writerow(
                [result["preset"], result["weights"], result["checkpoint"], result["states"]]
                + [f"{result['inside_share']:.4f}"]
                + [f"{100 * value:.2f}" for value in result["median_error"]]
                + [f"{100 * result['moved'][name]:.2f}" if name in result["moved"] else "" for name in moved]
                + [f"{value:.3f}" for value in r2]
                + [f"{result['q_gap']:.3f}", f"{result['q_gap_positive']:.4f}"]
                + [cell for group in GROUPS for cell in _group_cells(result["groups"][group])]
            )


def main(argv: list[str] | None = None) -> int:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a hytl-train run folder")
    parser.add_argument("--checkpoint", help="checkpoint (name or step count) whose stored states are probed")
    parser.add_argument(
        "--weights",
        nargs="+",
        help="checkpoints whose networks are probed, one after the other (default: --checkpoint's)",
    )
    parser.add_argument("--rows", type=positive_int, default=20_000, help="newest stored states (20000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the row permutation (0)")
    parser.add_argument(
        "--states-of", type=Path, help="take the stored states from this run folder of the same task instead"
    )
    parser.add_argument(
        "--lifted-z",
        type=float,
        default=LIFTED_Z,
        help=f"world z above which the first object counts as lifted ({LIFTED_Z}, Stack's lift height)",
    )
    parser.add_argument("--csv", type=Path, help="also write one row per probed checkpoint to this CSV file")
    parser.add_verbose()
    args = parser.parse_args(argv)
    quiet_robosuite(verbose=args.verbose)
    th.set_num_threads(1)
    results = []
    for weights in args.weights or [None]:
        try:
            result = probe_run(
                args.run_dir, args.checkpoint, weights, args.rows, args.seed, args.states_of, args.lifted_z
            )
        except RunError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        results.append(result)
        x, y, z = 100 * result["median_error"]
        print(
            f"{args.run_dir} ({result['preset']}), weights {result['weights']} on the {result['states']} "
            f"newest states of {args.states_of or args.run_dir} {result['checkpoint']}:\n"
            f"  grasp aim error, median x {x:.1f} y {y:.1f} z {z:.1f} cm; inside the grasp box: "
            f"{result['inside_share']:.2f}"
        )
        for name, moved in result["moved"].items():
            print(f"  aim moved by another state's {name:<9} {100 * moved:5.1f} cm")
        if "waypoint_r2" in result:
            print(
                "  R² of the object's x, y from the waypoint: {:.2f}, {:.2f}".format(*result["waypoint_r2"])
            )
        print(
            f"  Q(grasp, aim) − Q(atomic, mean): {result['q_gap']:+.2f} "
            f"({result['q_gap_positive']:.0%} of the states > 0)"
        )
        for group in GROUPS:
            numbers = result["groups"][group]
            if not numbers["choice"]:
                continue
            shares = ", ".join(f"{name} {share:.2f}" for name, share in numbers["choice"].items())
            print(
                f"  {GROUP_TITLES[group]} ({numbers['share']:.0%} of the states): aim inside the box "
                f"{numbers['inside_share']:.2f}, Q gap {numbers['q_gap']:+.2f}, deterministic choice {shares}"
            )
    if args.csv is not None:
        write_csv(args.csv, results)
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
