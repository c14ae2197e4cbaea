"""What the ablation scripts share: train a run (or take one already trained with the same config), then evaluate
each seed's best policy greedily."""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from packhunt.app import trained
from packhunt.io import read_csv_rows
from packhunt.train import checkpoint
from packhunt.train.config import flat_table, from_dict
from packhunt.train.runner import METRICS, train


def first_at(rows: list[dict], seed: int, target: float):
    """Wall time [s] of the first held-out evaluation of ``seed`` at or above ``target``, else None."""
    for r in rows:
        if int(r["seed"]) == seed and float(r["eval_success"]) >= target:
            return float(r["wall_s"])
    return None


def train_and_evaluate(config, run: Path, env, params, episodes: int, target: float, reuse: Path | None = None) -> dict:
    """Train ``config`` afresh into ``run`` (or, with ``reuse``, take that finished run of the same config); each
    seed's ``best.ckpt`` policy plays ``episodes`` episodes of ``env`` at its enemy a_max (``packhunt eval``'s seed 0),
    in the env of its obs_stack and decision period. Returns the training time, the PPO env-steps/s, the held-out
    scores, one result cell per seed (greedy, :meth:`TrainedPolicy.cells`, its training seed ``train_seed``) with
    ``first_at_s`` (the wall time to ``target`` on the held-out episodes), and one cell per seed of the sampled
    policy on the same episodes (``sampled_cells``)."""
    if reuse is None:
        shutil.rmtree(run, ignore_errors=True)
        t0 = time.perf_counter()
        out = train(config, run, progress=sys.stdout.isatty())
        train_s, rows, best = time.perf_counter() - t0, out["rows"], out["best_eval_success"]
    else:
        run, rows, best = reuse, *finished_run(reuse, config)
        train_s = float(rows[-1]["wall_s"])
    cells, sampled = [], []
    for learned in trained.load_seeds(run):
        for mode, out in (("greedy", cells), ("sampled", sampled)):
            out += learned.cells(env, params, mode, 0, episodes, [float(params.enemy_max_accel)], policy=str(run))
        cells[-1]["first_at_s"] = first_at(rows, learned.train_seed, target)
    ppo = [float(r["env_steps_per_s"]) for r in rows if r["phase"] == "ppo"]
    return dict(train_s=round(train_s, 1), env_steps_per_s=sum(ppo) / max(len(ppo), 1),
                best_held_out=best, cells=cells, sampled_cells=sampled, reused=None if reuse is None else str(reuse))


def finished_run(run: Path, config) -> tuple[list[dict], list[float]]:
    """``(metrics rows, best held-out score per seed)`` of a run folder trained to the end with exactly ``config``;
    SystemExit naming the difference otherwise, so that a reused run cannot stand in for another recipe."""
    meta, _ = checkpoint.read_header(checkpoint.resolve(run / "best.ckpt"))
    stored = from_dict(meta["config"])
    if stored != config:
        wanted = flat_table(config)
        diff = {k: (v, wanted.get(k)) for k, v in flat_table(stored).items() if wanted.get(k) != v}
        sys.exit(f"{run}: trained with another config than the ablation's: {diff} (stored, wanted)")
    rows = read_csv_rows(run / METRICS)
    if not rows or int(rows[-1]["env_steps"]) < config.num_updates * config.steps_per_update:
        sys.exit(f"{run}: not trained to the end ({rows[-1]['env_steps'] if rows else 0} env-steps)")
    return rows, meta.get("best_eval_success", [0.0])
