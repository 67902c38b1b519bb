"""SB3 callbacks that count what the paper counts: low-level steps, not primitive calls.

One ``env.step`` of a ``hytl_envs`` task executes a whole primitive (1 to 25 low-level
controller steps, reported as ``info["low_level_steps"]``). The model counts them
(:attr:`hytl_sb3.HybridSAC.num_low_level_steps`); :class:`LowLevelStepCounter` reads its count,
logs it beside the primitive calls, and stops training when the low-level budget is spent; the
evaluation, checkpoint and progress callbacks are driven by it.
"""

from __future__ import annotations

import sys
import time
from collections import Counter, deque
from typing import Any, TextIO

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv
from tqdm.auto import tqdm

from hytl_sb3.runs.checkpoints import save_checkpoint
from hytl_sb3.runs.evaluation import evaluate, step_count
from hytl_sb3.runs.folder import Checkpoint, RunFolder
from hytl_sb3.runs.options import RunOptions


class LowLevelStepCounter(BaseCallback):
    """Low-level steps, primitive calls, episodes and successes; stop at ``budget``.

    The low-level steps are the model's :attr:`~hytl_sb3.HybridSAC.num_low_level_steps`, with
    those of the step in progress (``on_step`` comes before SB3 stores it; HybridSAC also stores
    the step at which this callback stops training, so a checkpoint holds every step counted).

    It also logs ``rollout/calls_<primitive>``: the share of the last :attr:`PRIMITIVE_WINDOW`
    training calls that chose each primitive seen so far (``info["primitive"]``), so that a
    policy collapsing onto one or two primitives shows in the training logs, and
    ``rollout/<primitive>_hits`` (e.g. ``rollout/grasp_hits``): the share of the last
    :attr:`HIT_WINDOW` calls of each primitive with an affordance (reach, grasp, push) whose
    target scored affordance 1 (``info["affordance"]``), i.e. whether it learned to aim.

    :param budget: low-level steps to train for (``None``: no limit)
    :param counters: counters restored from a checkpoint
    """

    #: Training calls over which ``rollout/calls_<primitive>`` is taken.
    PRIMITIVE_WINDOW = 1000
    #: Calls of one primitive over which ``rollout/<primitive>_hits`` is taken.
    HIT_WINDOW = 200
    #: Primitives whose affordance always scores 1 (nothing to hit).
    NO_AFFORDANCE = ("atomic", "release")

    def __init__(self, budget: int | None = None, counters: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.budget = budget
        counters = counters or {}
        self.recent_primitives: deque[str] = deque(
            counters.get("recent_primitives", []), maxlen=self.PRIMITIVE_WINDOW
        )
        # per primitive, its calls in the window, kept up to date on every call (not recounted)
        self._primitive_counts = Counter(dict.fromkeys(self.recent_primitives, 0))  # in order of first use
        self._primitive_counts.update(self.recent_primitives)
        self.recent_hits: dict[str, deque[bool]] = {
            name: deque(hits, maxlen=self.HIT_WINDOW)
            for name, hits in counters.get("recent_hits", {}).items()
        }
        self.low_level_steps = int(counters.get("low_level_steps", 0))
        self.primitive_calls = int(counters.get("primitive_calls", 0))
        self.episodes = int(counters.get("episodes", 0))
        self.recent_successes: deque[bool] = deque(counters.get("recent_successes", []), maxlen=100)
        self.recent_lengths: deque[int] = deque(counters.get("recent_lengths", []), maxlen=100)
        self._mean_length = float(np.mean(self.recent_lengths)) if self.recent_lengths else None
        self.start_time = time.time()
        self.start_steps = self.low_level_steps

    def state(self) -> dict[str, Any]:
        """The counters, for a checkpoint."""
        return {
            "low_level_steps": self.low_level_steps,
            "primitive_calls": self.primitive_calls,
            "episodes": self.episodes,
            "recent_successes": list(self.recent_successes),
            "recent_lengths": list(self.recent_lengths),
            "recent_primitives": list(self.recent_primitives),
            "recent_hits": {name: list(hits) for name, hits in self.recent_hits.items()},
        }

    def primitive_shares(self) -> dict[str, float]:
        """Each primitive seen so far and its share of the recent training calls."""
        total = max(len(self.recent_primitives), 1)
        return {name: count / total for name, count in self._primitive_counts.items()}

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.recent_successes)) if self.recent_successes else float("nan")

    @property
    def speed(self) -> float:
        """Low-level steps per second since this process started counting."""
        return (self.low_level_steps - self.start_steps) / max(time.time() - self.start_time, 1e-9)

    def _on_step(self) -> bool:
        infos = self.locals.get("infos", [])
        dones = self.locals.get("dones")
        if dones is None:
            dones = [False] * len(infos)
        self.primitive_calls += len(infos)
        in_progress = sum(step_count(info, "low_level_steps") for info in infos)
        self.low_level_steps = self.model.num_low_level_steps + in_progress
        for info, done in zip(infos, dones, strict=False):
            if "primitive" in info:
                if len(self.recent_primitives) == self.PRIMITIVE_WINDOW:
                    self._primitive_counts[self.recent_primitives[0]] -= 1  # about to drop out
                name = str(info["primitive"])
                self.recent_primitives.append(name)
                self._primitive_counts[name] += 1
                if name not in self.NO_AFFORDANCE and "affordance" in info:
                    hits = self.recent_hits.setdefault(name, deque(maxlen=self.HIT_WINDOW))
                    hits.append(bool(info["affordance"] >= 1.0))
            if done:
                self.episodes += 1
                self.recent_successes.append(bool(info.get("is_success", False)))
                self.recent_lengths.append(step_count(info, "episode_low_level_steps"))
                self._mean_length = float(np.mean(self.recent_lengths))
        self.logger.record("time/low_level_steps", self.low_level_steps)
        self.logger.record("time/primitive_calls", self.primitive_calls)
        self.logger.record("time/episodes", self.episodes)
        self.logger.record("time/low_level_steps_per_s", self.speed)
        if self._mean_length is not None:
            self.logger.record("rollout/ep_low_level_steps_mean", self._mean_length)
        for name, share in self.primitive_shares().items():
            self.logger.record(f"rollout/calls_{name}", share)
        for name, hits in self.recent_hits.items():
            self.logger.record(f"rollout/{name}_hits", float(np.mean(hits)))
        return self.budget is None or self.low_level_steps < self.budget


class _EveryLowLevelSteps(BaseCallback):
    """Base of callbacks that act every ``interval`` low-level steps of a counter."""

    def __init__(self, counter: LowLevelStepCounter, interval: int) -> None:
        super().__init__()
        if interval <= 0:
            raise ValueError(f"interval must be positive, got {interval}")
        self.counter = counter
        self.interval = interval
        self.next_at = (counter.low_level_steps // interval + 1) * interval

    def _on_step(self) -> bool:
        if self.counter.low_level_steps >= self.next_at:
            self.next_at = (self.counter.low_level_steps // self.interval + 1) * self.interval
            self.act()
        return True

    def act(self) -> None:
        raise NotImplementedError


class PeriodicEvaluation(_EveryLowLevelSteps):
    """Deterministic evaluation every ``interval`` low-level steps, logged and appended to a CSV.

    Logs ``eval/mean_reward``, ``eval/mean_step_reward`` (the paper's per-primitive reward),
    ``eval/success_rate``, ``eval/mean_low_level_steps`` and ``eval/compositionality`` (over the
    successful episodes; ``nan`` with fewer than two). Each evaluation also replaces the run's
    record of its successful episodes' task sketches
    (:meth:`~hytl_sb3.runs.folder.RunFolder.write_evaluation_sketches`), from which a sweep
    compares the seeds' final sketches.
    """

    FIELDS = (
        "low_level_steps",
        "primitive_calls",
        "success_rate",
        "mean_return",
        "std_return",
        "mean_step_reward",
        "mean_low_level_steps",
        "compositionality",
    )

    def __init__(
        self,
        counter: LowLevelStepCounter,
        interval: int,
        eval_env: VecEnv,
        episodes: int,
        run: RunFolder,
        seed: int = 10_000,
    ) -> None:
        super().__init__(counter, interval)
        self.eval_env = eval_env
        self.episodes = episodes
        self.run = run
        self.seed = seed
        self.last_summary: dict[str, float] | None = None

    def act(self) -> None:
        result = evaluate(self.model, self.eval_env, self.episodes, seed=self.seed)
        summary = result.summary()
        for key in (
            "mean_return",
            "mean_step_reward",
            "success_rate",
            "mean_low_level_steps",
            "compositionality",
        ):
            self.logger.record(f"eval/{key.replace('mean_return', 'mean_reward')}", summary[key])
        row = {
            "low_level_steps": self.counter.low_level_steps,
            "primitive_calls": self.counter.primitive_calls,
            **{key: summary[key] for key in self.FIELDS[2:]},
        }
        self.run.append_evaluation(row, self.FIELDS)
        self.run.write_evaluation_sketches(self.counter.low_level_steps, result.successful_sketches)
        self.last_summary = summary


class PeriodicCheckpoint(_EveryLowLevelSteps):
    """A checkpoint (weights, replay buffer, counters) every ``options.checkpoint_every`` low-level steps.

    The checkpoint is written at the end of the rollout in which its step fell, once SB3 has
    stored that step's transitions, so that the buffer holds every step its counters count.

    :param options: the run's options: ``checkpoint_every``, ``keep_checkpoints`` (the newest
        intact checkpoints to keep) and ``keep_every`` (also keep, as a milestone, the first
        checkpoint after each multiple of this many low-level steps)
    :param run_id: the run's identity, recorded in every checkpoint
    """

    def __init__(
        self, counter: LowLevelStepCounter, run: RunFolder, options: RunOptions, run_id: str | None = None
    ) -> None:
        super().__init__(counter, options.checkpoint_every)
        self.run = run
        self.keep, self.keep_every = options.keep_checkpoints, options.keep_every
        self.run_id = run_id
        self.due = False
        self.last_milestone = counter.low_level_steps // self.keep_every if self.keep_every else 0

    def save(self) -> Checkpoint:
        milestone = False
        if self.keep_every:
            reached = self.counter.low_level_steps // self.keep_every
            milestone, self.last_milestone = reached > self.last_milestone, max(reached, self.last_milestone)
        self.due = False
        return save_checkpoint(
            self.model,
            self.run,
            self.counter.low_level_steps,
            {"counters": self.counter.state()},
            keep=self.keep,
            run_id=self.run_id,
            milestone=milestone,
        )

    def act(self) -> None:
        self.due = True

    def _on_rollout_end(self) -> None:
        if self.due:
            self.save()


class LowLevelProgressBar(BaseCallback):
    """Progress over the low-level budget, and one line per evaluation as it happens.

    On a terminal: a tqdm bar with the episodes, the recent training success rate, the latest
    evaluation's success rate and the speed. Elsewhere (a log file, a pipe), where tqdm's
    carriage-return updates would pile up, a status line each time the run passes a multiple
    of ``log_fraction`` of the budget, with the speed since the previous line (the recent rate,
    not an average since the start, which hides a run that slowed down). Each evaluation of
    ``evaluation`` is printed as one line (``Eval low_level_steps=…``, in the spirit of SB3's
    ``EvalCallback``), with or without the bar.

    :param counter: the step counter the progress is read from
    :param evaluation: the periodic evaluation whose results are printed
    :param disable: no bar and no status lines (evaluations are still printed)
    :param stream: where the bar and status lines go (default: stderr; evaluations go to stdout)
    :param log_fraction: the share of the budget between two status lines off a terminal
    """

    def __init__(
        self,
        counter: LowLevelStepCounter,
        evaluation: PeriodicEvaluation | None = None,
        disable: bool = False,
        stream: TextIO | None = None,
        log_fraction: float = 0.05,
    ) -> None:
        super().__init__()
        self.counter = counter
        self.evaluation = evaluation
        self.disable = disable
        self.stream = stream if stream is not None else sys.stderr
        self.log_fraction = log_fraction
        self.bar: tqdm | None = None
        self._reported: dict[str, float] | None = None
        self._postfix_key: tuple[int, int] | None = None
        self._line_every = 1
        self._next_line_at = 0
        self._last_line = (0, 0.0)  # (low-level steps, time) of the previous status line

    @property
    def interactive(self) -> bool:
        return bool(getattr(self.stream, "isatty", lambda: False)())

    def _on_training_start(self) -> None:
        if self.disable:
            return
        if self.interactive:
            self.bar = tqdm(
                total=self.counter.budget,
                initial=self.counter.low_level_steps,
                unit="step",
                desc="low-level steps",
                dynamic_ncols=True,
                file=self.stream,
            )
        else:
            steps = self.counter.low_level_steps
            self._line_every = max(round((self.counter.budget or 0) * self.log_fraction), 1)
            self._next_line_at = (steps // self._line_every + 1) * self._line_every
            self._last_line = (steps, time.time())

    def _status(self) -> dict[str, Any]:
        rate = self.counter.success_rate
        status: dict[str, Any] = {
            "episodes": self.counter.episodes,
            "success": "n/a" if np.isnan(rate) else f"{rate:.2f}",
        }
        summary = self.evaluation.last_summary if self.evaluation is not None else None
        if summary is not None:
            status["eval_success"] = f"{summary['success_rate']:.2f}"
        return status

    def _write(self, line: str, results: bool = False) -> None:
        """Write a line past the bar: an evaluation's to stdout, a status line to the stream."""
        stream = sys.stdout if results else self.stream
        if self.bar is not None:
            self.bar.write(line, file=stream)
        else:
            print(line, file=stream, flush=True)

    def _status_line(self) -> None:
        """The status line off a terminal, with the speed since the previous one."""
        steps, now = self.counter.low_level_steps, time.time()
        last_steps, last_time = self._last_line
        speed = (steps - last_steps) / max(now - last_time, 1e-9)
        self._last_line = (steps, now)
        self._next_line_at = (steps // self._line_every + 1) * self._line_every
        budget = self.counter.budget
        done = f"/{budget} ({steps / budget:.0%})" if budget else ""
        status = ", ".join(f"{key} {value}" for key, value in self._status().items())
        self._write(f"low-level steps {steps}{done}: {status}, {speed:.0f} steps/s recently")

    def _on_step(self) -> bool:
        summary = self.evaluation.last_summary if self.evaluation is not None else None
        if summary is not None and summary is not self._reported:
            self._reported = summary
            self._write(
                f"Eval low_level_steps={self.counter.low_level_steps} (primitive calls "
                f"{self.counter.primitive_calls}): success_rate={summary['success_rate']:.2f}, "
                f"mean_return={summary['mean_return']:.2f} +/- {summary['std_return']:.2f}, "
                f"mean_low_level_steps={summary['mean_low_level_steps']:.1f}",
                results=True,
            )
        if self.bar is not None:
            steps = self.counter.low_level_steps
            if self.bar.total is not None and steps > self.bar.total:
                # The last primitive call runs to its end past the budget: a count above tqdm's
                # total would drop the bar and the percentage, so the total follows it.
                self.bar.total = steps
            self.bar.update(steps - self.bar.n)
            postfix_key = (self.counter.episodes, id(summary))  # what the postfix shows changes
            if postfix_key != self._postfix_key:
                self._postfix_key = postfix_key
                self.bar.set_postfix(self._status(), refresh=False)
        elif not self.disable and self.counter.low_level_steps >= self._next_line_at:
            self._status_line()
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
