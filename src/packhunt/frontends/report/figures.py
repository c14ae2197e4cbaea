"""Figures 17-19 and the scale study's figure: the report's cells (and the training episodes) as arrays for
:mod:`packhunt.viz`."""

from __future__ import annotations

import numpy as np

from packhunt.viz.success import Curve, plot_scale, plot_success_vs_ratio
from packhunt.app.targets import iqm
from packhunt.viz.training import episode_outcomes, heldout_curves, success_per_block


def _curve(cells, x_key: str = "enemy_max_accel") -> Curve:
    return Curve(np.asarray([c[x_key] for c in cells]), np.asarray([c["success_rate"] for c in cells]),
                 np.asarray([c["ci95"][0] for c in cells]), np.asarray([c["ci95"][1] for c in cells]))


def plot_table_figure(curves: dict, paper: dict, path, title: str) -> None:
    """Figure 18 or 19 from a table's cells ``{label: [cells]}`` and the paper's ``{a_max: rate}``."""
    accels = sorted(paper)
    plot_success_vs_ratio({label: _curve(cells) for label, cells in curves.items()}, accels,
                          [paper[a] for a in accels], path, title)


def plot_scale_figure(rows, path) -> None:
    """The scale study's figure from its rows: success per enemy a_max against the size, and the cost."""
    curves = {a: _curve([r for r in rows if r["enemy_max_accel"] == a], "uavs")
              for a in sorted({r["enemy_max_accel"] for r in rows})}
    per_size = {r["uavs"]: r["ns_per_uav_step"] for r in rows}
    plot_scale(curves, list(per_size), list(per_size.values()), path)


def figure17_heldout_facts(metrics: dict, accel: float = 0.45) -> dict:
    """The paper's two facts (the bio-inspired space slower early, higher at the end) on Figure 17's held-out curves:
    for each space (``metrics``: label -> metrics.csv), each seed's mean held-out success at ``accel`` (the group,
    the evaluation's mode) over the first and the last quarter of its training episodes, and their IQM across the
    seeds (:func:`packhunt.app.targets.iqm`); None for a space whose runs logged no held-out cells."""
    out = {"early": {}, "end": {}, "per_seed": {}, "episodes": {}, "accel": accel}
    for label, csv_path in metrics.items():
        key = "bio" if label.startswith("bio") else "original"
        curves = [c for c in heldout_curves(csv_path, "group", accel).values() if len(c["episodes"])]
        if not curves:
            out["early"][key] = out["end"][key] = None
            continue
        early = [float(np.mean(c["success"][c["episodes"] <= c["episodes"][-1] / 4] if np.any(
            c["episodes"] <= c["episodes"][-1] / 4) else c["success"][:1])) for c in curves]
        end = [float(np.mean(c["success"][c["episodes"] >= 3 * c["episodes"][-1] / 4])) for c in curves]
        out["per_seed"][key] = dict(early=early, end=end)
        out["early"][key], out["end"][key] = iqm(early)["iqm"], iqm(end)["iqm"]
        out["episodes"][key] = [int(c["episodes"][-1]) for c in curves]
    return out


def figure17_facts(runs, block: int = 100) -> dict:
    """The paper's two facts on Figure 17's curves: the success per ``block`` training episodes over the first and
    the last quarter of each seed's blocks, averaged over the seeds, for each space; and the episodes per seed."""
    early, end, episodes = {}, {}, {}
    for label, csv_path in runs.items():
        key = "bio" if label.startswith("bio") else "original"
        per_seed = [success_per_block(o, block) for o in episode_outcomes(csv_path).values()]
        quarter = [max(1, len(r) // 4) for r in per_seed]
        early[key] = float(np.mean([r[:q].mean() for r, q in zip(per_seed, quarter)]))
        end[key] = float(np.mean([r[-q:].mean() for r, q in zip(per_seed, quarter)]))
        episodes[key] = [len(r) * block for r in per_seed]
    return dict(early=early, end=end, episodes=episodes, block=block)
