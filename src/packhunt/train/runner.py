"""The thin Python loop around the jitted chunks: progress bar, metrics, TensorBoard, checkpoints, resume."""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path
from typing import Callable

import jax
import numpy as np

from packhunt.io import atomic_write_text
from packhunt.params import ConfigError
from packhunt.reward import TERMS
from packhunt.train import checkpoint
from packhunt.train.config import TrainConfig
from packhunt.train.mappo import Metrics, Trainer

METRIC_FIELDS = (
    ["seed", "phase", "chunk", "updates", "env_steps", "wall_s", "env_steps_per_s", "episodes", "success_rate", "exposed_rate",
     "timeout_rate", "mean_return", "mean_length"]
    + [f"score_{t}" for t in TERMS]
    + ["loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "imitation_loss", "teacher_agreement",
       "eval_success"]
)
BEST = checkpoint.BEST
CLONE = "clone.ckpt"


def summarize(metrics: Metrics, seed: int, chunk: int, updates: int, env_steps: int, wall_s: float, rate: float) -> dict:
    """One metrics row of one seed for a chunk (``metrics`` leaves ``[updates_per_chunk]``)."""
    episodes = int(np.sum(metrics.episodes))
    per = max(episodes, 1)
    row = dict(
        seed=seed, phase="ppo", chunk=chunk, updates=updates, env_steps=env_steps, wall_s=round(wall_s, 3),
        env_steps_per_s=round(rate, 1), episodes=episodes,
        success_rate=int(np.sum(metrics.successes)) / per if episodes else float("nan"),
        exposed_rate=int(np.sum(metrics.exposed)) / per if episodes else float("nan"),
        timeout_rate=int(np.sum(metrics.timeouts)) / per if episodes else float("nan"),
        mean_return=float(np.sum(metrics.return_sum)) / per if episodes else float("nan"),
        mean_length=float(np.sum(metrics.length_sum)) / per if episodes else float("nan"),
    )
    row.update({f"score_{t}": float(np.mean(metrics.terms[t])) for t in TERMS})
    loss = metrics.loss
    row.update(loss=float(np.mean(loss.total)), policy_loss=float(np.mean(loss.policy)), value_loss=float(np.mean(loss.value)),
               entropy=float(np.mean(loss.entropy)), approx_kl=float(np.mean(loss.approx_kl)),
               clip_frac=float(np.mean(loss.clip_frac)), imitation_loss=float(np.mean(loss.imitation)),
               teacher_agreement=float(np.mean(loss.agreement)), eval_success=float("nan"))
    return row


def _write_csv(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=METRIC_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def _read_csv(path: Path, up_to_chunk: int) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [r for r in csv.DictReader(f) if int(r["chunk"]) < up_to_chunk]


def _clone_row(metrics, seed: int, round_: int, rounds: int, env_steps: int, wall_s: float, rate: float,
               score: float) -> dict:
    """A metrics row of one DAgger round (``chunk`` counts up to -1 before PPO's chunk 0)."""
    row = {name: float("nan") for name in METRIC_FIELDS}
    row.update(seed=seed, phase="clone", chunk=round_ - rounds, updates=0, env_steps=env_steps, wall_s=round(wall_s, 3),
               env_steps_per_s=round(rate, 1), episodes=0, imitation_loss=float(metrics.loss),
               teacher_agreement=float(metrics.accuracy), eval_success=score)
    return row


class _TensorBoard:
    def __init__(self, folder: Path):
        try:
            from tensorboardX import SummaryWriter
        except ImportError:  # optional: metrics.csv has everything
            self.writer = None
            return
        self.writer = SummaryWriter(str(folder / "tb"))

    def log(self, row: dict) -> None:
        if self.writer is None:
            return
        for name, value in row.items():
            if name not in ("seed", "phase", "chunk", "updates", "env_steps") and value == value:
                self.writer.add_scalar(f"seed{row['seed']}/{name}", float(value), int(row["env_steps"]))
        self.writer.flush()

    def close(self):
        if self.writer is not None:
            self.writer.close()


def train(
    config: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    warn: Callable[[str], None] = print,
    max_chunks: int | None = None,
    time_limit_s: float | None = None,
) -> dict:
    """Train ``config`` into the run folder ``out``; returns the metrics rows, the final checkpoint, the runner.

    ``max_chunks`` / ``time_limit_s`` stop early (after a whole chunk), with a checkpoint at the stop.
    Every ``eval_every`` chunks (and after each DAgger round) each seed's greedy policy plays the same
    held-out episodes; the runner state holding each seed's best policy so far (the highest success
    rate, ties broken by the shorter mean interception time) is written to ``best.ckpt``.
    """
    started = time.perf_counter()
    out = Path(out)
    trainer = Trainer(config)
    existing = checkpoint.list_checkpoints(out)
    if existing and not resume:
        raise ConfigError(f"--out {out} already holds checkpoints; pass --resume to continue it, or pick a new folder")
    runner = trainer.init(trainer.seed_keys())
    start_chunk, elapsed = 0, 0.0
    if resume and existing:
        path = checkpoint.latest_valid(out, warn)
        runner, meta = checkpoint.restore(path, runner)
        # Fields added to TrainConfig after the checkpoint was written count as their defaults.
        saved = dict(checkpoint.config_dict(TrainConfig()), **meta.get("config", {}))
        if saved != checkpoint.config_dict(config):
            raise ConfigError(f"checkpoint {path}: was made with another configuration; resume with the same options")
        start_chunk, elapsed = int(meta["chunk"]), float(meta.get("wall_s", 0.0))
    for stale in out.glob(".ckpt-*"):  # temporary files of a run killed while writing
        stale.unlink(missing_ok=True)
    rows = _read_csv(out / "metrics.csv", start_chunk) if existing and resume else []
    best_runner, best_score, best_chunk = None, np.full(config.num_seeds, -1.0), [None] * config.num_seeds
    best_time = np.full(config.num_seeds, np.inf)
    if resume and (out / BEST).exists():
        try:
            best_runner, best_meta = checkpoint.restore(out / BEST, runner)
            best_score = np.asarray(best_meta["best_eval_success"], float)
            best_time = np.asarray(best_meta["best_eval_time_s"], float)
            best_chunk = list(best_meta["best_chunk"])
        except (checkpoint.CheckpointError, KeyError):
            warn(f"{out / BEST}: unreadable; the best policy is tracked afresh")
    eval_key = trainer.eval_key()
    tb = _TensorBoard(out)
    out.mkdir(parents=True, exist_ok=True)
    last_ckpt = None
    end_chunk = config.num_chunks if max_chunks is None else min(config.num_chunks, start_chunk + max_chunks)

    bar = None
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        bar = Progress(TextColumn("[bold]train"), BarColumn(), TextColumn("{task.completed}/{task.total} updates"),
                       TextColumn("{task.fields[rate]}"), TextColumn("{task.fields[success]}"), TimeElapsedColumn(),
                       TextColumn("ETA"), TimeRemainingColumn())
        task = bar.add_task("train", total=config.num_chunks * config.updates_per_chunk,
                            completed=start_chunk * config.updates_per_chunk, rate="", success="")
        bar.start()

    def save_best(runner, evaluation, chunk, header):
        nonlocal best_runner, best_score, best_time, best_chunk
        scores, times = evaluation
        better = (scores > best_score) | ((scores == best_score) & (times < best_time))
        if np.any(better):
            best_runner = _merge_seeds(best_runner, runner, better)
            best_score = np.where(better, scores, best_score)
            best_time = np.where(better, times, best_time)
            best_chunk = [chunk if b else c for b, c in zip(better, best_chunk)]
            checkpoint.save(out / BEST, best_runner, dict(
                header, best_eval_success=best_score.tolist(), best_eval_time_s=best_time.tolist(),
                best_chunk=best_chunk, eval_episodes=config.eval_episodes))

    try:
        if config.clone_env_steps and not (resume and existing):
            runner, elapsed = _warm_start(trainer, runner, config, out, rows, eval_key, save_best, bar)
            header = dict(config=checkpoint.config_dict(config), chunk=0, updates=0, env_steps=config.clone_env_steps,
                          wall_s=elapsed)
            last_ckpt = checkpoint.save(out / checkpoint.checkpoint_name(0), runner, header)
            checkpoint.save(out / CLONE, runner, header)  # the warm start alone, kept for comparison (never pruned)
        for chunk in range(start_chunk, end_chunk):
            t0 = time.perf_counter()
            run_chunk = trainer.warmup_chunk if chunk < config.warmup else trainer.chunk
            runner, metrics = run_chunk(runner)
            jax.block_until_ready(runner)
            dt = time.perf_counter() - t0
            elapsed += dt
            updates = (chunk + 1) * config.updates_per_chunk
            env_steps = config.clone_env_steps + updates * config.steps_per_update
            rate = config.updates_per_chunk * config.steps_per_update * config.num_seeds / dt
            new_rows = [
                summarize(jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), metrics), config.seed + i, chunk,
                          updates, env_steps, elapsed, rate)
                for i in range(config.num_seeds)
            ]
            if chunk < config.warmup:
                for row in new_rows:
                    row["phase"] = "warmup"
            if config.eval_every and (chunk + 1) % config.eval_every == 0:
                t_eval = time.perf_counter()
                evaluation = tuple(map(np.asarray, trainer.evaluate(runner, eval_key)))
                elapsed += time.perf_counter() - t_eval  # wall-clock counts the held-out evaluations too
                for row, score in zip(new_rows, evaluation[0]):
                    row["eval_success"] = float(score)
                    row["wall_s"] = round(elapsed, 3)
                save_best(runner, evaluation, chunk + 1, dict(config=checkpoint.config_dict(config), chunk=chunk + 1,
                                                          updates=updates, env_steps=env_steps, wall_s=elapsed))
            rows += new_rows
            _write_csv(out / "metrics.csv", rows)
            for row in new_rows:
                tb.log(row)
            out_of_time = time_limit_s is not None and time.perf_counter() - started >= time_limit_s
            last = chunk + 1 == end_chunk or out_of_time
            if (chunk + 1) % config.checkpoint_every == 0 or last:
                header = dict(config=checkpoint.config_dict(config), chunk=chunk + 1, updates=updates,
                              env_steps=env_steps, wall_s=elapsed)
                last_ckpt = checkpoint.save(out / checkpoint.checkpoint_name(updates), runner, header)
                checkpoint.prune(out)
            if bar is not None:
                rates = [r["success_rate"] for r in new_rows if r["episodes"]]
                bar.update(task, completed=updates, rate=f"{rate:,.0f} env-steps/s",
                           success=f"success {np.mean(rates):.0%}" if rates else "success -")
            if out_of_time:
                break
    finally:
        if bar is not None:
            bar.stop()
        tb.close()
    return {"rows": rows, "checkpoint": last_ckpt, "runner": runner, "trainer": trainer,
            "best": (out / BEST) if best_runner is not None else None, "best_eval_success": best_score.tolist()}


def _warm_start(trainer, runner, config, out, rows, eval_key, save_best, bar):
    """DAgger of the teacher into every seed's actor (:mod:`packhunt.train.clone`); returns the runner and the time."""
    from packhunt.train.clone import Cloner

    cloner = Cloner(trainer)
    state = cloner.init(runner)
    elapsed = 0.0
    task = bar.add_task("clone", total=config.clone_rounds, rate="", success="") if bar is not None else None
    steps_per_round = config.num_envs * config.clone_rollout
    for round_ in range(config.clone_rounds):
        t0 = time.perf_counter()
        state, metrics = cloner.round(state)
        jax.block_until_ready(state)
        dt = time.perf_counter() - t0
        elapsed += dt
        runner = runner._replace(params=dict(runner.params, actor=state.actor))
        evaluation = tuple(map(np.asarray, trainer.evaluate(runner, eval_key))) if config.eval_every else None
        scores = evaluation[0] if evaluation else np.full(config.num_seeds, np.nan)
        elapsed += time.perf_counter() - t0 - dt  # wall-clock counts the held-out evaluations too
        env_steps = (round_ + 1) * steps_per_round
        rows += [
            _clone_row(jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), metrics), config.seed + i, round_,
                       config.clone_rounds, env_steps, elapsed, steps_per_round * config.num_seeds / dt, float(scores[i]))
            for i in range(config.num_seeds)
        ]
        _write_csv(out / "metrics.csv", rows)
        if config.eval_every:
            save_best(runner, evaluation, round_ - config.clone_rounds + 1,
                      dict(config=checkpoint.config_dict(config), chunk=0, updates=0, env_steps=env_steps, wall_s=elapsed))
        if bar is not None:
            bar.update(task, completed=round_ + 1, rate=f"{steps_per_round * config.num_seeds / dt:,.0f} env-steps/s",
                       success=f"greedy {np.nanmean(scores):.0%}")
    # PPO goes on in the cloned rollout's environments
    runner = runner._replace(env_state=state.env_state, obs=state.obs)
    return runner, elapsed


def _merge_seeds(best, runner, take):
    """``runner``'s slice of each seed where ``take [num_seeds]`` is true, ``best``'s elsewhere (host arrays)."""
    if best is None:
        return jax.tree_util.tree_map(np.asarray, runner)

    def pick(b, r):
        r = np.asarray(r)
        return np.where(take.reshape((-1,) + (1,) * (r.ndim - 1)), r, b)

    return jax.tree_util.tree_map(pick, best, runner)
