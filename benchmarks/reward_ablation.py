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
``make scratch-runs`` are the scratch preset's potential arm); a seed whose folder does not exist is trained. Each seed's policy plays greedy and sampled on the same episodes. Writes ``reward.json`` and ``reward.md`` under ``--out``; the runs go to ``--runs`` (not committed).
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
from packhunt.app.results import format_cell

REWARDS = ("potential", "dense", "sparse")


def markdown(results: dict) -> str:
    reused = [r for reward in REWARDS for r in results[reward]["reused"] if r]
    reused = "" if not reused else "; reused runs (same config, checked): " + ", ".join(f"`{r}`" for r in reused)
    lines = [f"The `{results['preset']}` preset, {results['total_steps']:,} env-steps a seed (a decision every "
             f"{results['decision_period']} steps of 0.2 s), each seed trained alone{reused}.", "",
             "| reward | seed | success, greedy, 1000 episodes [95% CI] | exposed | timeout | success, sampled | "
             f"best held-out | first held-out ≥ {results['target']:.0%} |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for reward in REWARDS:
        r = results[reward]
        sampled = r.get("sampled_cells") or [None] * len(r["cells"])
        for cell, drawn, best in zip(r["cells"], sampled, r["best_held_out"]):
            first = "never" if cell["first_at_s"] is None else f"{cell['first_at_s']:.0f} s"
            n, split = cell["episodes"], cell["outcomes"]
            lines.append(f"| {reward} | {cell['seed']} | {format_cell(cell)} | "
                         f"{split['exposed'] / n:.1%} | {split['timeout'] / n:.1%} | "
                         f"{'-' if drawn is None else format_cell(drawn)} | {best:.1%} | {first} |")
    return "\n".join(lines) + "\n"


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
                   teacher="none", command=" ".join(["benchmarks/reward_ablation.py"] + sys.argv[1:]))
    for reward in REWARDS:
        runs = []
        for seed in range(args.seeds):
            config = make_config(args.preset, teacher="none", reward=reward, seed=seed, num_seeds=1, **budget)
            env, params = make("group", action_space=config.action_space, enemy_max_accel=0.45)
            found = Path(reuse[reward].format(seed=seed)) if reward in reuse else None
            runs.append(train_and_evaluate(config, Path(args.runs) / f"{reward}-s{seed}", env, params, args.episodes,
                                           args.target, found if found is not None and found.exists() else None))
        results["total_steps"] = config.total_steps
        results["decision_period"] = config.decision_period
        results[reward] = r = dict(train_s=[x["train_s"] for x in runs], best_held_out=[x["best_held_out"][0] for x in runs],
                                   cells=[x["cells"][0] for x in runs], sampled_cells=[x["sampled_cells"][0] for x in runs],
                                   reused=[x["reused"] for x in runs])
        print(f"{reward}: trained {sum(r['train_s']):.0f} s; success " + ", ".join(f"{c['success_rate']:.1%}" for c in r["cells"]),
              flush=True)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "reward.json", json.dumps(results, indent=1) + "\n")
    atomic_write_text(out_dir / "reward.md", markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
