"""Train each action space for a fixed wall-clock budget with the ``fast`` preset, then plot the curves.

    .venv/bin/python benchmarks/timed_training.py --minutes 10 --out runs/curves --plot docs/training_curves.png

Each run trains chunk by chunk until the budget is spent (checkpoints and metrics.csv in its folder),
then is evaluated greedily on 1000 fresh episodes at the training acceleration.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from packhunt import make
from packhunt.app import trained
from packhunt.assignments import parse_assignments
from packhunt.train.config import make_config, training_overrides
from packhunt.train.runner import train
from packhunt.viz.training import plot_training_curves


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--spaces", default="bio,original")
    ap.add_argument("--out", default="runs/curves")
    ap.add_argument("--plot", default="docs/training_curves.png")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args()
    # from scratch unless told otherwise: no teacher, no warm start, no pull
    overrides = {"teacher": "none", **training_overrides(parse_assignments(args.param))}
    runs, summary = {}, {}
    for space in args.spaces.split(","):
        config = make_config("fast", action_space=space, total_steps=10**10, **overrides)
        out = Path(args.out) / space
        result = train(config, out, progress=False, time_limit_s=60 * args.minutes)
        learned = trained.load(result["checkpoint"], 0)  # the final policy: the checkpoint written at the stop
        env, params = make("group", action_space=space, enemy_max_accel=config.enemy_max_accel)
        (cell,) = learned.cells(env, params, "greedy", 10_000, args.episodes, [config.enemy_max_accel], "group",
                                policy=str(out))
        summary[space] = dict(cell, env_steps=int(result["rows"][-1]["env_steps"]),
                              wall_s=float(result["rows"][-1]["wall_s"]))
        print(space, json.dumps(summary[space]), flush=True)
        runs[space] = out / "metrics.csv"
    how = "from scratch, no warm start" if overrides["teacher"] == "none" else f"warm start from {overrides['teacher']}"
    plot_training_curves(runs, args.plot, title=f"fast preset, {args.minutes:g} min per action space ({how})")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
