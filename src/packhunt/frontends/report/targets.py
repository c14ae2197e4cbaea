"""The report's targets, met or missed with the margin: Table 3's bars, each row of Tables 4 and 5 against the paper's,
ours against the flagship and the bars beyond the paper; and the short keys of the policies in Tables 4 and 5."""

from __future__ import annotations

from packhunt.app.paper import PAPER_ACCELS
from packhunt.app.results import pct
from packhunt.app.targets import bar, margin as margin_points, meets
from packhunt.frontends.report.config import YOURS, ReportConfig


def _target(name: str, met: bool, margin: float, worst=None, worst_at=None, missed_at=(), **who) -> dict:
    """One target as report.json holds it: ``met``, the worst margin to its bar in points, the worst success
    (``worst``) and where it is (``worst_at``), the a_max it is missed at (``missed_at``), and ``who`` it is of."""
    return dict(dict.fromkeys(("table", "kind", "policy", "mode", "seed_index")), **who, name=name, met=bool(met),
                margin_points=100 * margin, worst=worst, worst_at=worst_at, missed_at=[float(a) for a in missed_at])


def verdict(t: dict) -> str:
    """A target as text: ``met (worst 97.4% at seed index 2, +0.4 points)``, ``missed by 4.7 points (worst 92.3% at
    seed index 1)``, ``missed by 12.9 points (below at 0.45, 0.5)``."""
    worst = [] if t["worst"] is None else [f"worst {pct(t['worst'])}" + (f" at {t['worst_at']}" if t["worst_at"] else "")]
    if t["met"]:
        margin = f"{t['margin_points']:+.1f} points" if worst else f"worst margin {t['margin_points']:+.1f} points"
        return f"met ({', '.join(worst + [margin])})"
    below = [f"below at {', '.join(f'{a:g}' for a in t['missed_at'])}"] if t["missed_at"] else []
    return f"missed by {-t['margin_points']:.1f} points" + (f" ({'; '.join(worst + below)})" if worst or below else "")


def _who(cell: dict, table: str) -> dict:
    return dict(table=table, policy=cell["policy"], mode=cell["mode"], seed_index=cell["seed_index"])


def seed_target(name: str, cells: list, floor: float, policy_named=False, **who) -> dict:
    """Every seed's cell at or above ``floor``; ``policy_named``: its worst names its checkpoint too."""
    worst = min(cells, key=lambda c: c["success_rate"])
    where = (f"`{worst['policy']}` " if policy_named else "") + f"seed index {worst['seed_index']}"
    rate = worst["success_rate"]
    return _target(name, rate >= floor, rate - floor, rate, where, **who)


def seed_meets_target(name: str, cells: list, paper_value: float, **who) -> dict:
    """Every seed's cell meets ``paper_value`` (:func:`packhunt.app.targets.meets`); the margin is the worst seed's
    upper interval end minus the bar."""
    worst = min(cells, key=lambda c: margin_points(c, paper_value))
    return _target(name, all(meets(c, paper_value) for c in cells), margin_points(worst, paper_value) / 100,
                   worst["success_rate"], f"seed index {worst['seed_index']}", **who)


def paper_target(name: str, cells: list, paper: dict, table: str) -> dict:
    """A row against the paper's: every cell meets it (the upper end of its Wilson 95% interval at or above the
    paper's value, a row of 100% as 99%: :func:`packhunt.app.targets.meets`); the margin is that upper end minus the
    bar at the worst a_max."""
    by = {round(c["enemy_max_accel"], 4): c for c in cells if round(c["enemy_max_accel"], 4) in paper}
    below = [a for a, c in sorted(by.items()) if not meets(c, paper[a])]
    margin = min(margin_points(c, paper[a]) for a, c in by.items()) / 100 if by else float("nan")
    return _target(name, not below, margin, missed_at=below, kind="paper", **_who(cells[0], table))


def iqm_target(name: str, rows: list, paper: dict, **who) -> dict:
    """The seeds' IQM (:mod:`.seeds` rows) at or above the paper's value at every a_max, with no margin (a row of
    100% as 99%)."""
    by = {round(r["enemy_max_accel"], 4): r["iqm"] for r in rows if round(r["enemy_max_accel"], 4) in paper}
    below = [a for a, v in sorted(by.items()) if v < bar(paper[a])]
    margin = min(v - bar(paper[a]) for a, v in by.items()) if by else float("nan")
    return _target(name, not below, margin, missed_at=below, kind="iqm", **who)


def iqm_floor_targets(rows: list, floors, **who) -> list[dict]:
    """Each ``(a_max, floor)`` of ``floors``: the seeds' IQM at those a_max at or above the floor."""
    by = {round(r["enemy_max_accel"], 4): r["iqm"] for r in rows}
    out = []
    for accels, floor in floors:
        have = [(by[round(a, 4)], a) for a in accels if round(a, 4) in by]
        if have:
            rate, at = min(have)
            where = f"at {accels[0]:g}" if len(accels) == 1 else f"at every a_max from {accels[0]:g} to {accels[-1]:g}"
            out.append(_target(f"IQM ≥ {floor:.0%} {where}", rate >= floor, rate - floor, rate, f"a_max {at:g}",
                               kind="aim", **who))
    return out


def iqm_flagship_target(rows: list, theirs: list, **who) -> dict:
    """The seeds' IQM at or above the flagship's cells (``theirs``) at every a_max."""
    gaps = [(r["enemy_max_accel"], r["iqm"] - f["success_rate"]) for r, f in zip(rows, theirs)]
    behind = [a for a, gap in gaps if gap < 0]
    return _target("IQM at or above the flagship (`flag`) in every row", not behind, min(g for _, g in gaps),
                   missed_at=behind, kind="flagship", **who)


# The bars beyond the paper for ours from scratch: (a_max the floor holds at, floor).
TABLE4_AIMS = ((PAPER_ACCELS, 0.90),)


TABLE5_AIMS = ((tuple(a for a in PAPER_ACCELS if a <= 0.75), 0.99), ((0.9,), 0.95))


SCRIPTED_KEYS = {"formation": "form", "formation-tuned": "tuned", "heuristic": "heur"}


def policy_key(label: str, cell: dict, cfg: ReportConfig, runs=()) -> str:
    """The short column key of a row of Tables 4 and 5, from who played its cells: ``bio0``, ``orig0``, ... (ours
    from scratch, by seed index), ``flag`` (the flagship), ``form``, ``tuned``, ``heur`` (the scripted policies),
    ``y1s0`` (your first run, seed index 0)."""
    policy, index = cell["policy"], cell["seed_index"]
    if cell["mode"] is None:
        return SCRIPTED_KEYS.get(policy, policy)
    if label.startswith(YOURS):
        return f"y{[r['path'] for r in runs].index(policy) + 1}s{index}"
    if policy == cfg.bio:
        return "flag"
    return {cfg.bio_scratch: "bio", cfg.original_scratch: "orig"}.get(policy, policy) + str(index)
