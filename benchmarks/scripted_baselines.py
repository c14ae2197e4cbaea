"""Success rates of the scripted policies against the enemy's maximum acceleration (group and swarm).

Every cell is ``--episodes`` fresh episodes of the paper's layout; all accelerations of one policy run
as one vmapped program. Prints a Markdown table (success rate with its Wilson 95% interval) and
writes it with a JSON copy under ``--out``.

    .venv/bin/python benchmarks/scripted_baselines.py --episodes 1000 --out results/baselines
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import numpy as np

import packhunt
import packhunt.core.scripted
from packhunt.core.evaluate import run_episodes_grid, wilson_interval
from packhunt.io import atomic_write_text
from packhunt.core.scripted import policy_names
from packhunt import Outcome
from packhunt.app.results import format_cell


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--accels", default="0.45:0.9:0.05", help="start:stop:step (inclusive) of enemy a_max [m/s^2]")
    ap.add_argument("--scenarios", default="group,swarm")
    ap.add_argument("--policies", default="all", help="comma-separated names, or 'all' (every scripted policy)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="folder for baselines.md and baselines.json")
    args = ap.parse_args()
    start, stop, step = (float(x) for x in args.accels.split(":"))
    accels = np.round(np.arange(start, stop + step / 2, step), 4)

    rows = []
    for scenario in args.scenarios.split(","):
        for space in ("bio", "original"):
            env, params = packhunt.make(scenario, action_space=space)
            names = policy_names(space) if args.policies == "all" else [
                p for p in args.policies.split(",") if p in policy_names(space)
            ]
            for name in names:
                policy = packhunt.core.scripted.get_policy(name, env)
                run = jax.jit(lambda p, k, policy=policy: run_episodes_grid(env, p, policy, k, args.episodes, "enemy_max_accel", accels))
                t0 = time.perf_counter()
                res = run(params, jax.random.PRNGKey(args.seed))
                outcome = np.asarray(res.outcome)
                seconds = time.perf_counter() - t0
                for i, acc in enumerate(accels):
                    succ = int(np.sum(outcome[i] == Outcome.SUCCESS))
                    lo, hi = wilson_interval(succ, args.episodes)
                    rows.append(dict(
                        scenario=scenario, groups=env.n_groups, action_space=space, policy=name,
                        enemy_max_accel=float(acc), episodes=args.episodes, success_rate=succ / args.episodes,
                        ci95=[lo, hi], exposed=float(np.mean(outcome[i] == Outcome.EXPOSED)),
                        timeout=float(np.mean(outcome[i] == Outcome.TIMEOUT)),
                    ))
                print(f"{scenario:5s} {space:8s} {name:22s} " + " ".join(f"{r['success_rate']:.3f}" for r in rows[-len(accels):])
                      + f"   ({seconds:.1f} s)", flush=True)

    header = "| scenario | policy | " + " | ".join(f"{a:.2f}" for a in accels) + " |"
    lines = [
        f"Success rate of the scripted policies, {args.episodes} episodes a cell (seed {args.seed}); "
        "columns: the enemy's a_max [m/s^2] (ours 0.3). `[lo, hi]`: Wilson 95% interval.",
        "",
        header,
        "|" + "---|" * (len(accels) + 2),
    ]
    for key in dict.fromkeys((r["scenario"], r["policy"], r["action_space"]) for r in rows):
        cells = [r for r in rows if (r["scenario"], r["policy"], r["action_space"]) == key]
        label = key[1] if key[1] == "heuristic" or key[1].startswith("constant:") else f"{key[1]} ({key[2]})"
        lines.append(f"| {key[0]} | {label} | " + " | ".join(
            format_cell(c) for c in cells) + " |")
    table = "\n".join(lines)
    print("\n" + table)
    if args.out:
        out = Path(args.out)
        atomic_write_text(out / "baselines.md", table + "\n")
        atomic_write_text(out / "baselines.json", json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
