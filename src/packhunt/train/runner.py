"""The thin Python loop around the jitted chunks: progress bar, metrics, TensorBoard, checkpoints, resume.

The loop is here (:func:`train`); what it writes as it goes is :mod:`packhunt.train.metrics`, the best policy
:mod:`packhunt.train.best`, and where a run starts (fresh or from a checkpoint) :mod:`packhunt.train.resume`. Their
names are re-exported here, where the benchmarks and the tests have always found them.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.io import cells_text
from packhunt.train import checkpoint
from packhunt.train.best import BEST, BestTracker
from packhunt.train.clone import Cloner
from packhunt.train.config import TrainConfig, config_table
from packhunt.train.interrupt import Interrupt
from packhunt.train.mappo import Trainer
from packhunt.train.metrics import (EPISODE_FIELDS, EPISODES, METRIC_FIELDS, METRICS, MetricsCsv, TensorBoard,
                                    clone_row, episode_rows, summarize)
from packhunt.train.progress import RunProgress, plan_line, progress_style
from packhunt.train.resume import RESUME_OPTIONS, RunStart, check_resume, lr_segments, trainer_and_start

__all__ = ["BEST", "CLONE", "EPISODES", "EPISODE_FIELDS", "METRICS", "METRIC_FIELDS", "RESUME_OPTIONS", "BestTracker",
           "MetricsCsv", "RunResult", "check_resume", "episode_rows", "eval_cells_text", "held_out", "lr_segments",
           "summarize", "train"]

CLONE = "clone.ckpt"


def _header(trainer: Trainer, chunk: int, updates: int, env_steps: int, wall_s: float) -> dict:
    """A checkpoint's header: the config, where the run stands and the learning rate's segments."""
    return dict(config=config_table(trainer.config), chunk=chunk, updates=updates, env_steps=env_steps,
                wall_s=wall_s, lr_segments=[list(s) for s in trainer.lr_segments])


def _seed(tree, i: int):
    """Seed ``i``'s slice of a tree batched over seeds, as host arrays."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x[i]), tree)


def _counts(config: TrainConfig, chunk: int) -> tuple[int, int]:
    """``(updates, env_steps)`` once ``chunk`` is done; the env-steps count the warm start's first."""
    updates = (chunk + 1) * config.run.updates_per_chunk
    return updates, config.clone_env_steps + updates * config.steps_per_update


def _out_of_time(started: float, time_limit_s: float | None) -> bool:
    return time_limit_s is not None and time.perf_counter() - started >= time_limit_s


def _checkpoint_due(config: TrainConfig, chunk: int, last: bool) -> bool:
    """A periodic checkpoint after ``chunk`` every ``checkpoint_every`` chunks; always after the ``last``."""
    return (chunk + 1) % config.run.checkpoint_every == 0 or last


class RunResult(NamedTuple):
    """How :func:`train` ended: ``status`` 'finished' (every chunk done), 'already finished' (a resume of a run with
    nothing left), 'stopped' (``max_chunks`` / ``time_limit_s``) or 'interrupted' (Ctrl-C); ``phase`` 'warm start' or
    'PPO' (where it was)."""

    status: str
    phase: str
    chunk: int  # the PPO chunks done
    env_steps: int


def train(
    config: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool | str = True,
    warn: Callable[[str], None] = print,
    max_chunks: int | None = None,
    time_limit_s: float | None = None,
) -> dict:
    """Train ``config`` into the run folder ``out``; returns the metrics rows, the final checkpoint, the runner and
    how it ended (``result``, a :class:`RunResult`).

    ``resume`` goes on from the newest valid checkpoint of ``out``; a larger ``total_steps`` than the checkpoint's
    extends the run (with a constant learning rate bit for bit as a run given that total from the start).
    ``max_chunks`` / ``time_limit_s`` stop early (after a whole chunk), with a checkpoint at the stop; so does Ctrl-C
    (in the main thread), whose second press quits at once. ``progress``: bars on a terminal and plain lines
    elsewhere (True), plain lines ('lines') or nothing (False).
    Every ``eval_every`` chunks (and after each DAgger round) each seed's policy plays the same held-out
    episodes (``eval_mode``: greedy, or sampled with greedy beside it); the runner state holding each seed's best
    policy so far (the highest success rate, ties broken by the shorter mean interception time) is written to
    ``best.ckpt``.
    """
    out = Path(out)
    trainer, start = trainer_and_start(config, out, resume, warn)
    config = trainer.config
    best = BestTracker(out / BEST, config.run.num_seeds, config.evaluation.episodes)
    if start.resumed:
        best.restore(start.runner, warn)
    out.mkdir(parents=True, exist_ok=True)
    run = _Run(trainer, out, start, best, progress_style(progress), max_chunks, time_limit_s)
    with Interrupt(boundary="the current DAgger round" if run.warm_start_due else "the current PPO chunk") as stop:
        stop.last_checkpoint = start.path
        result = run.go(stop)
    return {"rows": run.metrics_csv.rows, "checkpoint": run.last_ckpt, "runner": run.runner, "trainer": trainer,
            "best": best.saved, "best_eval_success": best.score.tolist(), "result": result}


class _Run:
    """One call of :func:`train`: the warm start if due, then the PPO chunks, with their outputs."""

    def __init__(self, trainer, out: Path, start: RunStart, best: BestTracker, style: str, max_chunks, time_limit_s):
        config = trainer.config
        self.trainer, self.out, self.start, self.best, self.config = trainer, out, start, best, config
        self.started, self.time_limit_s = time.perf_counter(), time_limit_s
        self.end_chunk = config.num_chunks if max_chunks is None else min(config.num_chunks, start.chunk + max_chunks)
        self.metrics_csv = MetricsCsv(out / METRICS, start.rows)
        self.episodes_csv = MetricsCsv(out / EPISODES, start.episodes, EPISODE_FIELDS)
        self.progress = RunProgress(style)
        self.runner, self.elapsed, self.last_ckpt = start.runner, start.elapsed, start.path
        self.warm_start_due = bool(config.clone_env_steps) and not start.resumed
        self.eval_key = trainer.eval_key()

    def go(self, stop: Interrupt) -> RunResult:
        config = self.config
        if self.start.chunk >= config.num_chunks:
            return RunResult("already finished", "PPO", self.start.chunk, _counts(config, self.start.chunk - 1)[1])
        self.progress.plan(plan_line(config, self.start.chunk, self.warm_start_due))
        tb = TensorBoard(self.out, self.start.rows)
        try:
            if self.warm_start_due:
                done = _warm_start(self, tb, stop)
                if done < config.warm_start.rounds:
                    return RunResult("interrupted", "warm start", 0, done * config.clone_envs * config.warm_start.rollout)
                header = _header(self.trainer, 0, 0, config.clone_env_steps, self.elapsed)
                self.last_ckpt = stop.last_checkpoint = checkpoint.save(
                    self.out / checkpoint.checkpoint_name(0), self.runner, header)
                checkpoint.save(self.out / CLONE, self.runner, header)  # the warm start alone, kept for comparison
            return self._ppo(tb, stop)
        finally:
            self.progress.stop()
            tb.close()

    def _ppo(self, tb: TensorBoard, stop: Interrupt) -> RunResult:
        config, done = self.config, self.start.chunk
        self.progress.start_ppo(config.num_chunks, done)
        for chunk in range(self.start.chunk, self.end_chunk):
            self.runner, self.elapsed, new_rows, rate, episodes = _train_chunk(
                self.trainer, self.runner, chunk, self.elapsed, self.eval_key, self.best)
            self.metrics_csv.add(new_rows)
            self.episodes_csv.add(episodes)
            tb.log(new_rows)
            halt = _out_of_time(self.started, self.time_limit_s) or stop.requested
            updates, env_steps = _counts(config, chunk)
            if _checkpoint_due(config, chunk, last=chunk + 1 == self.end_chunk or halt):
                header = _header(self.trainer, chunk + 1, updates, env_steps, self.elapsed)
                self.last_ckpt = stop.last_checkpoint = checkpoint.save(
                    self.out / checkpoint.checkpoint_name(updates), self.runner, header)
                checkpoint.prune(self.out)
            self.progress.ppo_chunk(chunk, env_steps, rate, new_rows)
            done = chunk + 1
            if halt:
                return RunResult("interrupted" if stop.requested else "stopped", "PPO", done, env_steps)
        status = "finished" if done >= config.num_chunks else "stopped"
        return RunResult(status, "PPO", done, _counts(config, done - 1)[1])



def _train_chunk(trainer: Trainer, runner, chunk: int, elapsed: float, eval_key, best: BestTracker):
    """One jitted chunk (of the warm-up or of PPO), then the held-out evaluation if due.

    Returns ``(runner, elapsed, rows, rate, episodes)``: the wall-clock so far (evaluation included), one metrics
    row per seed, the env-steps per second of the chunk itself and one :data:`EPISODES` row per seed.
    """
    config = trainer.config
    t0 = time.perf_counter()
    run_chunk = trainer.warmup_chunk if chunk < config.warmup else trainer.chunk
    runner, metrics = run_chunk(runner)
    jax.block_until_ready(runner)
    dt = time.perf_counter() - t0
    elapsed += dt
    updates, env_steps = _counts(config, chunk)
    rate = config.run.updates_per_chunk * config.steps_per_update * config.run.num_seeds / dt
    rows = [summarize(_seed(metrics, i), config.run.seed + i, chunk, updates, env_steps, elapsed, rate)
            for i in range(config.run.num_seeds)]
    if chunk < config.warmup:
        for row in rows:
            row["phase"] = "warmup"
    if config.evaluation.every and (chunk + 1) % config.evaluation.every == 0:
        t_eval = time.perf_counter()
        evaluation = held_out(trainer, runner, eval_key, rows)
        elapsed += time.perf_counter() - t_eval  # wall-clock counts the held-out evaluations too
        for row in rows:
            row["wall_s"] = round(elapsed, 3)
        best.update(runner, evaluation, chunk + 1, _header(trainer, chunk + 1, updates, env_steps, elapsed))
    if config.curriculum.start is not None:
        t_check = time.perf_counter()
        runner = _advance_curriculum(trainer, runner, chunk, rows)
        elapsed += time.perf_counter() - t_check
        for row in rows:
            row["wall_s"] = round(elapsed, 3)
    episodes = episode_rows(metrics.outcomes, [config.run.seed + i for i in range(config.run.num_seeds)], chunk, env_steps)
    return runner, elapsed, rows, rate, episodes


def held_out(trainer: Trainer, runner, eval_key, rows: list[dict]):
    """The held-out evaluation of every seed: ``(success [S], time [S])`` in ``eval_mode``, which chooses best.ckpt.
    Each row gets it as ``eval_success``, and each mode's success as ``eval_greedy`` / ``eval_sampled`` (with
    'sampled' the greedy policy plays the same episodes beside it, unless ``evaluation.greedy`` is false)."""
    evaluation = trainer.config.evaluation
    modes = ("sampled", "greedy") if evaluation.mode == "sampled" and evaluation.greedy else (evaluation.mode,)
    results = {mode: tuple(map(np.asarray, trainer.evaluate(runner, eval_key, mode=mode))) for mode in modes}
    for i, row in enumerate(rows):
        row["eval_success"] = float(results[modes[0]][0][i])
        row.update({f"eval_{mode}": float(result[0][i]) for mode, result in results.items()})
        row["eval_cells"] = eval_cells_text(trainer, results[modes[0]][2][i])
    return results[modes[0]]


def eval_cells_text(trainer: Trainer, cells) -> str:
    """A held-out evaluation's cells ``[eval sets, a_max]`` as :data:`METRICS` holds them (``eval_cells``, in
    ``evaluation.mode``; :func:`packhunt.io.cells_text`)."""
    accels = trainer.config.eval_enemy_max_accel_values
    return cells_text({(name, a): v for name, row in zip(trainer.eval_names, np.asarray(cells)) for a, v in zip(accels, row)})


def _advance_curriculum(trainer: Trainer, runner, chunk: int, rows: list[dict]):
    """The curriculum's check after a chunk (decision T17): each seed whose sampled policy succeeds in at least
    ``curriculum_threshold`` of fresh episodes at its level moves up by ``curriculum_step`` (to ``enemy_max_accel`` at
    most); with ``curriculum.scenario`` 'both' its policy must pass in the swarm as well. Each row gets the level its
    chunk trained at and the checks' success rates."""
    config = trainer.config
    key = jax.random.fold_in(trainer.curriculum_key(), chunk)
    success = np.asarray(trainer.curriculum_check(runner, key))
    level = np.asarray(runner.level, np.float64)
    passed = success >= config.curriculum.threshold
    swarm = np.full_like(success, np.nan)
    if config.curriculum.scenario == "both":
        swarm = np.asarray(trainer.curriculum_swarm_check(runner, key))
        passed &= swarm >= (config.curriculum.swarm_threshold or config.curriculum.threshold)
    raised = np.round(np.where(passed, np.minimum(level + config.curriculum.step, config.enemy_max_accel), level), 6)
    for row, trained_at, score, swarm_score in zip(rows, level, success, swarm):
        row.update(curriculum_level=round(float(trained_at), 6), curriculum_success=float(score),
                   curriculum_swarm_success=float(swarm_score))
    return runner._replace(level=jnp.asarray(raised, jnp.float32))


def _warm_start(run: _Run, tb: TensorBoard, stop: Interrupt) -> int:
    """DAgger of the teacher into every seed's actor (:mod:`packhunt.train.clone`); returns the rounds done (all of
    them, or fewer after a Ctrl-C: a warm start is not resumable, it restarts). ``run.runner`` and ``run.elapsed``
    go on from it.

    After each round each seed's greedy actor plays the held-out episodes (if ``eval_every``): its
    score goes into the round's metrics row and may become the seed's best policy.
    """
    trainer, config = run.trainer, run.config
    cloner = Cloner(trainer)
    state = cloner.init(run.runner)
    run.progress.start_warm(config.warm_start.rounds)
    steps_per_round = config.clone_envs * config.warm_start.rollout
    for round_ in range(config.warm_start.rounds):
        t0 = time.perf_counter()
        state, metrics = cloner.round(state)
        jax.block_until_ready(state)
        dt = time.perf_counter() - t0
        run.runner = run.runner._replace(params=dict(run.runner.params, actor=state.actor))
        evaluation = (tuple(map(np.asarray, trainer.evaluate(run.runner, run.eval_key, mode=config.evaluation.mode)))
                      if config.evaluation.every else None)
        scores = evaluation[0] if evaluation else np.full(config.run.num_seeds, np.nan)
        run.elapsed += time.perf_counter() - t0  # wall-clock counts the held-out evaluations too
        env_steps = (round_ + 1) * steps_per_round
        rate = steps_per_round * config.run.num_seeds / dt
        rows = [clone_row(_seed(metrics, i), config.run.seed + i, round_, config.warm_start.rounds, env_steps, run.elapsed,
                           rate, float(scores[i])) for i in range(config.run.num_seeds)]
        run.metrics_csv.add(rows)
        tb.log(rows)
        if config.evaluation.every:
            run.best.update(run.runner, evaluation, round_ - config.warm_start.rounds + 1,
                            _header(trainer, 0, 0, env_steps, run.elapsed))
        run.progress.warm_round(round_ + 1, config.warm_start.rounds, rate, scores, env_steps)
        if stop.requested and round_ + 1 < config.warm_start.rounds:
            return round_ + 1
    # PPO goes on in the cloned rollout's environments
    run.runner = run.runner._replace(env_state=state.env_state, obs=state.obs)
    return config.warm_start.rounds
