"""Every ``success_rate`` and ``ci95`` of two ``report.json`` files, cell by cell: the check that a change moved no
number of the report.

    benchmarks/report_invariant.py OLD.json NEW.json
    benchmarks/report_invariant.py --allow-new-keys OLD.json NEW.json   # cells added or dropped listed, not failed

A cell is keyed by its table, the policy (its checkpoint path as the report was given it, or the scripted policy's
name), the mode (sampled or greedy; none for a scripted policy), the seed index, the swarm's groups and the enemy's
a_max. A report.json that has the flat list ``cells`` is read from it; an older one from its tables, each row's policy
named from its label and the report's config. Prints the number of cells compared and every difference, and exits 1
if any value differs, if a key is in one file only, or if one file gives a key two values. With ``--allow-new-keys``
the keys found in one file only (new seeds, new rows) are listed apart and do not fail it: only a changed value, or a
key given two values, does. Timings are not compared.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

KEYS = ("table", "policy", "mode", "seed_index", "groups", "enemy_max_accel")
VALUES = ("success_rate", "ci95")

# The row labels of report.json's tables (packhunt.frontends.report) and who they name.
MODE = re.compile(r"^(.*) \[(sampled|greedy)\]$")
OURS = re.compile(r"^ours: from scratch, (bio-inspired|original) space, seed index (\d+)$")
FLAGSHIP = "flagship (stacked, group + swarm states, a_max spread)"
SCRIPTED = {"scripted formation (the teacher)": "formation",
            "scripted formation-tuned (its gains for fast enemies)": "formation-tuned"}
STAGES = {"its run at the end of the warm start (DAgger)": "clone.ckpt", "its run at the end (after PPO)": "final.ckpt"}


def who(label: str, report: dict) -> tuple:
    """``(policy, mode, seed_index)`` of a row label of Tables 4 and 5, the off-table cells or the flagship run's
    stages (a learned row without a mode is greedy)."""
    cfg = report["config"]
    match = MODE.match(label)
    base, mode = (match.group(1), match.group(2)) if match else (label, "greedy")
    if not match and (base in SCRIPTED or base.startswith("scripted ")):
        return SCRIPTED.get(base, base.removeprefix("scripted ")), None, None
    ours = OURS.match(base)
    if ours:
        return cfg["bio_scratch" if ours.group(1) == "bio-inspired" else "original_scratch"], mode, int(ours.group(2))
    if base == FLAGSHIP:
        return cfg["bio"], mode, 0
    if base in STAGES:
        return str(Path(cfg["bio"]) / STAGES[base]), mode, 0
    for run in report.get("runs", ()):
        for index, name in run["labels"].items():
            if name == base:
                return run["path"], mode, int(index)
    raise ValueError(f"a row label this script does not know: {label!r}")


def table_cells(report: dict) -> list[dict]:
    """The cells of a report.json read from its tables (what a report without ``cells`` holds), keyed as ``cells``."""
    cfg, out = report["config"], []

    def add(table, policy, mode, seed_index, cells):
        out.extend(dict(table=table, policy=policy, mode=mode, seed_index=seed_index, groups=c["groups"],
                        enemy_max_accel=c["enemy_max_accel"], success_rate=c["success_rate"], ci95=c["ci95"])
                   for c in cells)

    for row in report["table3"]:
        for fresh, sampled in zip(row["fresh"], row["sampled"]):
            add("table3", row["folder"], "greedy", fresh["seed_index"], [fresh])
            add("table3", row["folder"], "sampled", fresh["seed_index"], [sampled])
        for index, cells in enumerate(row.get("harder") or ()):
            add("table3_harder", row["folder"], "sampled", index, cells)
    for table in ("table4", "table5", "off_table"):
        for label, cells in report.get(table, {}).items():
            add(table, *who(label, report), cells)
    for scenario, rows in report.get("beyond_teacher", {}).items():
        for label, cells in rows.items():
            add(f"beyond_teacher/{scenario}", *who(label, report), cells)
    for label, cells in report.get("backups", {}).items():
        add(f"backups/{label}", cfg["bio"], "greedy", 0, cells)
    add("scale", cfg["bio"], "greedy", 0, report.get("scale", ()))
    return out


def key_of(cell: dict) -> tuple:
    return tuple(round(cell[k], 4) if k == "enemy_max_accel" else cell[k] for k in KEYS)


def key_text(key: tuple) -> str:
    table, policy, mode, seed_index, groups, accel = key
    return (f"{table} | {policy} | {mode or 'scripted'} | seed index {'-' if seed_index is None else seed_index} | "
            f"groups {groups} | a_max {accel:g}")


def keyed(report: dict, name: str, problems: list[str]) -> dict:
    """``{key: (success_rate, ci95)}`` of a report (its ``cells``, else its tables); a key given two values goes to
    ``problems``."""
    out = {}
    for cell in report["cells"] if "cells" in report else table_cells(report):
        key, value = key_of(cell), tuple([cell["success_rate"], tuple(cell["ci95"])])
        if out.get(key, value) != value:
            problems.append(f"{name} gives {key_text(key)} two values: {out[key]} and {value}")
        out[key] = value
    return out


def compare(old: dict, new: dict, allow_new_keys: bool = False) -> tuple[int, list[str], list[str]]:
    """``(cells compared, every difference, the keys in one file only)`` of two report.json dicts; the keys in one
    file only are differences too unless ``allow_new_keys``."""
    problems = []
    a, b = keyed(old, "OLD", problems), keyed(new, "NEW", problems)
    alone = [f"only in OLD: {key_text(k)}" for k in a if k not in b] + [f"only in NEW: {key_text(k)}" for k in b if k not in a]
    if not allow_new_keys:
        problems += alone
    both = [k for k in a if k in b]
    for k in both:
        for name, x, y in zip(VALUES, a[k], b[k]):
            if x != y:
                problems.append(f"{key_text(k)}: {name} {list(x) if name == 'ci95' else x} -> "
                                f"{list(y) if name == 'ci95' else y}")
    return len(both), problems, alone if allow_new_keys else []


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path, help="the report.json before")
    parser.add_argument("new", type=Path, help="the report.json after")
    parser.add_argument("--allow-new-keys", action="store_true",
                        help="list the cells found in one file only apart; fail only on a changed value")
    args = parser.parse_args(argv)
    try:
        old, new = (json.loads(p.read_text()) for p in (args.old, args.new))
    except (OSError, json.JSONDecodeError) as e:  # a missing file, or one that is not JSON
        print(f"report_invariant: cannot read a report.json: {e}", file=sys.stderr)
        return 2
    try:
        count, problems, alone = compare(old, new, args.allow_new_keys)
    except (KeyError, ValueError) as e:
        print(f"report_invariant: cannot read the cells: {e}", file=sys.stderr)
        return 2
    tables = {}
    for k in keyed(new, "NEW", []):
        tables[k[0]] = tables.get(k[0], 0) + 1
    print(f"compared {count} cells (success_rate and ci95); NEW by table: "
          + ", ".join(f"{t} {n}" for t, n in tables.items()))
    for line in alone:
        print(line)
    if alone:
        print(f"{len(alone)} key(s) in one file only (--allow-new-keys: listed, not failed)")
    for line in problems:
        print(line)
    print(f"{len(problems)} changed value(s)" if problems and args.allow_new_keys else
          f"{len(problems)} difference(s)" if problems else "no changed value" if args.allow_new_keys else "no difference")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
