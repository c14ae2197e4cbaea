"""Figures 17-19 and the scale study's figure: the report's cells (and the training episodes) as arrays for
:mod:`packhunt.viz`."""

from __future__ import annotations

import numpy as np

from packhunt.viz.success import Curve, plot_scale, plot_success_vs_ratio
from packhunt.viz.training import episode_outcomes, success_per_block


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
