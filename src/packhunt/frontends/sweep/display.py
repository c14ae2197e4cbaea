"""What a sweep prints: a line as each run ends, and the table of every run at the end."""

from __future__ import annotations

from rich.table import Table

from packhunt.app import results


def progress_line(name, k, n, result, error, info) -> str:
    """Run ``name``, the ``k``-th of ``n`` to end: its env-steps, attempts, wall-clock and cells, or its error."""
    tries = info.get("attempts", 1)
    where = f" on {info['host']}" if info.get("host") else ""
    if result is None:
        return f"[{k}/{n}] {name}: FAILED after {tries} attempt(s){where}: {error}"
    cells = ", ".join(f"{c['mode'][0]}{c['groups']}@{c['enemy_max_accel']:g} {c['success_rate']:.0%}" for c in result["cells"])
    return f"[{k}/{n}] {name}: {result['env_steps']} env-steps, {tries} attempt(s), {info.get('wall_s', 0):.0f} s{where}; {cells}"


def print_table(summary: dict, file=None) -> None:
    """The sweep's results: one row a run, one success column per evaluation cell (full width in a log file)."""
    names = list(summary["info"])
    cols = []
    for result in summary["runs"].values():
        for c in result["cells"]:
            key = (c["mode"], c["groups"], c["enemy_max_accel"])
            if key not in cols:
                cols.append(key)
    table = Table(title=f"sweep: {len(summary['runs'])} of {len(names)} runs done")
    for col in ("run", "env-steps", "attempts", "wall s", "held-out"):
        table.add_column(col)
    for mode, g, a in cols:
        table.add_column(f"{mode} {g}g a={a:g}")
    for name in names:
        info = summary["info"][name]
        wall = "done before" if info.get("skipped") else f"{info.get('wall_s', 0):.0f}"
        if name not in summary["runs"]:
            table.add_row(name, "-", str(info.get("attempts", "-")), wall, "FAILED", *["-"] * len(cols))
            continue
        r = summary["runs"][name]
        by = {(c["mode"], c["groups"], c["enemy_max_accel"]): c["success_rate"] for c in r["cells"]}
        held = "-" if r["best_eval_success"] is None else f"{r['best_eval_success']:.0%}"
        table.add_row(name, str(r["env_steps"]), str(info.get("attempts", "-")), wall, held,
                      *[f"{by[k]:.1%}" if k in by else "-" for k in cols])
    results.console(file).print(table)
