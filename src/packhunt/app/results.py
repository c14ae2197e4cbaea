"""Result cells: one evaluation cell is a dict (:func:`packhunt.core.evaluate.grid_cells` labelled with the policy,
mode, scenario and action space); this module formats them, writes them (CSV, JSON, Markdown, a rich
table) and parses the value lists (``0.45``, ``0.45,0.6``, ``0.45:0.9:0.05``) that grids are made from.

The one place a cell becomes text: ``cli``, ``report``, ``sweep`` and the benchmarks all call it.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from packhunt.io import atomic_write_text
from packhunt.choices import ConfigError

CELL_COLUMNS = ("policy", "mode", "scenario", "groups", "uavs", "action_space", "enemy_max_accel", "accel_ratio", "episodes",
                "seed", "success_rate", "ci95_low", "ci95_high", "success", "exposed", "timeout", "running",
                "mean_time_s", "median_time_s")
OUTCOME_KEYS = ("success", "exposed", "timeout", "running")
UNCUT_WIDTH = 1000  # columns of a console that is not a terminal: wider than any table we print


# -- text of one cell -------------------------------------------------------------------------------
def pct(x) -> str:
    """A rate as a percentage with one decimal (``'-'`` for None)."""
    return "-" if x is None else f"{100 * x:.1f}%"


def interval(cell) -> str:
    """The cell's Wilson 95% interval, e.g. ``[97.9%, 99.4%]``."""
    return f"[{pct(cell['ci95'][0])}, {pct(cell['ci95'][1])}]"


def format_cell(cell) -> str:
    """Success and its interval, e.g. ``98.8% [97.9%, 99.4%]``: the one "success [CI]" format."""
    return f"{pct(cell['success_rate'])} {interval(cell)}"


def outcome_share(cell, outcome: str) -> str:
    """The share of the cell's episodes that ended in ``outcome`` ('exposed', 'timeout', ...)."""
    return pct(cell["outcomes"][outcome] / cell["episodes"])


def seconds(value) -> str:
    return "-" if value is None else f"{value:.1f}"


def swarm_size(cell) -> str:
    """The cell's groups with their UAVs, e.g. ``3 (12)``: the one count of the tables (groups of 4, then UAVs)."""
    return f"{cell['groups']} ({cell['uavs']})"


def cell_line(cell) -> str:
    """One line of a cell for a log, e.g. ``greedy, 3 groups = 12 UAVs, enemy a_max 0.6 m/s²: success 98.8% [...]``."""
    groups = f"{cell['groups']} group{'s' if cell['groups'] != 1 else ''} = {cell['uavs']} UAVs"
    return (f"{cell['mode']}, {groups}, enemy a_max {cell['enemy_max_accel']:g} m/s²: success {format_cell(cell)}, "
            f"mean t of successes {seconds(cell['mean_time_s'])} s")


# -- many cells ---------------------------------------------------------------------------------------
def flat_cell(cell) -> dict:
    """A cell as one CSV row of :data:`CELL_COLUMNS` (the interval and the outcome counts spread out)."""
    row = {k: cell.get(k) for k in CELL_COLUMNS}
    row["ci95_low"], row["ci95_high"] = cell["ci95"]
    for k in OUTCOME_KEYS:
        row[k] = cell["outcomes"][k]
    return row


TIME_NOTE = "groups (UAVs): groups of 4, and their UAVs in all; t: the time to intercept, over the successful episodes only"


def cells_markdown(cells) -> str:
    lines = ["| policy | mode | groups (UAVs) | enemy a_max [m/s²] | ratio to our a_max | success | 95% CI | exposed | "
             "timeout | mean t [s] of successes |",
             "|---|---|---:|---:|---:|---:|---|---:|---:|---:|"]
    for c in cells:
        lines.append(f"| {c['policy']} | {c['mode']} | {swarm_size(c)} | {c['enemy_max_accel']:.2f} | "
                     f"{c['accel_ratio']:.2f} | {pct(c['success_rate'])} | {interval(c)} | {outcome_share(c, 'exposed')} | "
                     f"{outcome_share(c, 'timeout')} | {seconds(c['mean_time_s'])} |")
    return "\n".join(lines) + "\n\n" + TIME_NOTE + ".\n"


def accel_table(cells, heads, row) -> str:
    """A Markdown table of one row per ``row(cell)`` (a tuple of texts, under the headers ``heads``) and one column
    per enemy a_max, in order of first appearance, each entry :func:`format_cell` ("-" where a row has no cell)."""
    accels = list(dict.fromkeys(c["enemy_max_accel"] for c in cells))
    lines = ["| " + " | ".join([*heads, *(f"{a:.2f}" for a in accels)]) + " |", "|" + "---|" * (len(heads) + len(accels))]
    for key in dict.fromkeys(row(c) for c in cells):
        mine = {c["enemy_max_accel"]: c for c in cells if row(c) == key}
        lines.append("| " + " | ".join([*key, *(format_cell(mine[a]) if a in mine else "-" for a in accels)]) + " |")
    return "\n".join(lines)


def labelled(cells, **labels) -> list[dict]:
    """Each cell with ``labels`` added, as ``packhunt eval`` labels the cells of
    :func:`packhunt.core.evaluate.evaluate_grid` (policy, mode, scenario, action_space, a checkpoint's file)."""
    return [dict(c, **labels) for c in cells]


def cells_csv(cells, columns=CELL_COLUMNS) -> str:
    """The cells as CSV text, one row a cell (:func:`flat_cell`), the ``columns`` in order (absent ones empty)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for c in cells:
        writer.writerow({**c, **flat_cell(c)})
    return buf.getvalue()


def write_cells(folder, cells, command: str, name: str = "eval", *, table: str | None = None,
                columns=CELL_COLUMNS, meta: dict | None = None, head: bool = True) -> None:
    """``NAME.csv``, ``NAME.json`` and ``NAME.md`` of the cells in ``folder``, each written atomically: the
    one writer of ``packhunt eval --out`` and the benchmarks.

    The CSV has a row a cell (``columns``: :data:`CELL_COLUMNS`, or more of the cells' labels); the JSON the
    command, ``meta`` (a benchmark's other facts) and the cells; the Markdown, with ``head``, the command and the
    checkpoints read, then ``table`` (default: :func:`cells_markdown`)."""
    folder = Path(folder)
    atomic_write_text(folder / f"{name}.csv", cells_csv(cells, columns))
    atomic_write_text(folder / f"{name}.json", json.dumps({"command": command, **(meta or {}), "cells": cells}, indent=1))
    read = sorted({c["checkpoint"] for c in cells if c.get("checkpoint")})
    top = f"`{command}`\n\n" + "".join(f"Checkpoint read: `{path}`\n\n" for path in read) if head else ""
    atomic_write_text(folder / f"{name}.md", top + (cells_markdown(cells) if table is None else table.rstrip() + "\n"))


def console(file=None) -> Console:
    """A rich console; when it does not write to a terminal (a pipe, a log file) tables keep their natural
    width instead of being cut to rich's default of 80 columns ("succ…")."""
    out = Console(file=file)
    if not out.is_terminal:
        out = Console(file=file, width=UNCUT_WIDTH, soft_wrap=True)
    return out


TABLE_COLUMNS = ("mode", "groups\n(UAVs)", "enemy a_max\n[m/s²]", "ratio to\nour a_max", "success", "95% CI", "exposed",
                 "timeout", "successes'\nmean t [s]", "successes'\nmedian t [s]")
"""The terminal table's headers, two lines at most (rich aligns them at the bottom): the times are over the
successful episodes only."""


def cells_table(cells, title: str) -> Table:
    table = Table(title=title, caption=TIME_NOTE)
    for col in TABLE_COLUMNS:
        table.add_column(escape(col), no_wrap=True)  # escaped: rich would read "[s]" as a style
    for c in cells:
        table.add_row(c["mode"], swarm_size(c), f"{c['enemy_max_accel']:g}", f"{c['accel_ratio']:.2f}",
                      pct(c["success_rate"]), interval(c), outcome_share(c, "exposed"), outcome_share(c, "timeout"),
                      seconds(c["mean_time_s"]), seconds(c["median_time_s"]))
    return table


def print_cells(cells, title: str, file=None) -> None:
    """The cells as a rich table on stdout (``file``), at full width when that is not a terminal."""
    console(file).print(cells_table(cells, title))


# -- value lists -----------------------------------------------------------------------------------
def parse_values(text: str, name: str, kind=float, low=None) -> list:
    """``"0.45"``, ``"0.45,0.6"`` or an inclusive range ``"0.45:0.9:0.05"`` as a list; :class:`ConfigError` if bad."""
    text = str(text).strip()
    try:
        values = _range_values(text, name) if ":" in text and kind is float else [kind(x) for x in text.split(",") if x.strip()]
    except ConfigError:  # a range whose numbers read but do not make one (ConfigError is a ValueError)
        raise
    except ValueError:
        what = "integers, e.g. 1,3,6" if kind is int else "numbers: A, A,B,... or START:STOP:STEP"
        raise ConfigError(f"{name} {text!r} is malformed; expected {what}") from None
    if not values or len(values) > 1000:
        raise ConfigError(f"{name} {text!r} gives {len(values)} values; allowed: 1 to 1000")
    if low is not None and min(values) < low:
        raise ConfigError(f"{name} {text!r} holds {min(values):g}, out of range; allowed: >= {low:g}")
    if kind is float and min(values) <= 0:
        raise ConfigError(f"{name} {text!r} holds {min(values):g}, out of range; allowed: > 0")
    return values


def _range_values(text: str, name: str) -> list[float]:
    start, stop, step = (float(x) for x in text.split(":"))
    if step <= 0 or stop < start:
        raise ConfigError(f"{name} {text!r} is out of range; allowed: START:STOP:STEP with STEP > 0 and STOP >= START")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    return [round(start + i * step, 10) for i in range(count)]
