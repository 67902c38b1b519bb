"""Record episodes of a HyTL task's scripted policy, or of a trained run, as a Minari dataset.

Usage::

    python scripts/record_minari.py HyTL-Lift-v0 --episodes 100       # dataset hytl/lift/scripted-v0
    python scripts/record_minari.py HyTL-Stack-Flat-v0 --episodes 50  # flat actions: hytl/stack/scripted-flat-v0
    python scripts/record_minari.py HyTL-Cleanup-v0 --ltl "F(spam_in_bin & F jello_pushed)" \\
        --dataset-id hytl/cleanup/spam-first-v0
    python scripts/record_minari.py --run runs/lift-hytl --episodes 20  # hytl/lift/hytl-v0

The scripted policies are :func:`hytl_envs.scripted.make_policy`'s. ``--run RUN_DIR`` records a
``hytl-train`` run's deterministic policy instead (the final model, or ``--checkpoint``), on the
run's env (its env kwargs, and the flat action of its primitives), from ``hytl-eval``'s fresh
seeds unless ``--first-seed`` says otherwise. Minari's own API records the dataset
(``minari.DataCollector(env, record_infos=True)``, then ``create_dataset``), in its default
HDF5 format, under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``). The actions are
the id's: ``Tuple(Discrete(5), Box(-1, 1, (8,)))`` for a hybrid id, ``Box(-1, 1, (13,))`` for a
``-Flat-`` id. Every ``info`` is recorded (the env's docstring, section *Info*, lists the keys).
The env spec is kept with its arguments (``--ltl`` too), so ``dataset.recover_environment()``
makes the same env again. Episode ``i`` starts from ``reset(seed=first_seed + i)``; Minari
stores each episode's seed.

Minari 0.5.4 needs numpy 2 and robosuite 1.5.2 pins numpy < 2: run this in the venv of
``docs/recipes/minari.md``. A bad argument, Minari missing or a dataset id already taken is
one line, ``error: ...``, with exit status 2.
"""

from __future__ import annotations

import importlib.metadata
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

import hytl_envs  # noqa: F401  (registers the ids)
from hytl_envs.actions import flatten_action
from hytl_envs.console import ScriptParser, env_id, formula, positive_int, quiet_robosuite
from hytl_envs.registration import FLAT_ENV_IDS
from hytl_envs.scripted import make_policy
from hytl_envs.tasks import TASKS

#: The page that says how to install Minari beside the suite.
RECIPE = "docs/recipes/minari.md"


def default_dataset_id(task_id: str) -> str:
    """``hytl/<task>/scripted-v0`` (``scripted-flat-v0`` for a flat id): ``HyTL-NutAssembly-v0``
    → ``hytl/nut-assembly/scripted-v0``."""
    hybrid = FLAT_ENV_IDS.get(task_id, task_id)
    name = hybrid.removeprefix("HyTL-").rsplit("-", 1)[0]
    kebab = re.sub(r"(?<!^)(?=[A-Z])", "-", name).lower()
    return f"hytl/{kebab}/scripted{'-flat' if task_id in FLAT_ENV_IDS else ''}-v0"


class DatasetIdError(ValueError):
    """A dataset id that Minari cannot parse, or one that a local dataset has."""


def check_dataset_id(dataset_id: str) -> None:
    """Refuse, before any episode runs, an id that Minari cannot parse or that a local dataset has.

    :raises DatasetIdError: naming the problem
    """
    import minari
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
    except ValueError as error:  # it names the form of an id
        raise DatasetIdError(str(error)) from None
    if dataset_id in minari.list_local_datasets():
        raise DatasetIdError(
            f"a Minari dataset {dataset_id!r} exists already; choose another --dataset-id "
            f"or delete it first (minari delete {dataset_id})"
        )


Policy = Callable[[dict[str, np.ndarray]], Any]


def run_episodes(
    collector: Any, policy: Policy, seeds: range, on_start: Callable[[], None] | None = None
) -> int:
    """One episode of ``policy`` from each ``reset(seed=...)`` through the collector; the successes.

    :param on_start: called before each episode's first action (a recurrent policy's reset)
    """
    successes = 0
    for seed in seeds:
        observation, _ = collector.reset(seed=seed)
        if on_start is not None:
            on_start()
        while True:
            observation, _, terminated, truncated, info = collector.step(policy(observation))
            if terminated or truncated:
                break
        successes += bool(info["is_success"])
    return successes


def save_dataset(
    collector: Any,
    dataset_id: str,
    algorithm: str,
    description: str,
    author: str | None,
    author_email: str | None,
) -> Any:
    """The collector's episodes as the Minari dataset ``dataset_id``, with the env spec and metadata."""
    project = importlib.metadata.metadata("hytl")
    urls = dict(url.split(", ", 1) for url in project.get_all("Project-URL") or [] if ", " in url)
    return collector.create_dataset(
        dataset_id=dataset_id,
        eval_env=collector.env.spec,  # with its arguments: recover_environment(eval_env=True) too
        algorithm_name=algorithm,
        author=author or project["Author"],
        author_email=author_email,
        code_permalink=urls.get("Homepage"),
        description=f"{description}; infos recorded (the env's docstring, section Info, lists them).",
    )


def record(
    task_id: str,
    episodes: int,
    dataset_id: str | None = None,
    first_seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    author: str | None = None,
    author_email: str | None = None,
) -> Any:
    """Record ``episodes`` episodes of ``task_id``'s scripted policy as a Minari dataset.

    :param task_id: a HyTL id, hybrid (``HyTL-Lift-v0``) or flat (``HyTL-Lift-Flat-v0``): the
        dataset's actions are that id's
    :param dataset_id: Minari's ``namespace/name-vN`` (default :func:`default_dataset_id`)
    :param first_seed: the seed of the first episode's reset; episode ``i`` uses ``first_seed + i``
    :param env_kwargs: arguments of ``gymnasium.make`` (``ltl``, ``horizon``...), kept in the spec
    :param author: the dataset's author (default: the project's authors)
    :returns: the dataset, a ``minari.MinariDataset``
    :raises DatasetIdError: for a dataset id that is malformed or taken (before any episode runs)
    """
    import minari

    dataset_id = default_dataset_id(task_id) if dataset_id is None else dataset_id
    check_dataset_id(dataset_id)
    env = gymnasium.make(task_id, **(env_kwargs or {}))
    collector = minari.DataCollector(env, record_infos=True)
    try:
        scripted = make_policy(env)  # hybrid actions, from the env's public interface
        flat = task_id in FLAT_ENV_IDS

        def policy(observation: dict[str, np.ndarray]) -> Any:
            action = scripted(observation)
            # a flat id's env takes the one-hot scores and the parameters in one Box
            return flatten_action(action) if flat else action

        seeds = range(first_seed, first_seed + episodes)
        successes = run_episodes(collector, policy, seeds)
        description = (
            f"{episodes} episodes of the scripted policy (hytl_envs.scripted) on {task_id}, "
            f"reset seeds {seeds.start}-{seeds.stop - 1}, {successes} successful"
        )
        algorithm = "scripted policy (hytl_envs.scripted.make_policy)"
        return save_dataset(collector, dataset_id, algorithm, description, author, author_email)
    finally:
        collector.close()


def record_run(
    run_dir: str | Path,
    episodes: int,
    dataset_id: str | None = None,
    first_seed: int | None = None,
    checkpoint: str | None = None,
    author: str | None = None,
    author_email: str | None = None,
) -> Any:
    """Record ``episodes`` deterministic episodes of a ``hytl-train`` run's policy as a Minari dataset.

    The env is the run's (its id, env kwargs and primitives: the flat action it acts in), the
    model the one ``hytl-eval`` loads (the final model, or ``checkpoint``).

    :param dataset_id: default ``hytl/<task>/<method>-v0``
    :param first_seed: default ``hytl-eval``'s fresh seeds (1,000,000 + the run's seed)
    :raises RunError: for a folder that is no usable run (before any episode runs)
    :raises DatasetIdError: for a dataset id that is malformed or taken (before any episode runs)
    """
    import minari
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hytl_sb3.cli.evaluate import FRESH_SEED_OFFSET
    from hytl_sb3.presets import flatten_env
    from hytl_sb3.runs import RunFolder
    from hytl_sb3.runs.checkpoints import checkpoint_for
    from hytl_sb3.runs.models import load_run_model, read_run

    run = RunFolder(run_dir)
    _, options, preset, run_id = read_run(run)
    if checkpoint is not None:  # a wrong name fails before robosuite starts
        checkpoint_for(run, checkpoint, options.checkpoint_every)
    if dataset_id is None:
        dataset_id = default_dataset_id(options.env).replace("/scripted-v0", f"/{preset.name}-v0")
    check_dataset_id(dataset_id)
    env = flatten_env(gymnasium.make(options.env, **options.env_kwargs), preset.primitives)
    collector = minari.DataCollector(env, record_infos=True)
    try:
        # The model is built on a vector view of the collector's env; the episodes step the
        # collector itself, one batched observation at a time, as hytl-eval's do.
        model, chosen = load_run_model(
            run,
            DummyVecEnv([lambda: collector]),
            checkpoint,
            tool="record_minari",
            recorded=(options, preset, run_id),
        )
        recurrent: dict[str, Any] = {}

        def policy(observation: dict[str, np.ndarray]) -> np.ndarray:
            batch = {key: value[None] for key, value in observation.items()}
            action, recurrent["state"] = model.predict(
                batch, state=recurrent["state"], episode_start=recurrent["start"], deterministic=True
            )
            recurrent["start"] = np.zeros(1, dtype=bool)
            return action[0]

        def on_start() -> None:  # a waypoint plan is drawn at an episode's first call
            recurrent.update(state=None, start=np.ones(1, dtype=bool))

        start = FRESH_SEED_OFFSET + options.seed if first_seed is None else first_seed
        seeds = range(start, start + episodes)
        successes = run_episodes(collector, policy, seeds, on_start)
        description = (
            f"{episodes} deterministic episodes of the {preset.name} policy of the hytl-train run "
            f"{run.path.name} ({chosen.name}, {chosen.low_level_steps} low-level steps) on {options.env}, "
            f"reset seeds {seeds.start}-{seeds.stop - 1}, {successes} successful"
        )
        algorithm = f"hytl_sb3 {preset.name} ({chosen.name})"
        return save_dataset(collector, dataset_id, algorithm, description, author, author_email)
    finally:
        collector.close()


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", type=env_id, nargs="?", metavar="ENV_ID", help="a HyTL id, hybrid or -Flat-")
    parser.add_argument(
        "--run", type=Path, metavar="RUN_DIR", help="record a hytl-train run's policy instead"
    )
    parser.add_argument(
        "--checkpoint", help="with --run: a checkpoint's name or step (default: the final model)"
    )
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_argument(
        "--first-seed", type=int, help="episode i resets with this + i (default 0; with --run, hytl-eval's)"
    )
    parser.add_argument("--dataset-id", help="Minari's namespace/name-vN (default hytl/<task>/scripted-v0)")
    parser.add_argument(
        "--ltl", type=formula, default=None, help="a custom formula over the task's propositions"
    )
    parser.add_argument("--author", help="the dataset's author (default: the project's authors)")
    parser.add_argument("--author-email")
    parser.add_verbose()
    args = parser.parse_args()
    quiet_robosuite(verbose=args.verbose)
    if (args.task is None) == (args.run is None):
        parser.error("name either a task (ENV_ID) or a run (--run RUN_DIR)")
    if args.run is not None and args.ltl is not None:
        parser.error("--ltl is for the scripted policy: a run is recorded on the task it trained on")
    if args.run is None and args.checkpoint is not None:
        parser.error("--checkpoint is a checkpoint of --run RUN_DIR")
    env_kwargs = {}
    if args.ltl is not None:
        propositions = TASKS[FLAT_ENV_IDS.get(args.task, args.task)].propositions
        unknown = sorted(args.ltl.propositions - set(propositions))
        if unknown:
            parser.error(
                f"--ltl: {', '.join(unknown)} is not a proposition of {args.task} "
                f"(its propositions: {', '.join(propositions)})"
            )
        env_kwargs["ltl"] = str(args.ltl)
    try:
        import minari  # noqa: F401
    except ImportError:
        parser.error(
            f"Minari is not installed here: it needs numpy 2, see {RECIPE} for the venv that has both"
        )
    start = time.perf_counter()
    try:
        if args.run is not None:
            from hytl_sb3.runs import RunError

            try:
                dataset = record_run(
                    args.run,
                    args.episodes,
                    args.dataset_id,
                    args.first_seed,
                    args.checkpoint,
                    args.author,
                    args.author_email,
                )
            except RunError as error:
                parser.error(f"--run: {error}")
            source = f"the run {args.run}"
        else:
            first_seed = 0 if args.first_seed is None else args.first_seed
            dataset = record(
                args.task,
                args.episodes,
                args.dataset_id,
                first_seed,
                env_kwargs,
                args.author,
                args.author_email,
            )
            source = args.task
    except DatasetIdError as error:
        parser.error(f"--dataset-id: {error}")
    dataset_id = dataset.id
    print(
        f"recorded {dataset.total_episodes} episodes ({dataset.total_steps} primitive calls) of {source} "
        f"as the Minari dataset {dataset_id} in {time.perf_counter() - start:.0f} s; "
        f'read it with minari.load_dataset("{dataset_id}")'
    )


if __name__ == "__main__":
    main()
