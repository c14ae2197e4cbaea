"""One figure per factor: success against the factor's value, a line per policy, a panel per scenario and a_max,
each point with its Wilson 95% interval."""

from __future__ import annotations

from matplotlib.figure import Figure

from packhunt.viz.success import save_figure


def plot_factor(factor: dict, series: dict, panels: list[tuple[str, float]], path, title: str) -> Figure:
    """``series``: ``{policy: {(scenario, a_max): [cells in the factor's row order]}}``; x is each cell's
    ``factor["key"]`` value. Written at ``path`` as a PNG."""
    fig = Figure(figsize=(4.2 * len(panels), 3.8))
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    key = factor["key"]
    values = [row.get(key, 0.0) for row in factor["rows"]]
    dodge = 0.012 * (max(values) - min(values))  # the policies' points side by side, not on top of one another
    for ax, (scenario, accel) in zip(axes, panels):
        for j, (label, by_panel) in enumerate(series.items()):
            cells = by_panel[(scenario, accel)]
            rate = [100 * c["success_rate"] for c in cells]
            err = [[r - 100 * c["ci95"][0] for r, c in zip(rate, cells)],
                   [100 * c["ci95"][1] - r for r, c in zip(rate, cells)]]
            x = [c[key] + (j - (len(series) - 1) / 2) * dodge for c in cells]
            ax.errorbar(x, rate, yerr=err, marker="o", ms=4, capsize=3, label=label)
        ax.set_title(f"{scenario}, a_max^enemy {accel:g} m/s²", fontsize=10)
        ax.set_xlabel(factor["axis"], fontsize=8)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success [%] (bars: Wilson 95%)")
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return save_figure(fig, path)
