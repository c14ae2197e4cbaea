"""A digest of the scripted policies' episodes: run it on two trees (``PYTHONPATH=OLD/src``) to show that a change
keeps every outcome and length.

    .venv/bin/python benchmarks/scripted_digest.py --episodes 200                      # the paper's world, the swarm
    .venv/bin/python benchmarks/scripted_digest.py --world combined --episodes 100     # the robustness report's setting
    XLA_FLAGS=--xla_cpu_max_isa=AVX .venv/bin/python benchmarks/scripted_digest.py     # FMA off

Each line: the scenario, the policy, the first 12 hex digits of the SHA-256 of its grid's outcomes and steps
(:func:`packhunt.core.evaluate.run_episodes_grid`, episode key 0), and its success rate over the grid. In the
paper's world the grid is the swarm of 12 at the paper's 10 a_max with ``formation``, ``formation-tuned``,
``heuristic`` and ``formation-local``; at the combined setting (delay 0.6 s, 2 m, 0.2 m/s, loss 0.3; the ring 1.0 s)
the swarm and the group at a_max 0.45 and 0.75 with ``formation`` and ``heuristic``.
"""

from __future__ import annotations

import argparse
import hashlib
import sys

import jax
import numpy as np

import packhunt
from packhunt.app.paper import PAPER_ACCELS
from packhunt.app.robustness import ring_steps
from packhunt.core.evaluate import run_episodes_grid
from packhunt.core.scripted import get_policy
from packhunt.params import COMBINED

COMBINED_WORLD = dict(COMBINED, max_sensing_delay=ring_steps(0.2))  # the robustness report's, at its dt
GRIDS = {
    "paper": ([("swarm", 3)], ["formation", "formation-tuned", "heuristic", "formation-local"], list(PAPER_ACCELS), {}),
    "combined": ([("swarm", 3), ("group", 1)], ["formation", "heuristic"], [0.45, 0.75], COMBINED_WORLD),
}


def digests(world: str, episodes: int):
    """``[(scenario, policy, digest, success)]`` of the grid of ``world``."""
    scenarios, names, accels, overrides = GRIDS[world]
    out = []
    for scenario, groups in scenarios:
        for name in names:
            env, params = packhunt.make(scenario, groups=groups, action_space="bio", **overrides)
            policy = get_policy(name, env)
            run = jax.jit(lambda p, k, env=env, policy=policy: run_episodes_grid(env, p, policy, k, episodes,
                                                                                 "enemy_max_accel", accels))
            result = run(params, jax.random.PRNGKey(0))
            outcome, steps = np.asarray(result.outcome), np.asarray(result.steps)
            digest = hashlib.sha256(outcome.tobytes() + steps.tobytes()).hexdigest()[:12]
            out.append((scenario, name, digest, float(np.mean(outcome == 1))))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", choices=sorted(GRIDS), default="paper")
    parser.add_argument("--episodes", type=int, default=200, help="episodes a cell")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        print(f"scripted_digest: --episodes = {args.episodes} is out of range; allowed: an integer >= 1", file=sys.stderr)
        return 2
    for scenario, name, digest, success in digests(args.world, args.episodes):
        print(scenario, name, digest, round(success, 4), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
