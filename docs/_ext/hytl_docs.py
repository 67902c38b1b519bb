"""The HyTL docs' Sphinx extension: pages generated from the code, so that they cannot drift.

- ``hytl-env`` (directive, one env id): a task's page, read from its
  :class:`~hytl_envs.tasks.TaskSpec`, the Gymnasium sections of its env class's docstring
  (:mod:`hytl_envs.tasks.docstring`), the state layout of :mod:`hytl_envs.env`, the primitives'
  parameter table of :mod:`hytl_envs.primitives` and the task's token vocabulary. Importing an
  env class imports robosuite; no env is built and no simulation runs.
- ``hytl-env-table`` (directive): one row per task of :data:`hytl_envs.tasks.TASKS`, linked to
  its page (a task without one fails the build).
- The ``## Section`` headings of the env docstrings (Gymnasium's template) become rubrics in
  the API reference.
- A bare Markdown table under ``learning/`` (what ``hytl-plot`` and the report scripts write
  beside a figure) gets a title from its file name, and its figure when one lies beside it.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.errors import ExtensionError
from sphinx.pycode import ModuleAnalyzer
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

#: The robot part of the state, in order: the slices of :mod:`hytl_envs.env`.
ROBOT_SLICES = ("EEF_POS", "EEF_QUAT", "GRIPPER_QPOS", "GRIPPER_QVEL")
#: The sections of an env docstring shown on its page, in order, and where the generated
#: tables go (after the section's own text).
PAGE_SECTIONS = (
    "Description",
    "Action Space",
    "Observation Space",
    "Rewards",
    "Starting State",
    "Episode End",
    "Arguments",
    "Task specification",
    "Differences from MAPLE",
    "Version History",
)
_HEADING = re.compile(r"^## (.+)$", re.MULTILINE)
_STATE_DIM = re.compile(r"state=Box\((\d+),\)")
_OBJECTS = re.compile(r"\bthen (.*?)\. ``ltl``", re.DOTALL)
_OBJECT_ITEM = re.compile(r"^(?P<label>.+?) \((?P<size>\d+)(?:, (?P<note>.+))?\)$")


@dataclasses.dataclass(frozen=True)
class StateEntry:
    """One run of entries of the ``state`` vector."""

    start: int
    size: int
    content: str
    note: str = ""

    @property
    def indices(self) -> str:
        """The entries as a slice of ``state`` (``11:14``), or one index."""
        return f"``{self.start}``" if self.size == 1 else f"``{self.start}:{self.start + self.size}``"


def docstring_sections(docstring: str) -> tuple[str, dict[str, str]]:
    """An env docstring's summary line and its ``## Title`` sections, by title."""
    parts = _HEADING.split(inspect.cleandoc(docstring))
    summary, rest = parts[0].strip(), parts[1:]
    return summary, {title.strip(): text.strip() for title, text in zip(rest[::2], rest[1::2], strict=True)}


def _split_top_level(text: str) -> Iterator[str]:
    """Split an enumeration at ``, `` and `` and `` outside parentheses."""
    depth, start, index = 0, 0, 0
    while index < len(text):
        char = text[index]
        depth += {"(": 1, ")": -1}.get(char, 0)
        if depth == 0:
            for separator in (", and ", ", ", " and "):
                if text.startswith(separator, index):
                    yield text[start:index]
                    index += len(separator)
                    start = index
                    break
            else:
                index += 1
            continue
        index += 1
    yield text[start:]


def state_layout(env_id: str, observation_text: str) -> list[StateEntry]:
    """The ``state`` vector of a task, entry by entry: the robot part from the slices of
    :mod:`hytl_envs.env`, then the object part as the docstring's Observation Space lists it
    (``name (size[, note])`` items), checked to add up to the declared state size."""
    from hytl_envs import env as env_module

    attribute_docs = ModuleAnalyzer.for_module(env_module.__name__).find_attr_docs()
    entries: list[StateEntry] = []
    for name in ROBOT_SLICES:
        part: slice = getattr(env_module, name)
        if part.start != sum(entry.size for entry in entries):
            raise ExtensionError(f"hytl_envs.env.{name} does not follow the slice before it")
        content = " ".join(attribute_docs.get(("", name), [name])).strip()
        entries.append(
            StateEntry(part.start, part.stop - part.start, content, f":data:`~hytl_envs.env.{name}`")
        )
    if entries[-1].start + entries[-1].size != env_module.ROBOT_STATE_DIM:
        raise ExtensionError("the robot slices of hytl_envs.env do not cover ROBOT_STATE_DIM")

    text = " ".join(observation_text.split())
    declared, objects = _STATE_DIM.search(text), _OBJECTS.search(text)
    if declared is None or objects is None:
        raise ExtensionError(
            f"{env_id}: its Observation Space section does not follow hytl_envs.tasks.docstring"
        )
    start = env_module.ROBOT_STATE_DIM
    for item in _split_top_level(objects.group(1)):
        match = _OBJECT_ITEM.match(item.strip())
        if match is None:
            raise ExtensionError(
                f"{env_id}: the object state entry {item.strip()!r} of its docstring is not 'name (size[, note])'"
            )
        size = int(match["size"])
        label = match["label"]
        entries.append(StateEntry(start, size, label[0].upper() + label[1:], match["note"] or ""))
        start += size
    if start != int(declared.group(1)):
        raise ExtensionError(
            f"{env_id}: the object state entries of its docstring add up to {start} values, "
            f"its observation space says {declared.group(1)}"
        )
    return entries


def _table(header: tuple[str, ...] | None, rows: list[tuple[str, ...]], widths: str = "auto") -> list[str]:
    """An RST ``list-table`` (without a header row for ``header=None``)."""
    lines = [".. list-table::", f"   :header-rows: {0 if header is None else 1}", f"   :widths: {widths}", ""]
    for row in rows if header is None else [header, *rows]:
        lines += [f"   * - {row[0]}", *(f"     - {cell}" for cell in row[1:])]
    return [*lines, ""]


def parameter_table() -> list[str]:
    """The parameter slots each primitive reads: the table of :mod:`hytl_envs.primitives`'s
    module docstring, as it is written there."""
    from hytl_envs import primitives

    lines = inspect.cleandoc(primitives.__doc__ or "").splitlines()
    borders = [index for index, line in enumerate(lines) if line.startswith("====")]
    if len(borders) != 3:
        raise ExtensionError("hytl_envs.primitives' docstring has no parameter table")
    return [*lines[borders[0] : borders[2] + 1], ""]


def primitive_settings(task: Any) -> list[tuple[str, str, str]]:
    """The fields of a task's primitive settings that differ from the defaults."""
    from hytl_envs.primitives import PrimitiveConfig

    default = PrimitiveConfig()
    rows = []
    for field in dataclasses.fields(PrimitiveConfig):
        ours, theirs = getattr(task.primitive_config, field.name), getattr(default, field.name)
        if isinstance(ours, dict):
            for key in sorted(set(ours) | set(theirs)):
                if ours.get(key) != theirs.get(key):
                    rows.append(
                        (f"``{field.name}[{key!r}]``", f"``{ours.get(key)}``", f"``{theirs.get(key)}``")
                    )
        elif ours != theirs:
            rows.append((f"``{field.name}``", f"``{ours}``", f"``{theirs}``"))
    return rows


def env_page(env_id: str) -> tuple[list[str], list[Path]]:
    """The RST of a task's page (below its title) and the source files it is read from."""
    from gymnasium.envs.registration import load_env_creator

    from hytl_envs import env as env_module
    from hytl_envs import primitives
    from hytl_envs.ltl import Vocabulary
    from hytl_envs.registration import flat_id
    from hytl_envs.tasks import TASKS, docstring

    task = TASKS[env_id]
    env_class = load_env_creator(task.entry_point)
    summary, sections = docstring_sections(env_class.__doc__ or "")
    missing = [
        title for title in PAGE_SECTIONS if title not in sections and title != "Differences from MAPLE"
    ]
    if missing:
        raise ExtensionError(f"{env_id}: its env docstring has no section {', '.join(missing)}")
    k, p = primitives.NUM_PRIMITIVES, primitives.PARAM_DIM
    vocabulary = Vocabulary(task.propositions)

    lines = [summary, ""]
    lines += _table(
        None,
        [
            ("Gymnasium ids", f"``{env_id}`` (hybrid action), ``{flat_id(env_id)}`` (flat action)"),
            (
                "Action space",
                f"``Tuple(Discrete({k}), Box(-1, 1, ({p},)))``; flat: ``Box(-1, 1, ({k + p},))``",
            ),
            (
                "Observation space",
                f"``Dict(state=Box({state_size(env_id, sections)},), ltl=Box(0, {len(vocabulary) - 1}, (max_len,)))``",
            ),
            ("Propositions", ", ".join(f"``{name}``" for name in task.propositions)),
            ("Default formula", f"``{task.default_ltl}``"),
            ("Largest shaped task reward", f"{task.max_task_reward:g} (curves are normalised by it)"),
            (
                "Scripted policy",
                f":class:`hytl_envs.scripted.{task.scripted_policy}`" if task.scripted_policy else "–",
            ),
            ("Env class", f":class:`{env_class.__module__}.{env_class.__qualname__}`"),
        ],
        widths="1 3",
    )
    for title in PAGE_SECTIONS:
        if title not in sections:
            continue
        lines += [title, "=" * len(title), "", *sections[title].splitlines(), ""]
        if title == "Action Space":
            lines += [
                f"The primitive is the ``Discrete({k})`` index, or the argmax of the first {k} values of the "
                f"flat action; its parameters are the ``Box({p},)`` part, or the flat action's last {p} values:",
                "",
            ]
            lines += _table(
                ("index", "primitive", "flat action"),
                [
                    (f"``{index}``", f"``{name}``", f"score ``{index}``")
                    for index, name in enumerate(primitives.PRIMITIVE_NAMES)
                ],
            )
            lines += ["Each primitive reads the parameter slots it needs:", "", *parameter_table()]
            settings = primitive_settings(task)
            if settings:
                lines += [
                    "This task's primitive settings that differ from the defaults (:class:`~hytl_envs.primitives.PrimitiveConfig`):",
                    "",
                ]
                lines += _table(("setting", "this task", "default"), settings)
            if task.discrete_entropy_factor is not None:
                lines += [
                    f"Its discrete target entropy factor (MAPLE's per-task value) is {task.discrete_entropy_factor:g}.",
                    "",
                ]
        if title == "Observation Space":
            lines += ["``state``, entry by entry:", ""]
            lines += _table(
                ("``state[...]``", "size", "content", "note"),
                [
                    (e.indices, str(e.size), e.content, e.note or "")
                    for e in state_layout(env_id, sections[title])
                ],
                widths="2 1 6 3",
            )
            lines += [
                "``ltl``, token ids (:class:`~hytl_envs.ltl.Vocabulary` of this task's propositions):",
                "",
            ]
            lines += _table(
                ("id", "token"),
                [(f"``{index}``", f"``{token}``") for index, token in enumerate(vocabulary.tokens)],
            )
    sources = [
        Path(inspect.getfile(module))
        for module in (env_module, primitives, docstring, sys.modules[env_class.__module__])
    ]
    return lines, sources


def state_size(env_id: str, sections: dict[str, str]) -> int:
    """The ``state`` size an env docstring declares."""
    found = _STATE_DIM.search(" ".join(sections["Observation Space"].split()))
    if found is None:
        raise ExtensionError(f"{env_id}: its Observation Space section declares no state size")
    return int(found.group(1))


def env_label(env_id: str) -> str:
    """The reference label of a task's page: ``hytl-env-hytl-lift-v0``."""
    return f"hytl-env-{env_id.lower()}"


class EnvPageDirective(SphinxDirective):
    """``hytl-env ENV_ID``: the body of a task's page (an RST page: the body has sections)."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        from hytl_envs.tasks import TASKS

        env_id = self.arguments[0]
        if env_id not in TASKS:
            raise self.error(f"unknown task {env_id!r}; the tasks: {', '.join(TASKS)}")
        try:
            lines, sources = env_page(env_id)
        except ExtensionError as error:
            raise self.error(str(error)) from error
        for source in sources:
            self.env.note_dependency(str(source))
        container = nodes.container()
        lines = [f".. _{env_label(env_id)}:", "", *lines]
        nested_parse_with_titles(self.state, StringList(lines, source=f"<{env_id}>"), container)
        return container.children


class EnvTableDirective(SphinxDirective):
    """``hytl-env-table``: one row per task, linked to its page (a task without a page is an
    undefined reference, which fails a build with warnings as errors)."""

    def run(self) -> list[nodes.Node]:
        from hytl_envs.registration import flat_id
        from hytl_envs.tasks import TASKS

        rows = [
            (
                f":ref:`{env_id} <{env_label(env_id)}>`",
                f"``{flat_id(env_id)}``",
                ", ".join(f"``{name}``" for name in task.propositions),
                f"``{task.default_ltl}``",
            )
            for env_id, task in TASKS.items()
        ]
        container = nodes.container()
        table = _table(
            ("task id", "flat-action id", "propositions", "default formula"), rows, widths="3 3 4 5"
        )
        self.state.nested_parse(StringList(table), self.content_offset, container)
        return container.children


def docstring_headings_to_rubrics(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """Gymnasium's ``## Section`` lines in an env docstring become rubrics (RST has no ``##``)."""
    for index in range(len(lines) - 1, -1, -1):
        match = _HEADING.match(lines[index])
        if match:
            lines[index : index + 1] = ["", f".. rubric:: {match.group(1)}", ""]


def title_bare_tables(app: Sphinx, docname: str, source: list[str]) -> None:
    """Give a bare table page of ``learning/`` a title (its file name) and its figure."""
    if not docname.startswith("learning/"):
        return
    text = source[0]
    if not text.lstrip().startswith("|"):
        return
    stem = docname.rsplit("/", 1)[-1]
    folder = Path(app.srcdir, docname).parent
    head = [f"# `{docname.removeprefix('learning/')}.md`", ""]
    figure = "learning_curves.png" if stem == "learning_results" else f"{stem}.png"
    if (folder / figure).exists():
        head += [f"![{stem}]({figure})", "", "The table written beside the figure:", ""]
    source[0] = "\n".join(head) + "\n" + text


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("hytl-env", EnvPageDirective)
    app.add_directive("hytl-env-table", EnvTableDirective)
    app.connect("autodoc-process-docstring", docstring_headings_to_rubrics)
    app.connect("source-read", title_bare_tables)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
