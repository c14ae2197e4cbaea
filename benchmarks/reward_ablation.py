"""The §3.3.3 claim, tested: "an effective strategy can be obtained after adding dense rewards".

PPO from scratch (no teacher, no warm start: the reward is all the learner has), the same recipe (``--preset``, by
default the from-scratch one), budget and seeds for three rewards: eq. (48)'s potential form (the scratch preset's,
decision T24), eq. (48) as printed (``dense``) and its success term alone (``sparse``). Each seed trains alone (one run a seed: on this 2-core CPU three seeds vmapped run slower than one).
Each seed's best held-out policy (greedy, chosen on training's held-out episodes) plays 1000 fresh episodes at enemy
a_max 0.45; the table gives each seed's success with its Wilson 95% interval, and the training time to the first
held-out evaluation at or above ``--target`` (or none).

    .venv/bin/python benchmarks/reward_ablation.py --out docs/ablations      # make ablation-reward

``--reuse potential=runs/bio-scratch-s{seed}`` (repeatable, one per reward) takes that arm's seeds from runs already
trained with exactly that config (checked: a run of a preset since changed is refused, naming the fields; the runs of
``make scratch-runs`` are the scratch preset's potential arm); a seed whose folder does not exist is trained. Each seed's policy plays greedy and sampled on the same episodes. Writes their result cells (labelled with the reward,
the training seed and the run's facts) as ``reward.csv``, ``reward.json`` and ``reward.md`` under ``--out``
(:func:`packhunt.app.results.write_cells`); the runs go to ``--runs`` (not committed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ablation_common import train_and_evaluate

from packhunt import make
from packhunt.app.results import CELL_COLUMNS, format_cell, outcome_share, pct, write_cells
from packhunt.train.config import make_config

REWARDS = ("potential", "dense", "sparse")


COLUMNS = CELL_COLUMNS + ("reward", "train_seed", "first_at_s", "best_held_out", "train_s", "reused")


def markdown(results: dict, cells) -> str:
    """The table of ``cells`` (each seed's greedy and sampled cells, labelled with its reward) under its caption."""
    reused = [c["reused"] for c in cells if c["mode"] == "greedy" and c["reused"]]  # one a run
    reused = "" if not reused else "; reused runs (same config, checked): " + ", ".join(f"`{r}`" for r in reused)
    lines = [f"The `{results['preset']}` preset, {results['total_steps']:,} env-steps a seed (a decision every "
             f"{results['decision_period']} steps of 0.2 s), each seed trained alone{reused}.", "",
             f"| reward | seed | success, greedy, {results['episodes']} episodes [95% CI] | exposed | timeout | "
             f"success, sampled | best held-out | first held-out ≥ {results['target']:.0%} |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    sampled = {(c["reward"], c["train_seed"]): c for c in cells if c["mode"] == "sampled"}
    for cell in (c for c in cells if c["mode"] == "greedy"):
        first = "never" if cell["first_at_s"] is None else f"{cell['first_at_s']:.0f} s"
        drawn = sampled.get((cell["reward"], cell["train_seed"]))
        lines.append(f"| {cell['reward']} | {cell['train_seed']} | {format_cell(cell)} | "
                     f"{outcome_share(cell, 'exposed')} | {outcome_share(cell, 'timeout')} | "
                     f"{'-' if drawn is None else format_cell(drawn)} | {pct(cell['best_held_out'])} | {first} |")
    return "\n".join(lines) + "\n"


def arm_cells(reward: str, runs: list[dict]) -> list[dict]:
    """The cells of one reward's runs (of :func:`ablation_common.train_and_evaluate`), greedy then sampled per seed,
    labelled with the reward and the run's facts."""
    out = []
    for run in runs:
        facts = dict(reward=reward, best_held_out=run["best_held_out"][0], train_s=run["train_s"], reused=run["reused"])
        first = run["cells"][0]["first_at_s"]
        out += [dict(c, **facts, first_at_s=first) for c in run["cells"] + run["sampled_cells"]]
    return out


def reuse_patterns(ap, given: list[str]) -> dict[str, str]:
    """``{reward: folder pattern}`` from ``--reuse REWARD=PATTERN``; exits 2 naming the flag on a bad one."""
    out = {}
    for item in given:
        reward, sep, pattern = item.partition("=")
        if not sep or reward not in REWARDS or "{seed}" not in pattern:
            ap.error(f"--reuse {item!r}: wanted REWARD=PATTERN, REWARD one of {', '.join(REWARDS)}, "
                     "PATTERN with '{seed}' in it")
        out[reward] = pattern
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/ablations")
    ap.add_argument("--runs", default="runs/ablation-reward")
    ap.add_argument("--preset", default="scratch")
    ap.add_argument("--total-steps", type=int, default=None, help="env-steps a seed (default: the preset's)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--target", type=float, default=0.3)
    ap.add_argument("--reuse", action="append", default=[], metavar="REWARD=PATTERN",
                    help="finished run folders of one arm, '{seed}' in the name (e.g. potential=runs/bio-scratch-s{seed})")
    args = ap.parse_args()
    reuse = reuse_patterns(ap, args.reuse)
    budget = {} if args.total_steps is None else {"total_steps": args.total_steps}
    results = dict(preset=args.preset, seeds=args.seeds, episodes=args.episodes, target=args.target, enemy_accel=0.45,
                   teacher="none")
    cells = []
    for reward in REWARDS:
        runs = []
        for seed in range(args.seeds):
            config = make_config(args.preset, teacher="none", reward=reward, seed=seed, num_seeds=1, **budget)
            env, params = make("group", action_space=config.action_space, enemy_max_accel=0.45)
            found = Path(reuse[reward].format(seed=seed)) if reward in reuse else None
            runs.append(train_and_evaluate(config, Path(args.runs) / f"{reward}-s{seed}", env, params, args.episodes,
                                           args.target, found if found is not None and found.exists() else None))
        results.update(total_steps=config.run.total_steps, decision_period=config.actor.decision_period)
        cells += arm_cells(reward, runs)
        print(f"{reward}: trained {sum(x['train_s'] for x in runs):.0f} s; success "
              + ", ".join(f"{x['cells'][0]['success_rate']:.1%}" for x in runs), flush=True)
    table = markdown(results, cells)
    write_cells(args.out, cells, " ".join(["benchmarks/reward_ablation.py"] + sys.argv[1:]), "reward", table=table,
                columns=COLUMNS, meta=results, head=False)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
