"""Wall time of one DAgger round of a preset's warm start (its compile apart), one seed against S seeds in one
program:

    .venv/bin/python benchmarks/dagger_round.py [--preset flagship] [--seeds 1,4] [--param clone_steps=400]

A round is the rollout of every group (and, with ``clone_swarm_envs``, every swarm) for ``clone_rollout`` steps
with the teacher labelling each state, then ``clone_steps`` Adam steps of cross-entropy; ``clone_steps`` scales
the second part alone, so two runs with different ``clone_steps`` separate the two.
"""

from __future__ import annotations

import argparse
import time

import jax

from packhunt.assignments import parse_assignments
from packhunt.train.clone import Cloner
from packhunt.train.config import make_config, training_overrides
from packhunt.train.mappo import Trainer


def time_round(preset: str, seeds: int, **overrides) -> tuple[float, float, object]:
    """``(run s, compile s, config)`` of one DAgger round of ``preset`` with ``seeds`` seeds in one program."""
    trainer = Trainer(make_config(preset, num_seeds=seeds, **overrides))
    cloner = Cloner(trainer)
    state = cloner.init(trainer.init(trainer.seed_keys()))
    t0 = time.perf_counter()
    one_round = cloner.round.lower(state).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(one_round(state))
    return time.perf_counter() - t0, compile_s, trainer.config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="flagship")
    ap.add_argument("--seeds", default="1,4")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args()
    overrides = training_overrides(parse_assignments(args.param))
    for seeds in (int(s) for s in args.seeds.split(",")):
        run_s, compile_s, cfg = time_round(args.preset, seeds, **overrides)
        print(f"{args.preset} x{seeds} (warm_start.steps {cfg.warm_start.steps}, {cfg.clone_envs} envs x {cfg.warm_start.rollout} "
              f"steps): one DAgger round {run_s:.1f} s, compile {compile_s:.1f} s", flush=True)


if __name__ == "__main__":
    main()
