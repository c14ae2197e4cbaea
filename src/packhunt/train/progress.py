"""What a run says as it goes: the plan up front, then one rich bar per phase on a terminal, else one plain line per
DAgger round and per PPO chunk (``--no-progress``, or stdout not a terminal: a log, CI, a pipe)."""

from __future__ import annotations

import sys
import time
from datetime import timedelta
from typing import Callable

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

PROGRESS_STYLES = ("bars", "lines", "off")
"""how a run shows its progress: rich bars, one plain line per round and chunk, or nothing."""


def progress_style(progress: bool | str) -> str:
    """The style of :data:`PROGRESS_STYLES` that ``progress`` asks for: ``True``/'auto': bars on a terminal, lines
    elsewhere; ``False``: 'off'; or the style itself."""
    if progress is True or progress == "auto":
        return "bars" if sys.stdout.isatty() else "lines"
    if progress is False:
        return "off"
    if progress not in PROGRESS_STYLES:
        raise ValueError(f"progress = {progress!r}; allowed: True, False, 'auto' or one of {PROGRESS_STYLES}")
    return progress


def plan_line(config, start_chunk: int, warm_start: bool) -> str:
    """The run's total env-steps, said before it starts: the warm start's on top of PPO's whole chunks."""
    ppo_steps = config.num_chunks * config.run.updates_per_chunk * config.steps_per_update
    warm = config.clone_env_steps if warm_start else 0
    parts = [f"{warm + ppo_steps:,} env-steps in all"]
    if config.clone_env_steps:
        parts.append(f"warm start {config.clone_env_steps:,} ({config.warm_start.rounds} DAgger rounds x {config.clone_envs} "
                     f"envs x {config.warm_start.rollout} steps{'' if warm_start else ', done'})")
    parts.append(f"PPO {ppo_steps:,} ({config.num_chunks} chunks x {config.run.updates_per_chunk} updates x "
                 f"{config.steps_per_update:,} steps; total_steps {config.run.total_steps:,} rounded up to whole chunks)")
    if config.actor.decision_period > 1:
        parts.append(f"a step = one decision, held {config.actor.decision_period} x dt")
    if start_chunk:
        parts.append(f"resuming at chunk {start_chunk} of {config.num_chunks}")
    return "train: " + "; ".join(parts)


def _success_text(rows: list[dict]) -> str:
    """The chunk's training success, and the curriculum's level where there is one (the success is at that level,
    so a scratch run's "success 100%" at a level of 0.2 says what it is)."""
    rates = [r["success_rate"] for r in rows if r["episodes"]]
    levels = [float(r["curriculum_level"]) for r in rows if _finite(r.get("curriculum_level"))]
    level = f" at the curriculum's a_max {max(levels):.2f}" if levels else ""
    return (f"success {np.mean(rates):.0%}" if rates else "success -") + level


def _finite(value) -> bool:
    try:
        return np.isfinite(float(value))
    except (TypeError, ValueError):
        return False


class RunProgress:
    """The bars or lines of one run, in ``style`` (of :data:`PROGRESS_STYLES`); ``say`` prints a plain line (default:
    stdout, flushed)."""

    def __init__(self, style: str, say: Callable[[str], None] | None = None):
        self.style = style
        self.say = say or (lambda line: print(line, flush=True))
        self.bar = None
        self.ppo_task = self.warm_task = None
        self.ppo_started = None

    def plan(self, line: str) -> None:
        if self.style != "off":
            self.say(line)

    def _bars(self) -> Progress:
        if self.bar is None:
            self.bar = Progress(TextColumn("[bold]{task.description:<10}"), BarColumn(),
                                TextColumn("{task.completed}/{task.total} {task.fields[unit]}"),
                                TextColumn("{task.fields[rate]}"), TextColumn("{task.fields[success]}"),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
            self.bar.start()
        return self.bar

    def start_warm(self, rounds: int) -> None:
        if self.style == "bars":
            self.warm_task = self._bars().add_task("warm start", total=rounds, unit="DAgger rounds", rate="", success="")

    def warm_round(self, done: int, rounds: int, rate: float, scores, env_steps: int) -> None:
        greedy = f"held-out {np.nanmean(scores):.0%}" if np.any(np.isfinite(scores)) else "held-out -"
        if self.style == "bars":
            self.bar.update(self.warm_task, completed=done, rate=f"{rate:,.0f} env-steps/s", success=greedy)
        elif self.style == "lines":
            self.say(f"warm start round {done}/{rounds}: {env_steps:,} env-steps, {rate:,.0f} env-steps/s, {greedy}")

    def start_ppo(self, chunks: int, done: int) -> None:
        """The PPO phase from chunk ``done`` of ``chunks``: its bar (and ETA) start now, not at the warm start."""
        self.ppo_chunks, self.ppo_first, self.ppo_started = chunks, done, time.perf_counter()
        if self.style == "bars":
            self.ppo_task = self._bars().add_task("PPO", total=chunks, completed=done, unit="chunks", rate="", success="")

    def ppo_chunk(self, chunk: int, env_steps: int, rate: float, rows: list[dict]) -> None:
        done = chunk + 1
        if self.style == "bars":
            self.bar.update(self.ppo_task, completed=done, rate=f"{rate:,.0f} env-steps/s", success=_success_text(rows))
        elif self.style == "lines":
            per_chunk = (time.perf_counter() - self.ppo_started) / (done - self.ppo_first)
            eta = timedelta(seconds=round(per_chunk * (self.ppo_chunks - done)))
            held = [r["eval_success"] for r in rows if r.get("eval_success") == r.get("eval_success")]
            held_text = f", held-out {np.mean(held):.0%}" if held else ""
            self.say(f"PPO chunk {done}/{self.ppo_chunks}: {env_steps:,} env-steps, {rate:,.0f} env-steps/s, "
                     f"{_success_text(rows)}{held_text}, ETA {eta}")

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
