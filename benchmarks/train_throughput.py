"""Training throughput: env-steps/s of MAPPO (rollout + update) for the presets, 1 vs 4 seeds vmapped, with the
share of time spent in the rollout and in the update, the compile time, and the time of one DAgger round.

    .venv/bin/python benchmarks/train_throughput.py [--presets fast,paper,scratch] [--seeds 1,4] [--clone]

Each configuration's PPO chunk is compiled ahead of time (``jit(...).lower(...).compile()``, reported as
"compile s"), then runs ``--chunks`` chunks; the rollout share is measured by a program that runs the same rollouts
without the PPO update. ``--clone`` also times one DAgger round of the warm start (its compile apart), which a
preset with a teacher runs ``clone_rounds`` times before PPO. An env-step is one decision of ``decision_period``
steps of dt.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import jax

from packhunt.io import atomic_write_text
from packhunt.train.clone import Cloner
from packhunt.train.config import make_config
from packhunt.train.mappo import Trainer


def measure(preset: str, num_seeds: int, chunks: int, clone: bool = False, **overrides) -> dict:
    trainer = Trainer(make_config(preset, num_seeds=num_seeds, **overrides))
    cfg = trainer.config
    runner = trainer.init(trainer.seed_keys())
    t0 = time.perf_counter()
    chunk = trainer.chunk.lower(runner).compile()
    compile_s = time.perf_counter() - t0
    print(f"  {preset} seeds {num_seeds}: the PPO chunk compiled in {compile_s:.1f} s", flush=True)
    runner, _ = chunk(runner)
    jax.block_until_ready(runner)
    jax.block_until_ready(trainer.rollouts(runner))  # compile the rollout-only program
    t0 = time.perf_counter()
    for _ in range(chunks):
        runner, _ = chunk(runner)
    jax.block_until_ready(runner)
    train_s = (time.perf_counter() - t0) / chunks
    t0 = time.perf_counter()
    for _ in range(chunks):
        jax.block_until_ready(trainer.rollouts(runner))
    rollout_s = (time.perf_counter() - t0) / chunks
    steps = cfg.updates_per_chunk * cfg.steps_per_update * num_seeds
    row = dict(
        preset=preset, seeds=num_seeds, num_envs=cfg.num_envs, rollout_len=cfg.rollout_len, hidden=cfg.hidden,
        epochs=cfg.num_epochs, minibatches=cfg.num_minibatches, decision_period=cfg.decision_period,
        env_steps_per_s=steps / train_s, rollout_share=min(1.0, rollout_s / train_s), compile_s=compile_s,
        traces=trainer.trace_count,
    )
    return dict(row, **(clone_round_time(trainer, runner) if clone and cfg.teacher != "none" else {}))


def clone_round_time(trainer: Trainer, runner) -> dict:
    """One DAgger round of ``trainer``'s config: its compile time and its run time [s]."""
    cloner = Cloner(trainer)
    state = cloner.init(runner)
    t0 = time.perf_counter()
    one_round = cloner.round.lower(state).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(one_round(state))
    return dict(clone_round_compile_s=compile_s, clone_round_s=time.perf_counter() - t0,
                clone_rounds=trainer.config.clone_rounds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=3, help="timed chunks per configuration")
    ap.add_argument("--presets", default="fast,paper")
    ap.add_argument("--seeds", default="1,4")
    ap.add_argument("--clone", action="store_true", help="also time one DAgger round of presets with a teacher")
    ap.add_argument("--json", default=None, help="also write the results here")
    args = ap.parse_args()
    print(f"jax {jax.__version__} | {jax.default_backend()} | CPUs {len(os.sched_getaffinity(0))}", flush=True)
    rows = []
    for preset in args.presets.split(","):
        for seeds in (int(s) for s in args.seeds.split(",")):
            row = measure(preset, seeds, args.chunks, args.clone)
            rows.append(row)
            clone = (f", DAgger round {row['clone_round_s']:.1f} s (compile {row['clone_round_compile_s']:.1f} s) "
                     f"x {row['clone_rounds']}" if "clone_round_s" in row else "")
            print(f"  {preset:5s} seeds {seeds}: {row['env_steps_per_s']:,.0f} env-steps/s "
                  f"(rollout {row['rollout_share']:.0%}, compile {row['compile_s']:.1f} s, traces {row['traces']}{clone})",
                  flush=True)
    print("\n| preset | seeds | envs x steps | hidden | epochs x minibatches | env-steps/s | rollout | update | compile s |")
    print("|---|---:|---|---:|---|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['preset']} | {r['seeds']} | {r['num_envs']} x {r['rollout_len']} | {r['hidden']} | "
              f"{r['epochs']} x {r['minibatches']} | {r['env_steps_per_s']:,.0f} | {r['rollout_share']:.0%} | "
              f"{1 - r['rollout_share']:.0%} | {r['compile_s']:.1f} |")
    if args.json:
        atomic_write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
