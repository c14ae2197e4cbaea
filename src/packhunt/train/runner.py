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
    ["seed", "chunk", "updates", "env_steps", "wall_s", "env_steps_per_s", "episodes", "success_rate", "exposed_rate",
     "timeout_rate", "mean_return", "mean_length"]
    + [f"score_{t}" for t in TERMS]
    + ["loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac"]
)


def summarize(metrics: Metrics, seed: int, chunk: int, updates: int, env_steps: int, wall_s: float, rate: float) -> dict:
    """One metrics row of one seed for a chunk (``metrics`` leaves ``[updates_per_chunk]``)."""
    episodes = int(np.sum(metrics.episodes))
    per = max(episodes, 1)
    row = dict(
        seed=seed, chunk=chunk, updates=updates, env_steps=env_steps, wall_s=round(wall_s, 3),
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
               clip_frac=float(np.mean(loss.clip_frac)))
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
            if name not in ("seed", "chunk", "updates", "env_steps") and value == value:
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
        if meta.get("config") != checkpoint.config_dict(config):
            raise ConfigError(f"checkpoint {path}: was made with another configuration; resume with the same options")
        start_chunk, elapsed = int(meta["chunk"]), float(meta.get("wall_s", 0.0))
    for stale in out.glob(".ckpt-*"):  # temporary files of a run killed while writing
        stale.unlink(missing_ok=True)
    rows = _read_csv(out / "metrics.csv", start_chunk)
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
    try:
        for chunk in range(start_chunk, end_chunk):
            t0 = time.perf_counter()
            runner, metrics = trainer.chunk(runner)
            jax.block_until_ready(runner)
            dt = time.perf_counter() - t0
            elapsed += dt
            updates = (chunk + 1) * config.updates_per_chunk
            env_steps = updates * config.steps_per_update
            rate = config.updates_per_chunk * config.steps_per_update * config.num_seeds / dt
            new_rows = [
                summarize(jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), metrics), config.seed + i, chunk,
                          updates, env_steps, elapsed, rate)
                for i in range(config.num_seeds)
            ]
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
    return {"rows": rows, "checkpoint": last_ckpt, "runner": runner, "trainer": trainer}
