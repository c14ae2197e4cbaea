"""What a run writes as it goes: one :data:`METRICS` row per seed and chunk (PPO, its warm-up and each DAgger round),
one :data:`EPISODES` row of every finished training episode's outcome per seed and chunk, each file rewritten
atomically (:class:`MetricsCsv`), and the same rows as TensorBoard scalars (:class:`TensorBoard`)."""

from __future__ import annotations

import csv
import io
import shutil
from pathlib import Path

import numpy as np

from packhunt.io import atomic_write_text
from packhunt.sim.outcome import OUTCOME_CODES, Outcome
from packhunt.sim.reward import TERMS
from packhunt.train.mappo import Metrics

METRIC_FIELDS = (
    ["seed", "phase", "chunk", "updates", "env_steps", "wall_s", "env_steps_per_s", "episodes", "success_rate", "exposed_rate",
     "timeout_rate", "mean_return", "mean_length"]
    + [f"score_{t}" for t in TERMS]
    + ["loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "imitation_loss", "teacher_agreement",
       "eval_success", "eval_greedy", "eval_sampled", "eval_cells", "curriculum_level", "curriculum_success", "curriculum_swarm_success",
       "swarm_episodes", "swarm_success_rate", "handovers"]
)
METRICS = "metrics.csv"
# Every finished training episode's outcome, in the order episodes ended (Figure 17 is success per 100 episodes):
# one row per seed and chunk, its outcomes a string of sim.outcome.OUTCOME_CODES (steps in order, envs in order within a step).
EPISODES = "episodes.csv"
EPISODE_FIELDS = ["seed", "chunk", "env_steps", "outcomes"]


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
               teacher_agreement=float(np.mean(loss.agreement)), eval_success=float("nan"), eval_greedy=float("nan"),
               eval_sampled=float("nan"), eval_cells="", curriculum_level=float("nan"), curriculum_success=float("nan"),
               curriculum_swarm_success=float("nan"))
    row.update(_swarm_columns(metrics))
    return row


def _swarm_columns(metrics: Metrics) -> dict:
    """The PPO swarms' episodes, success rate and handovers in a chunk (NaN without swarm_envs)."""
    if metrics.swarm_episodes is None:
        return dict(swarm_episodes=float("nan"), swarm_success_rate=float("nan"), handovers=float("nan"))
    episodes = int(np.sum(metrics.swarm_episodes))
    return dict(swarm_episodes=episodes, handovers=int(np.sum(metrics.handovers)),
                swarm_success_rate=int(np.sum(metrics.swarm_successes)) / episodes if episodes else float("nan"))



def clone_row(metrics, seed: int, round_: int, rounds: int, env_steps: int, wall_s: float, rate: float,
               score: float) -> dict:
    """A metrics row of one DAgger round (``chunk`` counts up to -1 before PPO's chunk 0)."""
    row = {name: float("nan") for name in METRIC_FIELDS}
    row["eval_cells"] = ""
    row.update(seed=seed, phase="clone", chunk=round_ - rounds, updates=0, env_steps=env_steps, wall_s=round(wall_s, 3),
               env_steps_per_s=round(rate, 1), episodes=0, imitation_loss=float(metrics.loss),
               teacher_agreement=float(metrics.accuracy), eval_success=score)
    return row



def episode_rows(outcomes, seeds: list[int], chunk: int, env_steps: int) -> list[dict]:
    """One :data:`EPISODES` row per seed from a chunk's ``outcomes`` ``[S, U, T, E]`` (updates, steps, envs)."""
    rows = []
    for seed, per_seed in zip(seeds, np.asarray(outcomes)):
        ended = per_seed.reshape(-1)
        ended = ended[ended != Outcome.RUNNING]
        rows.append({"seed": seed, "chunk": chunk, "env_steps": env_steps,
                     "outcomes": "".join(OUTCOME_CODES[int(o)] for o in ended)})
    return rows


class MetricsCsv:
    """The run's ``metrics.csv`` (or, with ``fields``, another per-chunk CSV): every row so far, rewritten atomically
    as rows come."""

    def __init__(self, path: Path, rows: list[dict], fields: list[str] = METRIC_FIELDS):
        self.path, self.rows, self.fields = path, rows, fields

    def add(self, rows: list[dict]) -> None:
        self.rows += rows
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.fields)
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_text(self.path, buf.getvalue())


class TensorBoard:
    """Every metrics row (warm start, warm-up and PPO) as TensorBoard scalars under ``folder/tb``, on one step axis
    (env-steps), if tensorboardX imports (open with ``tensorboard --logdir folder/tb``).

    A run starts its events afresh from the rows it goes on from (none, or a resume's rows before its checkpoint),
    so a resumed run's events hold each step once, in one file, never the chunks a killed run logged past it."""

    def __init__(self, folder: Path, rows: list[dict]):
        try:  # optional at run time, and slow to import: metrics.csv has everything
            from tensorboardX import SummaryWriter
        except ImportError:
            self.writer = None
            return
        shutil.rmtree(folder / "tb", ignore_errors=True)
        self.writer = SummaryWriter(str(folder / "tb"))
        self.log(rows)

    def log(self, rows: list[dict]) -> None:
        if self.writer is None:
            return
        for row in rows:
            for name, value in row.items():
                if name in ("seed", "phase", "chunk", "updates", "env_steps", "eval_cells") or value in ("", None):
                    continue
                value = float(value)
                if value == value:
                    self.writer.add_scalar(f"seed{row['seed']}/{name}", value, int(row["env_steps"]))
        self.writer.flush()

    def close(self):
        if self.writer is not None:
            self.writer.close()
