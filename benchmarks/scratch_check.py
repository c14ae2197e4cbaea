"""Acceptance of the from-scratch recipe, one seed: train it, then PASS or FAIL against the paper, cell by cell.

    .venv/bin/python benchmarks/scratch_check.py --space bio --seed 0                  # make scratch-check SPACE=bio SEED=0
    .venv/bin/python benchmarks/scratch_check.py --space bio --seed 0 --fma off        # make scratch-check ... FMA=off
    .venv/bin/python benchmarks/scratch_check.py --space original --evaluate checkpoints/original-scratch --seed-index 2

Training is ``packhunt train --preset scratch --action-space SPACE --seed N --out OUT`` (no teacher, no
demonstration, no scripted policy anywhere; a run folder that holds checkpoints is resumed). ``--fma off`` trains in a
process whose XLA emits no fused multiply-add (``--xla_cpu_max_isa=AVX``, as ``tests/conftest.py``'s
``rerun_without_fma``): the same maths under another rounding, and slower (no AVX2). The run's ``best.ckpt`` then plays
1000 fresh episodes a cell (episode seed 0, sampled actions, as the report compares), the group of 4 and the swarm of
12 at every a_max of Tables 4 and 5. A cell meets the paper when the upper end of its Wilson 95% interval is at or
above the paper's value (a row of 100% as 99%; :mod:`packhunt.app.targets`): Table 3 (the group at 0.45 against 97%
bio, 89% original) and every row of Tables 4 and 5. Prints each cell with its margin, the times, and PASS or FAIL
(exit status 1); ``--json`` writes it all.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from packhunt import make
from packhunt.app import trained
from packhunt.app.paper import PAPER_ACCELS
from packhunt.app.targets import seed_targets
from packhunt.io import atomic_write_text, read_csv_rows
from packhunt.train import checkpoint
from packhunt.train.runner import METRICS

NO_FMA = "--xla_cpu_max_isa=AVX"
TIME_LIMIT_MIN = 35.0


def train_command(space: str, seed: int, out: Path, params: list[str]) -> list[str]:
    """The ``packhunt train`` command of the check (``--resume`` where ``out`` already holds checkpoints)."""
    resume = ["--resume"] if checkpoint.list_checkpoints(out) else []
    return ([str(Path(sys.executable).parent / "packhunt"), "train", "--preset", "scratch", "--action-space", space,
             "--seed", str(seed), "--out", str(out), "--no-progress", *resume] + [f"--param={p}" for p in params])


def train(args) -> float:
    """Train (or finish) the run; returns the wall-clock of this process's training [s]."""
    env = dict(os.environ)
    if args.fma == "off":
        env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + NO_FMA).strip()
    command = train_command(args.space, args.seed, Path(args.out), args.param)
    print("$ " + ("XLA_FLAGS=" + NO_FMA + " " if args.fma == "off" else "") + " ".join(command), flush=True)
    t0 = time.perf_counter()
    subprocess.run(command, check=True, env=env)
    return time.perf_counter() - t0


def evaluate(learned: trained.TrainedPolicy, episodes: int) -> tuple[list[dict], list[dict], float]:
    """``(group cells, swarm cells, seconds)`` of the policy, sampled, on the report's episodes (seed 0)."""
    t0 = time.perf_counter()
    out = []
    for scenario, groups in (("group", 1), ("swarm", 3)):
        env, params = make(scenario, groups=groups, action_space=learned.config.action_space)
        out.append(learned.grid(env, params, "sampled", 0, episodes, PAPER_ACCELS))
    return out[0], out[1], time.perf_counter() - t0


def print_verdicts(verdicts: list[dict]) -> None:
    names = {"table3": "Table 3 (group)", "table4": "Table 4 (group)", "table5": "Table 5 (swarm of 12)"}
    for v in verdicts:
        low, high = v["ci95"]
        print(f"{names[v['table']]:22s} a_max {v['enemy_max_accel']:.2f}: {100 * v['success_rate']:5.1f}% "
              f"[{100 * low:5.1f}, {100 * high:5.1f}]  paper {100 * v['paper']:3.0f}% (bar {100 * v['bar']:.0f}%)  "
              f"margin {v['margin_points']:+6.1f}  {'met' if v['met'] else 'MISSED'}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--space", choices=("bio", "original"), default=None, help="default bio (with --evaluate: its own)")
    ap.add_argument("--seed", type=int, default=0, help="the training seed")
    ap.add_argument("--fma", choices=("on", "off"), default="on", help="off: train without fused multiply-add")
    ap.add_argument("--out", default=None, help="the run folder (default runs/scratch-check-SPACE-sSEED[-fma-off])")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="passed on to the training")
    ap.add_argument("--evaluate", metavar="PATH", default=None, help="check this checkpoint or run folder, untrained")
    ap.add_argument("--seed-index", type=int, default=0, help="with --evaluate: which of its seeds")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--json", default=None, help="write the verdicts and times here")
    args = ap.parse_args(argv)
    if args.evaluate is None:
        args.space = args.space or "bio"
    args.out = args.out or f"runs/scratch-check-{args.space}-s{args.seed}" + ("-fma-off" if args.fma == "off" else "")
    t0 = time.perf_counter()
    train_s = None if args.evaluate else train(args)
    path = args.evaluate or args.out
    learned = trained.load(path, args.seed_index if args.evaluate else 0)
    if args.space not in (None, learned.config.action_space):
        ap.error(f"--evaluate {path}: its action space is {learned.config.action_space}, not --space {args.space}")
    args.space = learned.config.action_space
    group, swarm, eval_s = evaluate(learned, args.episodes)
    verdicts = seed_targets(args.space, group, swarm)
    print_verdicts(verdicts)
    run_wall = float(read_csv_rows(Path(checkpoint.resolve(path)).parent / METRICS)[-1]["wall_s"]) if not args.evaluate else None
    total_min = (time.perf_counter() - t0) / 60
    passed = all(v["met"] for v in verdicts)
    missed = [f"{v['table']} {v['enemy_max_accel']:g}" for v in verdicts if not v["met"]]
    times = (f"training {train_s / 60:.1f} min (the run's own wall-clock {run_wall / 60:.1f} min), " if train_s else "")
    print(f"{times}evaluation {eval_s:.0f} s, in all {total_min:.1f} min"
          + (f" (bound {TIME_LIMIT_MIN:g} min)" if train_s else ""))
    print(("PASS" if passed else f"FAIL: {len(missed)} of {len(verdicts)} cells missed ({', '.join(missed)})"))
    if args.json:
        atomic_write_text(args.json, json.dumps(dict(space=args.space, seed=learned.train_seed, fma=args.fma, checkpoint=str(path),
                                                    passed=passed, verdicts=verdicts, train_s=train_s, eval_s=eval_s,
                                                    run_wall_s=run_wall, total_min=total_min), indent=1))
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
