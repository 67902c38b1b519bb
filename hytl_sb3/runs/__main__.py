"""``python -m hytl_sb3.runs SPEC.json``: train one run described by a JSON file, in this process.

A sweep starts each trial this way, in a child process of its own (so a trial's env processes,
signals and crashes stay its own). The file holds::

    {"run_dir": "...", "resume": false, "options": {RunOptions fields}, "preset_overrides": {...},
     "threads": 1}

With ``"resume": true`` the run continues from its newest checkpoint with ``options["steps"]``
as its budget. Exit status: 0 finished, 128 + signal when stopped by a signal (checkpointed),
2 for a :class:`~hytl_sb3.runs.RunError` (a missing or malformed spec file included), printed as
one line; any other exception is a bug and shows its traceback (exit status 1).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from hytl_envs.console import quiet_robosuite
from hytl_sb3.runs import RunError, RunFolder, RunOptions, resume_run, train_run
from hytl_sb3.runs.folder import read_json_table


def read_spec(path: Path) -> dict[str, Any]:
    """The spec file's table, with its ``run_dir`` and ``options`` checked.

    :raises RunError: if the file is missing or malformed
    """
    spec = read_json_table(path)
    if not isinstance(spec.get("run_dir"), str) or not isinstance(spec.get("options"), dict):
        raise RunError(f"{path} needs a run_dir (a path) and options (a table)")
    if not isinstance(spec.get("preset_overrides", {}), dict):
        raise RunError(f"{path}: preset_overrides must be a table")
    threads = spec.get("threads", 1)
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise RunError(f"{path}: threads must be a positive integer, got {threads!r}")
    return spec


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m hytl_sb3.runs SPEC.json", file=sys.stderr)
        raise SystemExit(2)
    try:
        spec = read_spec(Path(argv[0]))
        quiet_robosuite(verbose=bool(spec.get("verbose", False)))
        run = RunFolder(spec["run_dir"])
        options = RunOptions.from_mapping(spec["options"], where=argv[0])
        command = [sys.executable, "-m", "hytl_sb3.runs", argv[0]]
        threads = spec.get("threads", 1)
        if spec.get("resume"):
            resume_run(run, options.steps, command=command, threads=threads, progress=False)
        else:
            preset = options.preset(spec.get("preset_overrides", {}))
            train_run(run, options, preset, command=command, threads=threads, progress=False)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
