"""Train the shipped runs from scratch and stack them (issue 22): each seed of ``--space`` its own resumable run of
``--preset`` (``packhunt train --resume``, one after another), then their best policies stacked into ``--out``.

    .venv/bin/python benchmarks/ship_scratch.py --space bio --seeds 0,1,2      # make scratch-runs SPACE=bio

A seed whose run finished is not trained again (its run folder is resumed, and a finished run has nothing left), so
the command can be stopped and rerun. ``--out`` gets ``best.ckpt`` (the seeds' ``best.ckpt`` stacked in seed order,
:func:`packhunt.train.checkpoint.stack_seeds`), ``metrics.csv`` and ``episodes.csv`` (the runs' rows, one header,
seed order) and ``COMMAND.md`` (the commands, and each run's wall-clock), each file written atomically once every seed
has finished.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from packhunt.io import atomic_write_text, read_csv_rows
from packhunt.train import checkpoint
from packhunt.train.runner import EPISODE_FIELDS, EPISODES, METRIC_FIELDS, METRICS, MetricsCsv


def train_command(preset: str, space: str, seed: int, folder: Path, params: list[str]) -> list[str]:
    return ([str(Path(sys.executable).parent / "packhunt"), "train", "--preset", preset, "--action-space", space,
             "--seed", str(seed), "--out", str(folder), "--no-progress"]
            + (["--resume"] if checkpoint.list_checkpoints(folder) else [])
            + [f"--param={p}" for p in params])


def lead(preset: str, params: list[str]) -> str:
    """COMMAND.md's first sentence: how the seeds learned (from fresh networks, or on from another run's, W13)."""
    start = [p.split("=", 1)[1] for p in params if p.startswith("warm_start.checkpoint=")]
    how = (f"each seed going on from the same seed of `{start[-1]}` (`warm_start.checkpoint`, decision W13)" if start
           else "from fresh networks")
    return (f"Learned from the reward alone (`--preset {preset}`, `teacher=none`), {how}: no demonstrations and no "
            "scripted policy anywhere in training.")


def joined_rows(folders: list[Path], name: str) -> list[dict]:
    return [row for folder in folders for row in read_csv_rows(folder / name)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--space", choices=("bio", "original"), required=True)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--preset", default="scratch")
    ap.add_argument("--runs", default="runs", help="folder of the seeds' run folders (not committed)")
    ap.add_argument("--out", default=None, help="default: checkpoints/<space>-<preset>")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="passed on to each run")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    out = Path(args.out or f"checkpoints/{args.space}-{args.preset}")
    folders = [Path(args.runs) / f"{args.space}-{args.preset}-s{seed}" for seed in seeds]
    commands = []
    for seed, folder in zip(seeds, folders):
        command = train_command(args.preset, args.space, seed, folder, args.param)
        print("$ " + " ".join(["packhunt"] + command[1:]), flush=True)
        commands.append(" ".join(["packhunt"] + [w for w in command[1:] if w != "--resume"]))  # the run, not the resume
        subprocess.run(command, check=True)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint.stack_seeds([folder / checkpoint.BEST for folder in folders], out / checkpoint.BEST)
    MetricsCsv(out / METRICS, [], METRIC_FIELDS).add(joined_rows(folders, METRICS))
    MetricsCsv(out / EPISODES, [], EPISODE_FIELDS).add(joined_rows(folders, EPISODES))
    walls = [float(read_csv_rows(folder / METRICS)[-1]["wall_s"]) for folder in folders]
    lines = [f"# {out}", "", lead(args.preset, args.param) + " Each seed trained alone, one after another, then "
             "stacked, by", "",
             "```sh", f".venv/bin/python benchmarks/ship_scratch.py --space {args.space} --seeds {args.seeds} "
             f"--preset {args.preset}" + "".join(f" --param {p}" for p in args.param), "```", "", "which ran:", "", "```sh", *commands, "```", "",
             "(each a resumable run: with `--resume` the same command goes on from its last checkpoint, where it was "
             "stopped)", "",
             "Each run's wall-clock (its `metrics.csv`, held-out evaluations and curriculum checks included): "
             + ", ".join(f"seed {s}: {w / 60:.1f} min" for s, w in zip(seeds, walls)) + ".", "",
             "- `best.ckpt`: the seeds' `best.ckpt`, seed index i = seed i (its header's `best_chunk`, `seed_wall_s`).",
             "- `metrics.csv`, `episodes.csv`: the runs' rows, one header, in seed order (`episodes.csv` holds every "
             "finished training episode of the groups, in order: Figure 17).", ""]
    atomic_write_text(out / "COMMAND.md", "\n".join(lines))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
