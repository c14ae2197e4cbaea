"""The paper's central claim, tested: grouping keeps the training cost flat as the swarm grows.

For swarms of 8 and 12 UAVs, the same recipe (DAgger warm start from the formation teacher, then MAPPO) and the
same budget of env-steps, two ways:

* **grouping** (§3.2): train one group of 4; deploy it on the swarm, the attack group on the policy, the backups
  under the PD controller. Its held-out evaluation during training is that swarm.
* **direct**: train one MAPPO policy on the whole swarm at once: every UAV acts on the shared actor (eq. 40, its
  own group's mates), the centralised critic sees every group, no zones and no backups
  (``TrainConfig.groups``, ``EnvConfig.grouping=False``). Its held-out evaluation is that swarm, without grouping.

Per run and seed: the training wall time to the first held-out evaluation at or above ``--target`` (the clock
counts the evaluations too), the env-steps per second, and the best policy's greedy success on ``--episodes``
fresh episodes at enemy a_max 0.45 with its Wilson 95% interval.

    .venv/bin/python benchmarks/grouping_ablation.py --out docs/ablations      # make ablation-grouping

Writes the result cells (labelled with the method, the training seed and the run's facts) as ``grouping.csv``,
``grouping.json`` and ``grouping.md`` under ``--out`` (:func:`packhunt.app.results.write_cells`), after each arm;
the runs go to ``--runs`` (not committed). Each seed
trains as a run of its own: with three seeds vmapped in one run, jaxlib 0.10.2 crashed (a segfault in an XLA CPU
thread) during the first DAgger round of the 8-UAV grouping run, twice; one seed a run did not.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ablation_common import train_and_evaluate

from packhunt import make
from packhunt.app.results import CELL_COLUMNS, format_cell, write_cells
from packhunt.train.config import make_config

BUDGET = dict(num_envs=256, clone_rounds=6, clone_steps=300, warmup_chunks=1, eval_every=1, eval_episodes=128)


def run_config(method: str, groups: int, seed: int, args):
    extra = dict(groups=groups) if method == "direct" else dict(eval_scenario="swarm", eval_groups=groups)
    return make_config("fast", seed=seed, total_steps=args.total_steps, **BUDGET, **extra)


COLUMNS = CELL_COLUMNS + ("method", "train_seed", "first_at_s", "train_s", "env_steps_per_s", "env_steps")


def markdown(results: dict, cells) -> str:
    """The table of the greedy ``cells``, one a run and seed."""
    lines = [f"| UAVs | method | seed | success, {results['episodes']} episodes [95% CI] | held-out ≥ "
             f"{results['target']:.0%} after | training wall time | PPO env-steps/s (first chunk compiles) |", "|---:|---|---:|---:|---:|---:|---:|"]
    for cell in cells:
        first = "never" if cell["first_at_s"] is None else f"{cell['first_at_s']:.0f} s"
        lines.append(f"| {cell['uavs']} | {cell['method']} | {cell['train_seed']} | {format_cell(cell)} "
                     f"| {first} | {cell['train_s']:.0f} s | {cell['env_steps_per_s']:,.0f} |")
    return "\n".join(lines) + "\n"


def arm(method: str, groups: int, args) -> list[dict]:
    """The greedy cells of one method on swarms of ``groups`` groups, one run a seed (see the module docstring),
    labelled with the method and the run's facts."""
    env, params = make("swarm", groups=groups, grouping=method == "grouping")
    cells = []
    for seed in range(args.seeds):
        config = run_config(method, groups, seed, args)
        r = train_and_evaluate(config, Path(args.runs) / f"{method}-{4 * groups}-s{seed}", env, params,
                               args.episodes, args.target)
        facts = dict(method=method, train_s=r["train_s"], env_steps_per_s=r["env_steps_per_s"],
                     env_steps=config.clone_env_steps + config.run.total_steps)
        cells += [dict(c, **facts) for c in r["cells"]]
    print(f"{4 * groups} UAVs, {method}: " + ", ".join(
        f"seed {c['train_seed']} {c['success_rate']:.1%} in {c['train_s']:.0f} s" for c in cells), flush=True)
    return cells


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/ablations")
    ap.add_argument("--runs", default="runs/ablation-grouping")
    ap.add_argument("--groups", default="2,3", help="swarm sizes in groups of 4")
    ap.add_argument("--total-steps", type=int, default=150_000, help="PPO env-steps after the warm start")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--target", type=float, default=0.9)
    args = ap.parse_args()
    results = dict(budget=dict(BUDGET, total_steps=args.total_steps), seeds=args.seeds, episodes=args.episodes,
                   target=args.target, enemy_accel=0.45)
    command = " ".join(["benchmarks/grouping_ablation.py"] + sys.argv[1:])
    cells = []
    for groups in (int(g) for g in args.groups.split(",")):
        for method in ("grouping", "direct"):
            cells += arm(method, groups, args)
            write_cells(args.out, cells, command, "grouping", table=markdown(results, cells), columns=COLUMNS,
                        meta=results, head=False)
    print(markdown(results, cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
