"""Figure 17 from the shipped runs' own logs: success during training for both action spaces.

    .venv/bin/python benchmarks/figure17.py --runs checkpoints/bio-eq40,checkpoints/original-eq40 --out docs/figure17.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from packhunt.viz.training import plot_figure17


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="checkpoints/bio-eq40,checkpoints/original-eq40")
    ap.add_argument("--out", default="docs/figure17.png")
    ap.add_argument("--alpha", type=float, default=0.5)
    args = ap.parse_args()
    runs = {f"{Path(f).name} action space": Path(f) / "metrics.csv" for f in args.runs.split(",")}
    plot_figure17(runs, args.out, alpha=args.alpha)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
