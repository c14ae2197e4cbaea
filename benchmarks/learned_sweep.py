"""Learned policies against the scripted baselines across the enemy's acceleration (group of 4).

For every seed of every run folder given, its ``best.ckpt`` actor plays ``--episodes`` fresh
episodes per enemy a_max (greedy, and sampled with ``--sampled``), all accelerations of a policy as one
vmapped program, the same episode keys for every policy (common random numbers). The scripted
``formation`` (and in the bio-inspired space ``constant:approach`` and ``heuristic``) run beside them. Writes ``learned.md`` and
``learned.json`` under ``--out``.

    .venv/bin/python benchmarks/learned_sweep.py --runs checkpoints/bio-eq40,checkpoints/original-eq40 --out docs/learned
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import numpy as np

import packhunt
from packhunt.core.evaluate import actor_policy, run_episodes_grid, wilson_interval
from packhunt.io import atomic_write_text
from packhunt import actor_env
from packhunt.core.scripted import get_policy
from packhunt import Outcome
from packhunt.app.trained import load_actor
from packhunt.app.results import format_cell


def _cells(outcome, accels, episodes, **labels):
    rows = []
    for i, acc in enumerate(accels):
        succ = int(np.sum(outcome[i] == Outcome.SUCCESS))
        rows.append(dict(labels, enemy_max_accel=float(acc), episodes=episodes, success_rate=succ / episodes,
                         ci95=list(wilson_interval(succ, episodes)), exposed=float(np.mean(outcome[i] == Outcome.EXPOSED)),
                         timeout=float(np.mean(outcome[i] == Outcome.TIMEOUT))))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="checkpoints/bio-eq40,checkpoints/original-eq40")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--accels", default="0.45:0.9:0.05", help="start:stop:step (inclusive) of enemy a_max [m/s^2]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sampled", action="store_true", help="also the sampled policies")
    ap.add_argument("--no-scripted", action="store_true", help="skip the scripted baselines")
    ap.add_argument("--out", default="docs/learned")
    ap.add_argument("--from-json", default=None, help="only rebuild learned.md from this learned.json")
    args = ap.parse_args()
    start, stop, step = (float(x) for x in args.accels.split(":"))
    accels = np.round(np.arange(start, stop + step / 2, step), 4)
    if args.from_json:
        rows = json.loads(Path(args.from_json).read_text())
        args.episodes = rows[0]["episodes"]
        write_table(rows, sorted({r["enemy_max_accel"] for r in rows}), args)
        return
    key = jax.random.PRNGKey(args.seed)
    rows = []

    def run(env, params, policy, **labels):
        t0 = time.perf_counter()
        f = jax.jit(lambda p, k: run_episodes_grid(env, p, policy, k, args.episodes, "enemy_max_accel", accels))
        outcome = np.asarray(f(params, key).outcome)
        rows.extend(_cells(outcome, accels, args.episodes, **labels))
        print(f"{labels['label']:34s} " + " ".join(f"{r['success_rate']:.3f}" for r in rows[-len(accels):])
              + f"   ({time.perf_counter() - t0:.1f} s)", flush=True)

    spaces_done = set()
    for folder in args.runs.split(","):
        _, _, config = load_actor(folder, 0)
        space = config.action_space
        env, params = packhunt.make("group", action_space=space)
        for i in range(config.num_seeds):
            logits_fn, actor_params, _ = load_actor(folder, i)
            stacked = actor_env(env, config.obs_stack, config.decision_period)  # the checkpoint's env (env for 1, 1)
            for mode in ("greedy", "sampled") if args.sampled else ("greedy",):
                run(stacked, params, actor_policy(logits_fn, actor_params, stacked, mode), label=f"{Path(folder).name} seed {config.seed + i} {mode}",
                    action_space=space, run=folder, seed=config.seed + i, mode=mode)
        if space not in spaces_done and not args.no_scripted:
            spaces_done.add(space)
            for name in ["formation"] + (["constant:approach", "heuristic"] if space == "bio" else []):
                run(env, params, get_policy(name, env), label=f"{space} {name}", action_space=space, run=None, seed=None,
                    mode="scripted", scripted=name)

    write_table(rows, accels, args)


def _label(row) -> str:
    """``<run folder> seed <i> <mode>`` for a learned policy, ``<space> <name>`` for a scripted one."""
    if row.get("run"):
        return f"{Path(row['run']).name} seed {row['seed']} {row['mode']}"
    return f"{row['action_space']} {row.get('scripted', row['label'].split(' ', 1)[-1])}"


def write_table(rows, accels, args) -> None:
    lines = [
        f"Success rate in the group of 4, {args.episodes} episodes a cell (episode seed {args.seed}, the same episodes "
        "for every policy); columns: the enemy's a_max [m/s^2] (ours 0.3). `[lo, hi]`: Wilson 95% interval. "
        "Learned rows: each seed's `best.ckpt`.",
        "",
        "| policy | " + " | ".join(f"{a:.2f}" for a in accels) + " |",
        "|" + "---|" * (len(accels) + 1),
    ]
    for label in dict.fromkeys(_label(r) for r in rows):
        cells = [r for r in rows if _label(r) == label]
        lines.append(f"| {label} | " + " | ".join(
            format_cell(c) for c in cells) + " |")
    table = "\n".join(lines)
    print("\n" + table)
    out = Path(args.out)
    atomic_write_text(out / "learned.md", table + "\n")
    atomic_write_text(out / "learned.json", json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
