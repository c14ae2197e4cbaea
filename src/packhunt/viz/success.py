"""Success-rate figures of the report: success against the acceleration ratio (Figures 18/19) and against the
swarm's size (the scale study). Arrays in, a PNG out; the report turns its result cells into these arrays.

Each series gets its own colour, marker and line style from one fixed cycle (:func:`series_style`), so up to ten
series stay apart in grey print too; the paper's series is black, thick and dashed with hollow squares, a look no
series of the cycle has. Legends sit outside the axes (below them), never over a curve."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from packhunt.io import atomic_path

# One fixed cycle of series looks: tab10's colours (black is the paper's), eleven markers, four line styles (the
# paper's dashed "--" left out, so no series looks like the paper's).
SERIES_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                 "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
SERIES_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "*", "h")
SERIES_LINESTYLES = ("-", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))
PAPER_STYLE = dict(color="black", linestyle="--", marker="s", lw=2.4, ms=8, mfc="white", mew=1.8, zorder=6)


def series_style(i: int) -> dict:
    """Colour, marker and line style of the ``i``-th series: any two of the first ten differ in colour and marker,
    any two of the first twenty in at least two of the three."""
    return dict(color=SERIES_COLORS[i % len(SERIES_COLORS)], marker=SERIES_MARKERS[i % len(SERIES_MARKERS)],
                linestyle=SERIES_LINESTYLES[i % len(SERIES_LINESTYLES)])


class Curve(NamedTuple):
    """One policy's success against a swept value: ``x [n]`` and the rate with its Wilson 95% band, in [0, 1]."""

    x: np.ndarray
    rate: np.ndarray
    low: np.ndarray
    high: np.ndarray


def new_figure(width: float, height: float, dpi: float = 100) -> Figure:
    """A figure on the Agg canvas whose constrained layout keeps room for a legend outside the axes."""
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def legend_below(fig, *, fontsize: float = 9, max_rows: int = 5, axes_height: float | None = None):
    """A legend of the figure's labelled artists under its axes (outside them): in as few columns as keep it to
    ``max_rows`` rows, fewer where those would be wider than the figure. With ``axes_height`` [in], the figure's
    height becomes that plus the legend's rows, so the axes keep their size."""
    handles, labels = _labelled_artists(fig)
    if not handles:
        return None
    renderer = fig.canvas.get_renderer()
    for ncol in range(max(1, -(-len(handles) // max_rows)), 0, -1):
        legend = fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=fontsize, frameon=False,
                            handlelength=3.2)
        if ncol == 1 or legend.get_window_extent(renderer).width <= 0.98 * fig.bbox.width:
            break
        legend.remove()
    if axes_height is not None:
        rows = -(-len(handles) // ncol)
        fig.set_figheight(axes_height + 0.3 + rows * fontsize * 1.45 / 72)
    return legend


def _labelled_artists(fig) -> tuple[list, list]:
    """Every axis's labelled artists of ``fig``, each label once, in drawing order."""
    handles, labels = [], []
    for ax in fig.axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    return handles, labels


def save_figure(fig, path, dpi: int = 110) -> Figure:
    """Write ``fig`` as a PNG at ``path`` atomically and return it (for a test to read its artists)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return fig


def _percent_axis(ax, xlabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate [%] (band: Wilson 95%)")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.set_title(title)


def _plot_curve(ax, x, curve: Curve, label: str, style: dict) -> None:
    """The rate in percent against ``x`` with its band, in ``style``."""
    ax.plot(x, 100 * np.asarray(curve.rate), lw=1.6, ms=5, label=label, **style)
    ax.fill_between(x, 100 * np.asarray(curve.low), 100 * np.asarray(curve.high), color=style["color"], alpha=0.12,
                    lw=0)


def plot_success_vs_ratio(curves: dict[str, Curve], paper_accels, paper_rates, path, title: str,
                          max_accel: float = 0.3) -> Figure:
    """Figures 18/19: each curve (``x`` the enemy's a_max [m/s²]) against the ratio to our ``max_accel``, in the
    styles of :func:`series_style`, with the paper's points black and dashed. Returns the saved figure."""
    fig = new_figure(9.0, 5.0)
    ax = fig.subplots()
    ax.plot(np.asarray(paper_accels) / max_accel, 100 * np.asarray(paper_rates), label="paper", **PAPER_STYLE)
    for i, (label, curve) in enumerate(curves.items()):
        _plot_curve(ax, np.asarray(curve.x) / max_accel, curve, label, series_style(i))
    _percent_axis(ax, f"acceleration ratio a_max^enemy / a_max (ours {max_accel:g} m/s²)", title)
    legend_below(fig, axes_height=5.0)
    return save_figure(fig, path)


def plot_scale(curves: dict[float, Curve], uavs, ns_per_uav_step, path) -> Figure:
    """The scale study: success against the swarm's size [UAVs] per enemy a_max (``curves``' keys, m/s²), and
    the evaluation's cost per UAV-step against the size. Returns the saved figure."""
    fig = new_figure(11.0, 4.8)
    ax, ax_cost = fig.subplots(1, 2)
    for i, (accel, curve) in enumerate(curves.items()):
        _plot_curve(ax, curve.x, curve, f"a_max^enemy {accel:g} m/s²", series_style(i))
    _percent_axis(ax, "swarm size [UAVs] (groups of 4)", "swarm success vs size (policy trained on 4)")
    ax_cost.plot(uavs, ns_per_uav_step, "-o", color="k")
    ax_cost.set_xlabel("swarm size [UAVs]")
    ax_cost.set_ylabel("evaluation cost [ns per UAV-step]")
    ax_cost.set_ylim(0, 1.15 * max(ns_per_uav_step))
    ax_cost.grid(alpha=0.3)
    ax_cost.set_title("cost per UAV-step (all cells of a size, one program)")
    legend_below(fig, axes_height=4.4)
    return save_figure(fig, path)
