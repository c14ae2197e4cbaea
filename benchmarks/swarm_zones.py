"""Where a policy's swarm episodes end: each outcome by the attack groups the episode went through, in order.

    .venv/bin/python benchmarks/swarm_zones.py --checkpoint checkpoints/bio-scratch --enemy-accel 0.65 --mode sampled

The swarm of 12 (3 groups, the paper's layout: the enemy starts in zone 2, farthest from the base), ``--episodes``
episodes from layout seeds 1000, 1001, ... and policy keys 0, 1, ...; one line per (outcome, groups in order) with its
count, most common first. "2 -> 1 -> 0" means the enemy crossed two zone edges: group 2 and then group 1 lost it.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys

import jax

from packhunt.app import trained
from packhunt import make
from packhunt.core.evaluate import simulate
from packhunt.sim.outcome import OUTCOME_NAMES


def zones(checkpoint: str, seed_index: int, enemy_accel: float, mode: str, episodes: int) -> list[dict]:
    learned = trained.load(checkpoint, seed_index)
    core, params = make("swarm", groups=3, action_space=learned.config.action_space, enemy_max_accel=enemy_accel)
    env, act = learned.wrap(core), learned.policy(core, mode)
    counts = collections.Counter()
    for i in range(episodes):
        _, state = env.reset(jax.random.PRNGKey(1000 + i), params)
        trajectory = simulate(env, params, act, jax.random.PRNGKey(i), state)
        groups = tuple(dict.fromkeys(int(g) for g in trajectory.attack_group))
        counts[(OUTCOME_NAMES[trajectory.outcome], groups)] += 1
    return [{"outcome": o, "attack_groups": " -> ".join(map(str, g)), "episodes": n}
            for (o, g), n in counts.most_common()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--seed-index", type=int, default=0)
    ap.add_argument("--enemy-accel", type=float, default=0.65)
    ap.add_argument("--mode", choices=("greedy", "sampled"), default="sampled")
    ap.add_argument("--episodes", type=int, default=60)
    args = ap.parse_args(argv)
    rows = zones(args.checkpoint, args.seed_index, args.enemy_accel, args.mode, args.episodes)
    for row in rows:
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
