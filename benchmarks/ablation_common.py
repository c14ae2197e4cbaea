"""What the ablation scripts share: train a multi-seed run, then evaluate each seed's best policy greedily."""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import jax

from packhunt.env import stack
from packhunt.policy import load_actor
from packhunt.evaluate import actor_policy, run_episodes, summarize_results
from packhunt.train.runner import train


def first_at(rows: list[dict], seed: int, target: float):
    """Wall time [s] of the first held-out evaluation of ``seed`` at or above ``target``, else None."""
    for r in rows:
        if int(r["seed"]) == seed and float(r["eval_success"]) >= target:
            return float(r["wall_s"])
    return None


def train_and_evaluate(config, run: Path, env, params, episodes: int, target: float) -> dict:
    """Train ``config`` afresh into ``run``; each seed's ``best.ckpt`` policy plays ``episodes`` episodes of
    ``env`` (``packhunt eval``'s seed 0). Returns the training time, the PPO env-steps/s, the held-out scores and
    one summary per seed with ``first_at_s`` (the wall time to ``target`` on the held-out episodes)."""
    shutil.rmtree(run, ignore_errors=True)
    env = stack(env, config.obs_stack)  # the env of the run's obs_stack (env itself for 1)
    t0 = time.perf_counter()
    out = train(config, run, progress=sys.stdout.isatty())
    train_s = time.perf_counter() - t0
    cells = []
    for i in range(config.num_seeds):
        logits_fn, actor_params, _ = load_actor(run, i)
        policy = actor_policy(logits_fn, actor_params, env, "greedy")
        res = jax.jit(lambda p, k, policy=policy: run_episodes(env, p, policy, k, episodes))(params, jax.random.PRNGKey(0))
        seed = config.seed + i
        cells.append(dict(seed=seed, **summarize_results(res.outcome, res.steps, env.config.dt),
                          first_at_s=first_at(out["rows"], seed, target)))
    ppo = [float(r["env_steps_per_s"]) for r in out["rows"] if r["phase"] == "ppo"]
    return dict(train_s=round(train_s, 1), env_steps_per_s=sum(ppo) / max(len(ppo), 1),
                best_held_out=out["best_eval_success"], cells=cells)
