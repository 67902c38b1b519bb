"""Record episodes of a HyTL task's scripted policy as a Minari dataset.

Usage::

    python scripts/record_minari.py HyTL-Lift-v0 --episodes 100       # dataset hytl/lift/scripted-v0
    python scripts/record_minari.py HyTL-Stack-Flat-v0 --episodes 50  # flat actions: hytl/stack/scripted-flat-v0
    python scripts/record_minari.py HyTL-Cleanup-v0 --ltl "F(spam_in_bin & F jello_pushed)" \\
        --dataset-id hytl/cleanup/spam-first-v0

The policies are :func:`hytl_envs.scripted.make_policy`'s. Minari's own API records the dataset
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
from typing import Any

import gymnasium

import hytl_envs  # noqa: F401  (registers the ids)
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


def check_dataset_id(dataset_id: str) -> None:
    """Refuse, before any episode runs, an id that Minari cannot parse or that a local dataset has.

    :raises ValueError: naming the problem
    """
    import minari
    from minari.dataset.minari_dataset import parse_dataset_id

    parse_dataset_id(dataset_id)  # its ValueError names the form of an id
    if dataset_id in minari.list_local_datasets():
        raise ValueError(
            f"a Minari dataset {dataset_id!r} exists already; choose another --dataset-id "
            f"or delete it first (minari delete {dataset_id})"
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
    :raises ValueError: for a dataset id that is malformed or taken (before any episode runs)
    """
    import minari

    dataset_id = default_dataset_id(task_id) if dataset_id is None else dataset_id
    check_dataset_id(dataset_id)
    project = importlib.metadata.metadata("hytl")
    urls = dict(url.split(", ", 1) for url in project.get_all("Project-URL") or [] if ", " in url)
    env = gymnasium.make(task_id, **(env_kwargs or {}))
    collector = minari.DataCollector(env, record_infos=True)
    try:
        policy = make_policy(env)  # hybrid actions, from the env's public interface
        # A flat id's action is the one-hot scores and parameters of FlattenHybridAction.
        to_dataset_action = env.get_wrapper_attr("flatten") if task_id in FLAT_ENV_IDS else None
        successes = 0
        for seed in range(first_seed, first_seed + episodes):
            observation, _ = collector.reset(seed=seed)
            while True:
                action = policy(observation)
                if to_dataset_action is not None:
                    action = to_dataset_action(action)
                observation, _, terminated, truncated, info = collector.step(action)
                if terminated or truncated:
                    break
            successes += bool(info["is_success"])
        description = (
            f"{episodes} episodes of the scripted policy (hytl_envs.scripted) on {task_id}, "
            f"reset seeds {first_seed}-{first_seed + episodes - 1}, {successes} successful; "
            "infos recorded (the env's docstring, section Info, lists them)."
        )
        return collector.create_dataset(
            dataset_id=dataset_id,
            eval_env=env.spec,  # with its arguments: recover_environment(eval_env=True) too
            algorithm_name="scripted policy (hytl_envs.scripted.make_policy)",
            author=author or project["Author"],
            author_email=author_email,
            code_permalink=urls.get("Homepage"),
            description=description,
        )
    finally:
        collector.close()


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", type=env_id, metavar="ENV_ID", help="a HyTL id, hybrid or -Flat-")
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=int, default=0, help="episode i resets with this + i")
    parser.add_argument("--dataset-id", help="Minari's namespace/name-vN (default hytl/<task>/scripted-v0)")
    parser.add_argument(
        "--ltl", type=formula, default=None, help="a custom formula over the task's propositions"
    )
    parser.add_argument("--author", help="the dataset's author (default: the project's authors)")
    parser.add_argument("--author-email")
    parser.add_verbose()
    args = parser.parse_args()
    quiet_robosuite(verbose=args.verbose)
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
    dataset_id = args.dataset_id or default_dataset_id(args.task)
    try:
        check_dataset_id(dataset_id)
    except ValueError as error:
        parser.error(f"--dataset-id: {error}")
    start = time.perf_counter()
    dataset = record(
        args.task, args.episodes, dataset_id, args.first_seed, env_kwargs, args.author, args.author_email
    )
    print(
        f"recorded {dataset.total_episodes} episodes ({dataset.total_steps} primitive calls) of {args.task} "
        f"as the Minari dataset {dataset_id} in {time.perf_counter() - start:.0f} s; "
        f'read it with minari.load_dataset("{dataset_id}")'
    )


if __name__ == "__main__":
    main()
