"""Decisions/s of one preset's PPO chunk through the trainer's stable API alone (``make_config``, ``Trainer.init``,
``Trainer.chunk``), so that the same script times another commit's code back to back with this one's:

    git worktree add /tmp/base 0b0122e
    for src in /tmp/base/src src /tmp/base/src src; do
        PYTHONPATH=$src .venv/bin/python benchmarks/chunk_rate.py --preset scratch; done

Prints the code's path, the chunk's compile time, the best of ``--repeats`` chunks (the preset's own
``updates_per_chunk`` unless given) and a digest of the parameters after the first chunk: two commits whose
digests agree train bit for bit alike.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import jax
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="scratch")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--updates", type=int, default=None, help="updates a chunk (default: the preset's)")
    args = ap.parse_args()
    import packhunt
    from packhunt.train.config import make_config
    from packhunt.train.mappo import Trainer

    extra = {} if args.updates is None else {"updates_per_chunk": args.updates}
    trainer = Trainer(make_config(args.preset, num_seeds=args.seeds, **extra))
    runner = trainer.init(trainer.seed_keys())
    t0 = time.perf_counter()
    chunk = trainer.chunk.lower(runner).compile()
    compile_s = time.perf_counter() - t0
    best, digest = float("inf"), None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        runner, _ = chunk(runner)
        jax.block_until_ready(runner)
        best = min(best, time.perf_counter() - t0)
        if digest is None:
            digest = hashlib.sha256(b"".join(np.asarray(x).tobytes() for x in jax.tree_util.tree_leaves(runner.params)))
    cfg = trainer.config
    rate = cfg.run.updates_per_chunk * cfg.steps_per_update * args.seeds / best
    print(f"{packhunt.__file__}: {args.preset} x{args.seeds}: compile {compile_s:.1f} s, chunk {best:.2f} s, "
          f"{rate:,.0f} decisions/s ({rate * cfg.actor.decision_period:,.0f} steps of dt/s), params after one chunk "
          f"{digest.hexdigest()[:16]}", flush=True)


if __name__ == "__main__":
    main()
