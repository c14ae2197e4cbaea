"""Learned policies against the scripted baselines across the enemy's acceleration (group of 4).

For every seed of every run folder given, its ``best.ckpt`` actor plays ``--episodes`` fresh
episodes per enemy a_max (greedy, and sampled with ``--sampled``), all accelerations of a policy as one
vmapped program (:meth:`packhunt.app.trained.TrainedPolicy.cells`), the same episode keys for every policy (common
random numbers). The scripted ``formation`` (and in the bio-inspired space ``constant:approach`` and ``heuristic``) run
beside them (:func:`packhunt.evaluate_grid`). Writes the cells as ``learned.csv``, ``learned.json`` and ``learned.md``
under ``--out`` (:func:`packhunt.app.results.write_cells`).

    .venv/bin/python benchmarks/learned_sweep.py --runs checkpoints/bio-eq40,checkpoints/original-eq40 --out docs/learned
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import packhunt
from packhunt import evaluate_grid
from packhunt.app import results, trained
from packhunt.core.scripted import get_policy
from packhunt.io import atomic_write_text

COLUMNS = results.CELL_COLUMNS + ("label", "train_seed", "seed_index", "checkpoint")


def timed(label: str, run) -> list[dict]:
    """``run()``'s cells, each labelled ``label``, with a line of their success rates and the seconds they took."""
    t0 = time.perf_counter()
    cells = results.labelled(run(), label=label)
    print(f"{label:34s} " + " ".join(f"{c['success_rate']:.3f}" for c in cells)
          + f"   ({time.perf_counter() - t0:.1f} s)", flush=True)
    return cells


def run_cells(folder: str, modes, args, accels) -> list[dict]:
    """Every seed of ``folder`` in each mode: its cells, labelled '<folder name> seed <training seed> <mode>'."""
    cells = []
    for learned in trained.load_seeds(folder):
        env, params = packhunt.make("group", action_space=learned.config.action_space)
        for mode in modes:
            cells += timed(f"{Path(folder).name} seed {learned.train_seed} {mode}", lambda: learned.cells(
                env, params, mode, args.seed, args.episodes, accels, "group", policy=folder))
    return cells


def scripted_cells(space: str, args, accels) -> list[dict]:
    """The scripted baselines of ``space`` in the group, labelled '<space> <name>'."""
    env, params = packhunt.make("group", action_space=space)
    cells = []
    for name in ["formation"] + (["constant:approach", "heuristic"] if space == "bio" else []):
        cells += timed(f"{space} {name}", lambda: results.labelled(
            evaluate_grid(env, params, get_policy(name, env), args.seed, args.episodes, accels),
            policy=name, mode="scripted", scenario="group", action_space=space))
    return cells


def table(cells, episodes: int, seed: int) -> str:
    caption = (f"Success rate in the group of 4, {episodes} episodes a cell (episode seed {seed}, the same episodes "
               "for every policy); columns: the enemy's a_max [m/s^2] (ours 0.3). `[lo, hi]`: Wilson 95% interval. "
               "Learned rows: each seed's `best.ckpt`.")
    return caption + "\n\n" + results.accel_table(cells, ("policy",), lambda c: (c["label"],))


def rebuild(path: Path, out: Path, seed: int) -> None:
    """``learned.*`` under ``out`` again from the cells of ``path`` (a learned.json) and its command; from the rows of
    a learned.json written before the cells were (a list, without outcomes or command), only ``learned.md``."""
    data = json.loads(path.read_text())
    if isinstance(data, list):  # each row's label from its run folder's name, as those rows were tabled
        rows = [dict(r, label=f"{Path(r['run']).name} seed {r['seed']} {r['mode']}") if r.get("run") else r for r in data]
        text = table(rows, rows[0]["episodes"], seed)
        atomic_write_text(out / "learned.md", text + "\n")
    else:
        text = table(data["cells"], data["episodes"], data["seed"])
        results.write_cells(out, data["cells"], data["command"], "learned", table=text, columns=COLUMNS,
                            meta=dict(episodes=data["episodes"], seed=data["seed"]))
    print(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="checkpoints/bio-eq40,checkpoints/original-eq40")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--accels", default="0.45:0.9:0.05",
                    help="enemy a_max [m/s^2]: A, A,B,... or start:stop:step (inclusive)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sampled", action="store_true", help="also the sampled policies")
    ap.add_argument("--no-scripted", action="store_true", help="skip the scripted baselines")
    ap.add_argument("--out", default="docs/learned")
    ap.add_argument("--from-json", default=None, help="only rebuild learned.md from this learned.json")
    args = ap.parse_args()
    if args.from_json:
        rebuild(Path(args.from_json), Path(args.out), args.seed)
        return
    accels = results.parse_values(args.accels, "--accels")
    modes = ("greedy", "sampled") if args.sampled else ("greedy",)
    cells, spaces_done = [], set()
    for folder in args.runs.split(","):
        cells += run_cells(folder, modes, args, accels)
        space = cells[-1]["action_space"]
        if space not in spaces_done and not args.no_scripted:
            spaces_done.add(space)
            cells += scripted_cells(space, args, accels)
    text = table(cells, args.episodes, args.seed)
    print("\n" + text)
    results.write_cells(args.out, cells, " ".join(["benchmarks/learned_sweep.py"] + sys.argv[1:]), "learned",
                        table=text, columns=COLUMNS, meta=dict(episodes=args.episodes, seed=args.seed))


if __name__ == "__main__":
    main()
