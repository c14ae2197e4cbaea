"""Where a training chunk's time goes, op by op: a ``jax.profiler`` trace of one compiled program, its XLA ops summed
by the part of the trainer they belong to (the named scopes of ``train/mappo.py`` and ``train/clone.py``).

    .venv/bin/python benchmarks/profile_chunk.py [--presets scratch,flagship,paper] [--seeds 1,4] [--json OUT]

For each preset and seed count it profiles one PPO chunk (``--updates`` updates; the `flagship` preset one DAgger
round instead, its PPO being a single chunk) and prints its ops' own time (nested ops' time taken off, summed over
threads) by part, and the ops that cost most. The trace's own overhead falls on programs of many small ops (the
rollout), so the wall-clock split is `benchmarks/train_throughput.py`'s: this finds the op to fix.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import tempfile
import time

import jax

from packhunt.assignments import parse_assignments
from packhunt.io import atomic_write_text
from packhunt.train.clone import Cloner
from packhunt.train.config import make_config, training_overrides
from packhunt.train.mappo import Trainer


def part_of(op_name: str) -> str:
    """The trainer's part an XLA op belongs to, from its ``op_name`` metadata (the jax call path)."""
    if "/rollout/" in op_name or op_name.endswith("/rollout"):
        if "Actor" in op_name:
            return "rollout/actor"
        return "rollout/critic" if "Critic" in op_name else "rollout/env"
    if "/gae" in op_name:
        return "gae"
    if "/update/" in op_name:
        if "/shuffle" in op_name:
            return "update/shuffle"
        if "/adam" in op_name:
            return "update/adam"
        return "update/backward" if "transpose(" in op_name else "update/forward"
    if "/clone_rollout" in op_name:
        return "clone/rollout"
    if "/clone_fit" in op_name:
        return "clone/fit"
    return "other"


def op_parts(hlo_text: str) -> dict[str, str]:
    """``{instruction name: part}`` of a compiled program's HLO text."""
    parts = {}
    for match in re.finditer(r"^\s*(?:ROOT )?%?([\w.\-]+) = .*?op_name=\"([^\"]*)\"", hlo_text, re.M):
        parts[match.group(1)] = part_of(match.group(2))
    return parts


def self_times(events: list[dict]) -> dict[str, float]:
    """Each complete event's own time [us] by name: its duration less that of the events nested in it (per thread)."""
    own = collections.Counter()
    by_thread = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X" and "dur" in e:
            by_thread[(e.get("pid"), e.get("tid"))].append(e)
    for evs in by_thread.values():
        evs.sort(key=lambda e: (e["ts"], -e["dur"]))
        stack: list[list] = []  # [end, name, own]
        for e in evs:
            while stack and e["ts"] >= stack[-1][0]:
                end, name, t = stack.pop()
                own[name] += t
            if stack:
                stack[-1][2] -= e["dur"]
            stack.append([e["ts"] + e["dur"], e["name"], e["dur"]])
        for _, name, t in stack:
            own[name] += t
    return own


def profile(compiled, *args) -> tuple[float, dict[str, float]]:
    """``(wall s, {part: op seconds})`` of one run of a compiled program (warmed once first)."""
    parts = op_parts(compiled.as_text())
    jax.block_until_ready(compiled(*args))
    with tempfile.TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        with jax.profiler.trace(folder, create_perfetto_trace=True):
            jax.block_until_ready(compiled(*args))
        wall = time.perf_counter() - t0
        trace = json.load(gzip.open(glob.glob(f"{folder}/**/*.trace.json.gz", recursive=True)[0]))
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    totals = collections.Counter()
    for name, t in self_times(events).items():
        if name in parts:
            totals[parts[name]] += t / 1e6
    return wall, dict(totals)


def top_ops(compiled, *args, n: int = 12) -> list[tuple[str, str, float]]:
    """The ``n`` XLA ops of a compiled program with the most own time in one traced run: ``(part, op, seconds)``."""
    parts = op_parts(compiled.as_text())
    jax.block_until_ready(compiled(*args))
    with tempfile.TemporaryDirectory() as folder:
        with jax.profiler.trace(folder, create_perfetto_trace=True):
            jax.block_until_ready(compiled(*args))
        trace = json.load(gzip.open(glob.glob(f"{folder}/**/*.trace.json.gz", recursive=True)[0]))
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    own = self_times(events)
    return [(parts[name], name, t / 1e6) for name, t in own.most_common() if name in parts][:n]


def measure(preset: str, seeds: int, updates: int, **overrides) -> dict:
    """One traced run of a preset's PPO chunk (the `flagship` preset: one DAgger round): the program's wall time
    (the trace's own overhead included), its ops' own time by part, and its top ops."""
    trainer = Trainer(make_config(preset, num_seeds=seeds, updates_per_chunk=updates, **overrides))
    runner = trainer.init(trainer.seed_keys())
    if preset == "flagship":  # its cost is the DAgger rounds
        cloner = Cloner(trainer)
        state = cloner.init(runner)
        compiled, args, program = cloner.round.lower(state).compile(), (state,), "one DAgger round"
    else:
        compiled, args, program = trainer.chunk.lower(runner).compile(), (runner,), f"one PPO chunk of {updates} updates"
    wall, parts = profile(compiled, *args)
    axis = getattr(getattr(trainer.config, "run", trainer.config), "seed_axis", "vmap")  # (flat configs; before: vmap alone)
    return dict(preset=preset, seeds=seeds, seed_axis=axis, program=program, wall_s=wall,
                parts=parts, top=top_ops(compiled, *args))


def report(row: dict) -> str:
    total = sum(row["parts"].values()) or 1.0
    split = ", ".join(f"{k} {v / total:.0%}" for k, v in sorted(row["parts"].items(), key=lambda kv: -kv[1]) if v / total >= 0.005)
    lines = [f"{row['preset']} seeds {row['seeds']} ({row['seed_axis']}): {row['program']}, traced in {row['wall_s']:.2f} s, "
             f"ops {total:.2f} s: {split}"]
    lines += [f"    {seconds * 1e3:8.1f} ms  {part:16s} {name}" for part, name, seconds in row["top"]]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="scratch,flagship,paper")
    ap.add_argument("--seeds", default="1,4")
    ap.add_argument("--updates", type=int, default=2, help="updates in the profiled PPO chunk")
    ap.add_argument("--param", action="append", default=[], help="NAME=VALUE training overrides (e.g. seed_axis=vmap)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    overrides = training_overrides(parse_assignments(args.param))
    print(f"jax {jax.__version__} | {jax.default_backend()} | CPUs {len(os.sched_getaffinity(0))}", flush=True)
    rows = []
    for preset in args.presets.split(","):
        for seeds in (int(s) for s in args.seeds.split(",")):
            rows.append(measure(preset, seeds, args.updates, **overrides))
            print(report(rows[-1]), flush=True)
    if args.json:
        atomic_write_text(args.json, json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
