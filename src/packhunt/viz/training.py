"""Training curves: success rate per chunk against env-steps and wall-clock, raw and low-pass filtered
(the paper's Figure 17 smooths with a first-order low-pass filter)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from packhunt.io import atomic_path


def low_pass(values, alpha: float = 0.9):
    """First-order low-pass filter ``y_t = alpha y_{t-1} + (1 - alpha) x_t``, NaN-tolerant, started at x_0."""
    out, y = [], None
    for x in values:
        if x == x:
            y = x if y is None else alpha * y + (1 - alpha) * x
        out.append(np.nan if y is None else y)
    return np.asarray(out)


def read_metrics(path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.asarray([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}


def plot_training_curves(runs: dict[str, str | Path], path, alpha: float = 0.9, title: str | None = None) -> None:
    """``runs``: label -> metrics.csv. Panels: success vs env-steps, success vs wall-clock, and the mean
    episode return (eq. 48, unscaled) vs env-steps, which shows learning before any success does."""
    fig = Figure(figsize=(15, 4.2))
    FigureCanvasAgg(fig)
    ax_steps, ax_wall, ax_return = fig.subplots(1, 3)
    for i, (label, csv_path) in enumerate(runs.items()):
        m = read_metrics(csv_path)
        if not m:
            continue
        color = f"C{i}"
        for seed in np.unique(m["seed"]):
            sel = m["seed"] == seed
            rate = 100 * m["success_rate"][sel]
            name = label if len(np.unique(m["seed"])) == 1 else f"{label} (seed {int(seed)})"
            for ax, x in ((ax_steps, m["env_steps"][sel] / 1e6), (ax_wall, m["wall_s"][sel] / 60)):
                ax.plot(x, rate, color=color, alpha=0.25, lw=1)
                ax.plot(x, low_pass(rate, alpha), color=color, lw=2, label=name)
            if "mean_return" in m:
                ax_return.plot(m["env_steps"][sel] / 1e6, m["mean_return"][sel], color=color, lw=1.5, label=name)
    ax_steps.set_xlabel("environment steps [millions]")
    ax_wall.set_xlabel("wall-clock [min]")
    ax_steps.set_ylabel("success rate per chunk [%]")
    ax_wall.set_ylabel("success rate per chunk [%]")
    for ax in (ax_steps, ax_wall):
        ax.set_ylim(-2, 102)
    for ax in (ax_steps, ax_wall, ax_return):
        ax.grid(alpha=0.3)
    ax_return.set_xlabel("environment steps [millions]")
    ax_return.set_ylabel("mean episode return (eq. 48, per UAV)")
    ax_steps.legend(loc="upper left")
    fig.suptitle(title or f"Training success rate (dim: raw, bright: first-order low-pass, alpha {alpha})")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
