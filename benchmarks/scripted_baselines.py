"""Success rates of the scripted policies against the enemy's maximum acceleration (group and swarm).

Every cell is ``--episodes`` fresh episodes of the paper's layout; all accelerations of one policy run
as one vmapped program (:func:`packhunt.evaluate_grid`, as ``packhunt eval --policy`` runs them). Prints a Markdown
table (success rate with its Wilson 95% interval) and, with ``--out``, writes its cells there as ``baselines.csv``,
``baselines.json`` and ``baselines.md`` (:func:`packhunt.app.results.write_cells`).

    .venv/bin/python benchmarks/scripted_baselines.py --episodes 1000 --out results/baselines
"""

from __future__ import annotations

import argparse
import sys
import time

import packhunt
from packhunt import evaluate_grid
from packhunt.app import results
from packhunt.core.scripted import get_policy, policy_names


def scripted_cells(scenario: str, space: str, names, seed: int, episodes: int, accels) -> list[dict]:
    """The cells of each scripted policy ``names`` (those of ``space``) in ``scenario``, labelled as eval labels them."""
    env, params = packhunt.make(scenario, action_space=space)
    cells = []
    for name in [n for n in names if n in policy_names(space)]:
        t0 = time.perf_counter()
        mine = results.labelled(evaluate_grid(env, params, get_policy(name, env), seed, episodes, accels),
                                policy=name, mode="scripted", scenario=scenario, action_space=space)
        print(f"{scenario:5s} {space:8s} {name:22s} " + " ".join(f"{c['success_rate']:.3f}" for c in mine)
              + f"   ({time.perf_counter() - t0:.1f} s)", flush=True)
        cells += mine
    return cells


def row(cell) -> tuple[str, str]:
    """A table row's label: the scenario, and the policy (with its action space where both spaces have it)."""
    name = cell["policy"]
    label = name if name == "heuristic" or name.startswith("constant:") else f"{name} ({cell['action_space']})"
    return cell["scenario"], label


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--accels", default="0.45:0.9:0.05",
                    help="enemy a_max [m/s^2]: A, A,B,... or start:stop:step (inclusive)")
    ap.add_argument("--scenarios", default="group,swarm")
    ap.add_argument("--policies", default="all", help="comma-separated names, or 'all' (every scripted policy)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="folder for baselines.csv, baselines.json and baselines.md")
    args = ap.parse_args()
    accels = results.parse_values(args.accels, "--accels")
    cells = []
    for scenario in args.scenarios.split(","):
        for space in ("bio", "original"):
            names = policy_names(space) if args.policies == "all" else args.policies.split(",")
            cells += scripted_cells(scenario, space, names, args.seed, args.episodes, accels)
    table = (f"Success rate of the scripted policies, {args.episodes} episodes a cell (seed {args.seed}); "
             "columns: the enemy's a_max [m/s^2] (ours 0.3). `[lo, hi]`: Wilson 95% interval.\n\n"
             + results.accel_table(cells, ("scenario", "policy"), row))
    print("\n" + table)
    if args.out:
        command = " ".join(["benchmarks/scripted_baselines.py"] + sys.argv[1:])
        results.write_cells(args.out, cells, command, "baselines", table=table,
                            meta=dict(episodes=args.episodes, seed=args.seed))


if __name__ == "__main__":
    main()
