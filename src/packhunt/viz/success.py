"""Success-rate figures of the report: success against the acceleration ratio (Figures 18/19) and against the
swarm's size (the scale study). Arrays in, a PNG out; the report turns its result cells into these arrays."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from packhunt.io import atomic_path


class Curve(NamedTuple):
    """One policy's success against a swept value: ``x [n]`` and the rate with its Wilson 95% band, in [0, 1]."""

    x: np.ndarray
    rate: np.ndarray
    low: np.ndarray
    high: np.ndarray


def _save(fig, path) -> None:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def _percent_axis(ax, xlabel: str, title: str, legend_loc: str = "best") -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate [%] (band: Wilson 95%)")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(loc=legend_loc, fontsize=8)
    ax.set_title(title)


def plot_success_vs_ratio(curves: dict[str, Curve], paper_accels, paper_rates, path, title: str,
                          max_accel: float = 0.3) -> None:
    """Figures 18/19: each curve (``x`` the enemy's a_max [m/s²]) against the ratio to our ``max_accel``, with
    the paper's points dashed. Labels starting with "ours" are drawn solid, the baselines dotted."""
    fig = Figure(figsize=(7.5, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(np.asarray(paper_accels) / max_accel, 100 * np.asarray(paper_rates), "k--s", lw=2.2, ms=7, mfc="white",
            label="paper", zorder=5)
    for i, (label, curve) in enumerate(curves.items()):
        ratio = np.asarray(curve.x) / max_accel
        style = "-o" if label.startswith("ours") else ":^"
        ax.plot(ratio, 100 * np.asarray(curve.rate), style, color=f"C{i}", lw=1.6, ms=4, label=label)
        ax.fill_between(ratio, 100 * np.asarray(curve.low), 100 * np.asarray(curve.high), color=f"C{i}", alpha=0.18, lw=0)
    _percent_axis(ax, "acceleration ratio a_max^enemy / a_max (ours 0.3 m/s²)", title, legend_loc="lower left")
    _save(fig, path)


def plot_scale(curves: dict[float, Curve], uavs, ns_per_uav_step, path) -> None:
    """The scale study: success against the swarm's size [UAVs] per enemy a_max (``curves``' keys, m/s²), and
    the evaluation's cost per UAV-step against the size."""
    fig = Figure(figsize=(11, 4.2))
    FigureCanvasAgg(fig)
    ax, ax_cost = fig.subplots(1, 2)
    for i, (accel, curve) in enumerate(curves.items()):
        ax.plot(curve.x, 100 * np.asarray(curve.rate), "-o", color=f"C{i}", label=f"a_max^enemy {accel:g} m/s²")
        ax.fill_between(curve.x, 100 * np.asarray(curve.low), 100 * np.asarray(curve.high), color=f"C{i}", alpha=0.18)
    _percent_axis(ax, "swarm size [UAVs] (groups of 4)", "swarm success vs size (policy trained on 4)")
    ax_cost.plot(uavs, ns_per_uav_step, "-o", color="k")
    ax_cost.set_xlabel("swarm size [UAVs]")
    ax_cost.set_ylabel("evaluation cost [ns per UAV-step]")
    ax_cost.set_ylim(0, 1.15 * max(ns_per_uav_step))
    ax_cost.grid(alpha=0.3)
    ax_cost.set_title("cost per UAV-step (all cells of a size, one program)")
    _save(fig, path)
