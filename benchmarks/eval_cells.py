"""Wall time of eval's cells run one after another (progress per cell, what ``packhunt eval`` does) against the whole
grid as one vmapped program, in one process, alternating, and whether their cells are equal.

    .venv/bin/python benchmarks/eval_cells.py --checkpoint checkpoints/bio-scratch --episodes 1000

20 cells by default: a_max 0.45 to 0.9 by 0.05 in the group, greedy and sampled. On a shared machine only the
ratio means anything; the script prints both.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from packhunt import evaluate_grid, make
from packhunt.app import trained


def one_round(learned, env, params, modes, accels, episodes: int, per_cell: bool) -> tuple[float, list]:
    """Seconds of wall time and the cells of every mode's grid, run as one program or cell by cell."""
    t0 = time.perf_counter()
    cells = []
    for mode in modes:
        policy = learned.policy(env, mode)
        on_cell = (lambda cell: None) if per_cell else None
        cells += evaluate_grid(env, params, policy, seed=0, n_episodes=episodes, enemy_max_accels=accels,
                               on_cell=on_cell)
    return time.perf_counter() - t0, cells


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/bio-scratch")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=2, help="rounds of each way (alternating)")
    args = ap.parse_args()
    learned = trained.load(args.checkpoint)
    env, params = make("group", action_space=learned.config.action_space)
    env = learned.wrap(env)
    accels, modes = [round(0.45 + 0.05 * i, 2) for i in range(10)], ("greedy", "sampled")
    one_round(learned, env, params, modes, accels[:1], 8, True)  # warm-up: the compilations of both ways
    one_round(learned, env, params, modes, accels[:1], 8, False)
    times, results = {True: [], False: []}, {}
    for rep in range(args.repeats):
        for per_cell in ((True, False) if rep % 2 == 0 else (False, True)):
            seconds, cells = one_round(learned, env, params, modes, accels, args.episodes, per_cell)
            times[per_cell].append(seconds)
            results[per_cell] = cells
            print(f"{'cell by cell' if per_cell else 'one program'}: {seconds:.1f} s", flush=True)
    ratio = np.sum(times[True]) / np.sum(times[False])
    print(f"{len(accels) * len(modes)} cells x {args.episodes} episodes: cell by cell / one program = {ratio:.3f}; "
          f"cells equal: {results[True] == results[False]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
