"""``python -m hytl_sb3.runs SPEC.json``: train one run described by a JSON file, in this process.

A sweep starts each trial this way, in a child process of its own (so a trial's env processes,
signals and crashes stay its own). The file holds::

    {"run_dir": "...", "resume": false, "options": {RunOptions fields}, "preset_overrides": {...},
     "threads": 1}

With ``"resume": true`` the run continues from its newest checkpoint with ``options["steps"]``
as its budget. Exit status: 0 finished, 128 + signal when stopped by a signal (checkpointed),
2 for a :class:`~hytl_sb3.runs.RunError`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hytl_envs.console import quiet_robosuite
from hytl_sb3.runs import RunError, RunFolder, RunOptions, resume_run, train_run


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m hytl_sb3.runs SPEC.json", file=sys.stderr)
        raise SystemExit(2)
    try:
        spec = json.loads(Path(argv[0]).read_text())
        quiet_robosuite(verbose=bool(spec.get("verbose", False)))
        run = RunFolder(spec["run_dir"])
        options = RunOptions.from_mapping(spec["options"], where=argv[0])
        command = [sys.executable, "-m", "hytl_sb3.runs", argv[0]]
        threads = int(spec.get("threads", 1))
        if spec.get("resume"):
            resume_run(run, options.steps, command=command, threads=threads, progress=False)
        else:
            preset = options.preset(spec.get("preset_overrides", {}))
            train_run(run, options, preset, command=command, threads=threads, progress=False)
    except (RunError, OSError, KeyError, json.JSONDecodeError) as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
