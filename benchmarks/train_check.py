"""Acceptance check of the learning recipe: train a preset from the code alone, then fail
unless the policy reaches the paper's Table 3 (97% bio-inspired, 89% original) on 1000 fresh episodes, greedy and
sampled.

    .venv/bin/python benchmarks/train_check.py --out runs/train-check                  # make train-check
    .venv/bin/python benchmarks/train_check.py --preset scratch --out runs/train-scratch-check
    .venv/bin/python benchmarks/train_check.py --preset scratch --seeds 3 --param seed_axis=map --out runs/scratch-3
                                                                                       # every seed of one program

With ``fast`` the warm start clones the scripted ``formation`` teacher (part of the code) and PPO fine-tunes it;
with ``scratch`` there is no teacher at all (a curriculum on the enemy, issue 14). The
policy checked is the run's ``best.ckpt`` (chosen on the held-out episodes of training, seed
2,000,003), evaluated greedy and sampled on 1000 other episodes (``packhunt eval``'s seed 0) at enemy a_max 0.45;
both must reach ``--target`` (default: the paper's Table 3 for the action space). With ``--seeds N`` the seeds
``0 .. N-1`` train in one program and each must pass; with a curriculum the level each reached is reported. Prints
the time of each stage; exit status 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from packhunt import make
from packhunt.app import trained
from packhunt.app.paper import PAPER_TABLE3
from packhunt.assignments import parse_assignments
from packhunt.train.config import make_config, training_overrides
from packhunt.train.runner import train


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/train-check")
    ap.add_argument("--action-space", default="bio")
    ap.add_argument("--target", type=float, default=None, help="default: 0.97 (bio) or 0.89 (original), Table 3")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--total-steps", type=int, default=None,
                    help="PPO env-steps after any warm start (default: 3M for fast, else the preset's)")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seeds", type=int, default=1, help="seeds trained in one program, each checked")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args()
    args.target = args.target if args.target is not None else PAPER_TABLE3[args.action_space]
    overrides = training_overrides(parse_assignments(args.param))
    total = args.total_steps or (3_000_000 if args.preset == "fast" else None)
    overrides.update({"total_steps": total} if total else {})
    config = make_config(args.preset, action_space=args.action_space, num_seeds=args.seeds, **overrides)
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    result = train(config, out, progress=sys.stdout.isatty())
    t_train = time.perf_counter() - t0
    reports = [check_seed(args, config, result, i) for i in range(config.run.num_seeds)]
    t_eval = time.perf_counter() - t0 - t_train
    print(json.dumps(dict(train_s=round(t_train, 1), eval_s=round(t_eval, 1), seeds=reports), indent=1))
    passed = True
    for r in reports:
        ok = min(r["greedy"]["success_rate"], r["sampled"]["success_rate"]) >= args.target
        passed &= ok
        level = "" if r["curriculum_top_reached"] is None else f", curriculum level {r['curriculum_level_reached']:g}"
        print(f"{'PASS' if ok else 'FAIL'}: seed {r['seed']}: greedy success {r['greedy']['success_rate']:.1%} (95% CI "
              f"{r['greedy']['ci95'][0]:.1%}-{r['greedy']['ci95'][1]:.1%}), sampled {r['sampled']['success_rate']:.1%} "
              f"vs target {args.target:.0%}{level}")
    print(f"training {t_train / 60:.1f} min, evaluation {t_eval:.0f} s")
    return 0 if passed else 1


def check_seed(args, config, result, index: int) -> dict:
    """Seed ``index``'s best policy on fresh episodes at 0.45, greedy and sampled (one result cell each), and its
    curriculum's reach."""
    learned = trained.load(args.out, index)
    # the paper's a_max 0.45 (a curriculum may train past it); the cells play in the env of its obs_stack and period
    env, params = make("group", action_space=args.action_space, enemy_max_accel=0.45)
    summary = {mode: learned.cells(env, params, mode, 0, args.episodes, [0.45], "group", policy=args.out)[0]
               for mode in ("greedy", "sampled")}
    seed = learned.train_seed
    rows = [r for r in result["rows"] if int(r["seed"]) == seed]
    first = next((float(r["wall_s"]) for r in rows if float(r["eval_success"]) >= args.target), None)
    levels = [float(r["curriculum_level"]) for r in rows if r.get("curriculum_level") == r.get("curriculum_level")]
    reached = max(levels) if levels else None
    return dict(seed=seed, action_space=args.action_space, best_held_out=result["best_eval_success"][index],
                first_wall_s_at_target_held_out=first, greedy=summary["greedy"], sampled=summary["sampled"],
                target=args.target, curriculum_level_reached=reached,
                curriculum_top_reached=None if reached is None else reached >= config.enemy_max_accel - 1e-6)


if __name__ == "__main__":
    sys.exit(main())
