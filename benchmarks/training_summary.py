"""Summary of training runs from their own ``metrics.csv``: when each seed first reached a held-out target,
where the warm start ended, and the last chunk's training episodes.

    .venv/bin/python benchmarks/training_summary.py checkpoints/bio-eq40 checkpoints/original-eq40 [--target 0.97]

Wall-clock is the run's own (all its vmapped seeds share the machine); env-steps are per seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from packhunt.io import read_csv_rows


def summarize(folder: Path, target: float) -> list[str]:
    rows = read_csv_rows(folder / "metrics.csv")
    lines = []
    for seed in sorted({int(r["seed"]) for r in rows}):
        mine = [r for r in rows if int(r["seed"]) == seed]
        hit = next((r for r in mine if float(r["eval_success"]) >= target), None)
        clone = [r for r in mine if r["phase"] == "clone"]
        last = mine[-1]
        cells = [
            folder.name, str(seed),
            f"{int(hit['env_steps']) / 1e6:.2f}M / {float(hit['wall_s']) / 60:.1f} min ({hit['phase']})" if hit else "never",
            f"{float(clone[-1]['eval_success']):.1%}" if clone else "-",
            f"{max(float(r['eval_success']) for r in mine if r['eval_success'] == r['eval_success']):.1%}",
            f"{float(last['success_rate']):.1%} of {last['episodes']}",
            f"{int(last['env_steps']) / 1e6:.2f}M / {float(last['wall_s']) / 60:.1f} min",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--target", type=float, default=0.97)
    args = ap.parse_args()
    print(f"| run | seed | first held-out >= {args.target:.0%} (env-steps / wall-clock) | held-out after the warm start | "
          "best held-out | last chunk's training episodes | total |")
    print("|---|---:|---|---:|---:|---:|---|")
    for folder in args.runs:
        print("\n".join(summarize(Path(folder), args.target)))


if __name__ == "__main__":
    main()
