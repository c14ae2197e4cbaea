"""Tally the XLA compiles of a run logged with ``JAX_LOG_COMPILES=1`` (its stderr): how many, how long, and by
program, counting those over ``--over`` seconds apart (docs/performance.md's compile figures).

    JAX_LOG_COMPILES=1 packhunt reproduce --out DIR 2> DIR.err
    .venv/bin/python benchmarks/compile_log.py DIR.err
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict
from pathlib import Path

COMPILE = re.compile(r"Finished XLA compilation of (\S+) in ([0-9.]+) s")
LOWER = re.compile(r"Finished jaxpr to MLIR module conversion (\S+) in ([0-9.]+) s")


def tally(text: str, over: float = 1.0) -> dict:
    """``{compiles, compile_s, over, over_count, over_s, lowering_s, by_program: {name: [count, s]}}`` of a log."""
    compiles = [(name, float(s)) for name, s in COMPILE.findall(text)]
    long = [(name, s) for name, s in compiles if s > over]
    by_program: dict[str, list] = defaultdict(lambda: [0, 0.0])
    for name, s in long:
        by_program[name][0] += 1
        by_program[name][1] += s
    return dict(compiles=len(compiles), compile_s=sum(s for _, s in compiles), over=over, over_count=len(long),
                over_s=sum(s for _, s in long), lowering_s=sum(float(s) for _, s in LOWER.findall(text)),
                by_program=dict(sorted(by_program.items(), key=lambda kv: -kv[1][1])))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, help="the run's stderr, logged with JAX_LOG_COMPILES=1")
    ap.add_argument("--over", type=float, default=1.0, help="seconds above which a compile is counted apart")
    args = ap.parse_args(argv)
    try:
        text = args.log.read_text()
    except OSError as err:
        print(f"compile_log: cannot read the log: {err}", file=sys.stderr)
        return 2
    t = tally(text, args.over)
    print(f"{t['compiles']} compiles, {t['compile_s']:.1f} s; {t['over_count']} over {t['over']:g} s, "
          f"{t['over_s']:.1f} s; lowering {t['lowering_s']:.1f} s")
    for name, (count, s) in t["by_program"].items():
        print(f"  {name}: {count}, {s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
