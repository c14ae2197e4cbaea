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

Writes ``grouping.json`` and ``grouping.md`` under ``--out``; the runs go to ``--runs`` (not committed). Each seed
trains as a run of its own: with three seeds vmapped in one run, jaxlib 0.10.2 crashed (a segfault in an XLA CPU
thread) during the first DAgger round of the 8-UAV grouping run, twice; one seed a run did not.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ablation_common import train_and_evaluate

from packhunt import make
from packhunt.io import atomic_write_text
from packhunt.train.config import make_config
from packhunt.params import UAVS_PER_GROUP
from packhunt.app.results import format_cell

BUDGET = dict(num_envs=256, clone_rounds=6, clone_steps=300, warmup_chunks=1, eval_every=1, eval_episodes=128)


def run_config(method: str, groups: int, seed: int, args):
    extra = dict(groups=groups) if method == "direct" else dict(eval_scenario="swarm", eval_groups=groups)
    return make_config("fast", seed=seed, total_steps=args.total_steps, **BUDGET, **extra)


def markdown(results: dict) -> str:
    lines = [f"| UAVs | method | seed | success, {results['episodes']} episodes [95% CI] | held-out ≥ "
             f"{results['target']:.0%} after | training wall time | PPO env-steps/s (first chunk compiles) |", "|---:|---|---:|---:|---:|---:|---:|"]
    for run in results["runs"]:
        for cell in run["cells"]:
            first = "never" if cell["first_at_s"] is None else f"{cell['first_at_s']:.0f} s"
            lines.append(f"| {UAVS_PER_GROUP * run['groups']} | {run['method']} | {cell['seed']} | {format_cell(cell)} "
                         f"| {first} | {cell['train_s']:.0f} s | {cell['env_steps_per_s']:,.0f} |")
    return "\n".join(lines) + "\n"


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
                   target=args.target, enemy_accel=0.45, runs=[],
                   command=" ".join(["benchmarks/grouping_ablation.py"] + sys.argv[1:]))
    for groups in (int(g) for g in args.groups.split(",")):
        for method in ("grouping", "direct"):
            env, params = make("swarm", groups=groups, grouping=method == "grouping")
            cells = []
            for seed in range(args.seeds):  # one run a seed: see the module docstring
                config = run_config(method, groups, seed, args)
                r = train_and_evaluate(config, Path(args.runs) / f"{method}-{4 * groups}-s{seed}", env, params,
                                       args.episodes, args.target)
                cells += [dict(c, train_s=r["train_s"], env_steps_per_s=r["env_steps_per_s"]) for c in r["cells"]]
            results["runs"].append(dict(method=method, groups=groups, cells=cells,
                                        env_steps=config.clone_env_steps + config.total_steps))
            print(f"{4 * groups} UAVs, {method}: " + ", ".join(
                f"seed {c['seed']} {c['success_rate']:.1%} in {c['train_s']:.0f} s" for c in cells), flush=True)
            out_dir = Path(args.out)
            out_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_text(out_dir / "grouping.json", json.dumps(results, indent=1) + "\n")
            atomic_write_text(out_dir / "grouping.md", markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
