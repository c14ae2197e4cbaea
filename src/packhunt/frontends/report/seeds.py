"""The seeds of a recipe taken together: each row's interquartile mean across the seeds of ours from scratch, its
stratified bootstrap 95% interval and the worst seed (:func:`packhunt.app.targets.iqm`), in Tables 3, 4 and 5."""

from __future__ import annotations

from packhunt.app.targets import iqm
from packhunt.frontends.report.config import SCRATCH, mode_label, ours_label
from packhunt.params import ACTION_SPACES


def ours_by_seed(curves: dict, space: str, mode: str) -> list[list[dict]]:
    """The cells of every seed of ours from scratch in ``space`` and ``mode`` (a table's ``{label: cells}``), in seed
    order: ``[seed][a_max]``."""
    out = []
    while mode_label(ours_label(space, len(out)), mode) in curves:
        out.append(curves[mode_label(ours_label(space, len(out)), mode)])
    return out


def aggregate(per_seed: list[list[dict]]) -> list[dict]:
    """One row a_max of the seeds' cells ``[seed][a_max]``: its a_max, each seed's success (``values``), their IQM and
    its interval, the worst seed's success and index (``worst``, ``worst_seed``)."""
    rows = []
    for at in zip(*per_seed):
        values = [c["success_rate"] for c in at]
        worst = min(range(len(values)), key=values.__getitem__)
        rows.append(dict(enemy_max_accel=float(at[0]["enemy_max_accel"]), values=values, **iqm(values),
                         worst_seed=at[worst]["seed_index"]))
    return rows


def seed_aggregates(data: dict, modes) -> dict:
    """``{table: {space: {mode: rows}}}`` of :func:`aggregate` for Tables 4 and 5 and Table 3 (at 0.45) of ``data``,
    where ours from scratch has seeds."""
    out = {}
    for table in ("table4", "table5"):
        out[table] = {space: {mode: aggregate(ours_by_seed(data[table], space, mode)) for mode in modes}
                      for space in ACTION_SPACES if ours_by_seed(data[table], space, modes[0])}
    out["table3"] = {}
    for row in (r for r in data["table3"] if r["recipe"] == SCRATCH):
        out["table3"][row["space"]] = {mode: aggregate([[c] for c in row["sampled" if mode == "sampled" else "fresh"]])
                                       for mode in modes}
    return out
