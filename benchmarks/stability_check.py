"""The update's stability (issues 14, 22): plain PPO, no pull toward any teacher, started from a policy that already
succeeds, must keep it: the sampled policy's success on ``--episodes`` fresh group episodes at a fixed enemy a_max
``--enemy-accel`` >= ``--target`` after every chunk of ``--total-steps`` decisions.

    .venv/bin/python benchmarks/stability_check.py [--checkpoint checkpoints/bio-scratch] [--total-steps 5000000]
                                                   [--param NAME=VALUE ...] [--json OUT]      # make stability-check

The start is seed ``--seed-index`` of ``--checkpoint`` (its actor, and its critic when the reward is the one it was
trained on with the same decision period; otherwise a fresh critic trained alone for ``--critic-chunks`` chunks
first). The run is that checkpoint's config with ``teacher=none`` (so ``pull_coef`` has nothing to pull toward: no
imitation term at all), one seed, the enemy's a_max fixed at ``--enemy-accel`` (no curriculum, no spread), and the
settings under test as ``--param`` (by default :data:`STABLE`, the update of the ``scratch`` preset). After each
chunk the sampled and the greedy actor play the same ``--episodes`` fresh group episodes (new ones each chunk).
Exit status 1 if any sampled score is below the target.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from packhunt.assignments import parse_assignments
from packhunt.io import atomic_write_text
from packhunt.train import checkpoint
from packhunt.train.config import PRESETS, current_name, from_dict, training_overrides
from packhunt.train.mappo import Trainer

# The update of the from-scratch recipe (the scratch preset, decision T18); ``--param`` replaces any of them.
STABLE = {k: PRESETS["scratch"][k] for k in ("ppo.num_epochs", "ppo.num_minibatches", "ppo.clip_value", "ppo.anneal_lr",
                                              "actor.decision_period")}


def replaced(config, values: dict):
    """``config`` with ``values`` (dotted names: ``group.name``, or a top-level field) replaced, checked again."""
    groups: dict[str, dict] = {}
    top = {}
    for name, value in values.items():
        group, _, field = name.rpartition(".")
        (groups.setdefault(group, {}) if group else top)[field] = value
    new = {g: dataclasses.replace(getattr(config, g), **v) for g, v in groups.items()}
    return dataclasses.replace(config, **top, **new).validate()


def start_from(trainer: Trainer, path, seed_index: int, keep_critic: bool):
    """A fresh one-seed runner with the actor (and, with ``keep_critic``, the critic) of ``path``'s seed."""
    _, payload = checkpoint.read_header(checkpoint.resolve(path))
    raw = serialization.msgpack_restore(payload)["params"]
    runner = trainer.init(trainer.seed_keys())
    params = dict(runner.params)
    for part in ("actor",) + (("critic",) if keep_critic else ()):
        params[part] = jax.tree_util.tree_map(lambda x: jnp.asarray(x[seed_index:seed_index + 1]), raw[part])
    return runner._replace(params=params, opt_state=jax.vmap(trainer.optimizer.init)(params))  # one per seed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/bio-scratch")
    ap.add_argument("--seed-index", type=int, default=0)
    ap.add_argument("--total-steps", type=int, default=5_000_000)
    ap.add_argument("--critic-chunks", type=int, default=2)
    ap.add_argument("--target", type=float, default=0.95)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--enemy-accel", type=float, default=0.45)
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    meta, _ = checkpoint.read_header(checkpoint.resolve(args.checkpoint))
    start_config = from_dict(meta["config"])
    settings = dict(STABLE, **{current_name(k): v for k, v in training_overrides(parse_assignments(args.param)).items()})
    fixed = {"enemy_max_accel": args.enemy_accel, "enemy_max_accel_spread": None, "curriculum.start": None,
             "curriculum.spread_from": None, "curriculum.potential_from": None, "evaluation.scenario": "group",
             "evaluation.enemy_max_accels": (args.enemy_accel,), "evaluation.episodes": args.episodes,
             "warm_start.teacher": "none", "warm_start.pull_coef": 0.0, "warm_start.warmup_chunks": 0,
             "run.num_seeds": 1, "run.seed": start_config.run.seed + args.seed_index, "run.total_steps": args.total_steps}
    config = replaced(start_config, dict(fixed, **settings))
    trainer = Trainer(config)
    # a critic of another reward or decision period values other returns: it is trained afresh first
    keep_critic = (config.reward, config.actor.decision_period) == (start_config.reward,
                                                                     start_config.actor.decision_period)
    runner = start_from(trainer, args.checkpoint, args.seed_index, keep_critic)
    eval_key, rows, t0 = trainer.eval_key(), [], time.perf_counter()
    chunks = ([("critic", trainer.warmup_chunk)] * (0 if keep_critic else args.critic_chunks)
              + [("ppo", trainer.chunk)] * config.num_chunks)

    def score(runner, i):  # fresh episodes after each chunk: (sampled, greedy) success on the same ones
        key = jax.random.fold_in(eval_key, i + 1)
        return tuple(float(np.asarray(trainer.evaluate(runner, key, mode=m)[0])[0]) for m in ("sampled", "greedy"))

    sampled0, greedy0 = score(runner, -1)
    print(json.dumps({"chunk": -1, "phase": "start", "sampled": sampled0, "greedy": greedy0}), flush=True)
    for i, (phase, run) in enumerate(chunks):
        runner, metrics = run(runner)
        sampled, greedy = score(runner, i)
        ended = max(int(np.sum(metrics.episodes)), 1)
        row = {"chunk": i, "phase": phase, "env_steps": (i + 1) * config.run.updates_per_chunk * config.steps_per_update,
               "greedy": greedy, "sampled": sampled, "train_success": int(np.sum(metrics.successes)) / ended,
               "entropy": float(np.mean(metrics.loss.entropy)), "approx_kl": float(np.mean(metrics.loss.approx_kl)),
               "wall_s": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    ppo = [r for r in rows if r["phase"] == "ppo"]
    report = {"checkpoint": args.checkpoint, "seed_index": args.seed_index, "settings": settings,
              "enemy_max_accel": args.enemy_accel, "episodes": args.episodes,
              "start_sampled": sampled0, "start_greedy": greedy0,
              "min_sampled": min(r["sampled"] for r in ppo), "final_sampled": ppo[-1]["sampled"],
              "min_greedy": min(r["greedy"] for r in ppo), "final_greedy": ppo[-1]["greedy"], "target": args.target,
              "env_steps": rows[-1]["env_steps"], "passed": min(r["sampled"] for r in ppo) >= args.target, "rows": rows}
    print(json.dumps({k: v for k, v in report.items() if k != "rows"}))
    if args.json:
        atomic_write_text(args.json, json.dumps(report, indent=1))
    return 0 if report["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
