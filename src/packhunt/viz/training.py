"""Training curves: success rate per chunk against env-steps and wall-clock, raw and low-pass filtered
(the paper's Figure 17 smooths with a first-order low-pass filter). Each run's filtered line has its own colour, marker
and line style (:func:`~packhunt.viz.success.series_style`); the legend sits below the axes, off the curves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import trim_mean

from packhunt.io import parse_cells_text, read_csv_rows
from packhunt.sim.outcome import OUTCOME_CODES, Outcome
from packhunt.viz.success import legend_below, new_figure, save_figure, series_style


def _smooth_style(i: int, n_points: int) -> dict:
    """The look of series ``i``'s filtered line of ``n_points``: its series style, bold, markers on about ten points."""
    return dict(lw=1.8, ms=5, markevery=max(1, n_points // 10), **series_style(i))


def low_pass(values, alpha: float = 0.9):
    """First-order low-pass filter ``y_t = alpha y_{t-1} + (1 - alpha) x_t``, NaN-tolerant, started at x_0."""
    out, y = [], None
    for x in values:
        if x == x:
            y = x if y is None else alpha * y + (1 - alpha) * x
        out.append(np.nan if y is None else y)
    return np.asarray(out)


def read_metrics(path) -> dict[str, np.ndarray]:
    """A metrics.csv as one float array per numeric column (every column but ``phase`` and ``eval_cells``)."""
    rows = read_csv_rows(path)
    numeric = [k for k in (rows[0] if rows else {}) if k not in ("phase", "eval_cells")]
    return {k: np.asarray([float(r[k]) for r in rows]) for k in numeric}


def plot_training_curves(runs: dict[str, str | Path], path, alpha: float = 0.9, title: str | None = None) -> Figure:
    """``runs``: label -> metrics.csv. Panels: success vs env-steps, success vs wall-clock, and the mean
    episode return (eq. 48, unscaled) vs env-steps, which shows learning before any success does. Returns the
    saved figure."""
    fig = new_figure(15, 4.2)
    ax_steps, ax_wall, ax_return = fig.subplots(1, 3)
    n_series = 0  # one look per legend entry: each run's seeds apart too
    for label, csv_path in runs.items():
        m = read_metrics(csv_path)
        if not m:
            continue
        for seed in np.unique(m["seed"]):
            sel = m["seed"] == seed
            style = _smooth_style(n_series, int(sel.sum()))
            n_series += 1
            rate = 100 * m["success_rate"][sel]
            name = label if len(np.unique(m["seed"])) == 1 else f"{label} (seed {int(seed)})"
            for ax, x in ((ax_steps, m["env_steps"][sel] / 1e6), (ax_wall, m["wall_s"][sel] / 60)):
                ax.plot(x, rate, color=style["color"], alpha=0.25, lw=1)
                ax.plot(x, low_pass(rate, alpha), label=name, **style)
            if "mean_return" in m:
                ax_return.plot(m["env_steps"][sel] / 1e6, m["mean_return"][sel], label=name, **style)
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
    fig.suptitle(title or f"Training success rate (dim: raw, bright: first-order low-pass, alpha {alpha})")
    legend_below(fig, axes_height=4.2)
    return save_figure(fig, path)


def plot_figure17(runs: dict[str, str | Path], path, alpha: float = 0.5, title: str | None = None) -> Figure:
    """Figure 17: success rate during training of each action space, raw (thin) and low-pass filtered (bold).

    ``runs``: label -> metrics.csv of a run (any number of seeds). Left: each seed's greedy policy on
    the held-out episodes, from the warm start (DAgger rounds, shaded) through PPO. Right: the success
    rate of the training episodes themselves (sampled actions, PPO chunks only), as in the paper's figure.
    Both against environment steps. Returns the saved figure.
    """
    fig = new_figure(13, 4.6)
    ax_eval, ax_train = fig.subplots(1, 2, sharey=True)
    clone_end = 0.0
    for i, (label, csv_path) in enumerate(runs.items()):
        rows = read_csv_rows(csv_path)
        seeds = sorted({int(r["seed"]) for r in rows})
        for j, seed in enumerate(seeds):
            mine = [r for r in rows if int(r["seed"]) == seed]
            steps = np.asarray([float(r["env_steps"]) for r in mine]) / 1e6
            phase = np.asarray([r.get("phase", "ppo") for r in mine])
            if np.any(phase == "clone"):  # env_steps of PPO rows already count the warm start's
                clone_end = max(clone_end, float(steps[phase == "clone"].max()))
            ev = 100 * np.asarray([float(r["eval_success"]) for r in mine])
            tr = 100 * np.asarray([np.nan if p == "clone" else float(r["success_rate"]) for p, r in zip(phase, mine)])
            name = label if j == 0 else None
            style = _smooth_style(i, len(steps))
            ax_eval.plot(steps, ev, color=style["color"], alpha=0.45, lw=0.8)
            ax_eval.plot(steps, low_pass(ev, alpha), label=name, **style)
            keep = ~np.isnan(tr)
            ax_train.plot(steps[keep], tr[keep], color=style["color"], alpha=0.45, lw=0.8)
            # a marker on each chunk: a run of one PPO chunk (the flagship's) is one point, which a line does not draw
            ax_train.plot(steps[keep], low_pass(tr[keep], alpha), label=name, **{**style, "markevery": None})
    for ax in (ax_eval, ax_train):
        if clone_end:
            ax.axvspan(0, clone_end, color="0.9", zorder=0, label="warm start (DAgger)" if ax is ax_eval else None)
        ax.set_xlabel("environment steps [millions]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    ax_eval.set_ylabel("success rate [%]")
    ax_eval.set_title("greedy policy, held-out episodes")
    ax_train.set_title("training episodes (sampled actions)")
    fig.suptitle(title or f"Figure 17: success rate during training (thin: raw, bold: first-order low-pass, alpha {alpha})")
    legend_below(fig, axes_height=4.6)
    return save_figure(fig, path)


def episode_outcomes(path) -> dict[int, str]:
    """``{seed: its finished training episodes' outcome codes, in the order they ended}`` from a run's
    episodes.csv (one row per seed and chunk; :data:`~packhunt.sim.outcome.OUTCOME_CODES`)."""
    rows = sorted(read_csv_rows(path), key=lambda r: (int(r["seed"]), int(r["chunk"])))
    out: dict[int, str] = {}
    for r in rows:
        out[int(r["seed"])] = out.get(int(r["seed"]), "") + (r["outcomes"] or "")
    return out


def success_per_block(outcomes: str, block: int = 100) -> np.ndarray:
    """The success rate of each whole block of ``block`` consecutive episodes (Figure 17's "per 100 episodes")."""
    won = np.frombuffer(outcomes.encode(), np.uint8) == ord(OUTCOME_CODES[Outcome.SUCCESS])
    n = len(won) // block
    return won[:n * block].reshape(n, block).mean(axis=1) if n else np.zeros(0)


def plot_figure17_episodes(runs: dict[str, str | Path], path, block: int = 100, alpha: float = 0.9,
                           title: str | None = None) -> Figure:
    """Figure 17 as the paper draws it: the success rate of each ``block`` training episodes (sampled actions, as
    trained) against the episodes so far, raw (thin) and low-pass filtered (bold, ``alpha``), every seed of each run.

    ``runs``: label -> episodes.csv of a run (any number of seeds). Returns the saved figure."""
    fig = new_figure(9, 4.8)
    ax = fig.subplots()
    for i, (label, csv_path) in enumerate(runs.items()):
        for j, (seed, outcomes) in enumerate(sorted(episode_outcomes(csv_path).items())):
            rate = 100 * success_per_block(outcomes, block)
            x = (np.arange(len(rate)) + 1) * block / 1000
            style = _smooth_style(i, len(x))
            ax.plot(x, rate, color=style["color"], alpha=0.3, lw=0.7)
            ax.plot(x, low_pass(rate, alpha), label=f"{label}" if j == 0 else None, **style)
    ax.set_xlabel("training episodes [thousands]")
    ax.set_ylabel(f"success per {block} episodes [%]")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"Figure 17: training success per {block} episodes, from scratch\n"
                          f"(thin: raw, bold: first-order low-pass, alpha {alpha}; one line per seed)", fontsize=11)
    legend_below(fig, axes_height=4.8)
    return save_figure(fig, path)



def heldout_curves(path, scenario: str = "group", accel: float = 0.45) -> dict[int, dict[str, np.ndarray]]:
    """``{seed: {"episodes", "success", "level"}}`` of a run's metrics.csv: after each evaluated PPO chunk, the
    training episodes of the groups so far, the held-out success at ``(scenario, accel)`` (its ``eval_cells``, in the
    evaluation's mode) and the curriculum level the chunk trained at (NaN without a curriculum). A run whose rows
    lack the cell gives empty arrays."""
    out = {}
    rows = [r for r in read_csv_rows(path) if r.get("phase", "ppo") == "ppo"]
    for seed in sorted({int(r["seed"]) for r in rows}):
        mine = [r for r in rows if int(r["seed"]) == seed]
        episodes = np.cumsum([int(float(r["episodes"])) for r in mine])
        cells = [parse_cells_text(r.get("eval_cells")).get((scenario, round(accel, 4))) for r in mine]
        keep = np.asarray([c is not None for c in cells], bool)
        level = np.asarray([float(r.get("curriculum_level") or "nan") for r in mine])
        out[seed] = dict(episodes=episodes[keep], success=np.asarray([c for c in cells if c is not None], float),
                         level=level[keep])
    return out


def plot_figure17_heldout(metrics: dict[str, str | Path], episodes: dict[str, str | Path], path, accel: float = 0.45,
                          block: int = 100, alpha: float = 0.9, title: str | None = None) -> Figure:
    """Figure 17 from runs whose curriculum moves the enemy: left, the held-out success of the group at the paper's
    a_max ``accel`` (sampled, the evaluation's mode; thin: each seed, bold: the seeds' IQM, :func:`iqm_curve`) against
    the training episodes so far, the curriculum's level on a second axis (dotted, one line per seed); right, the raw
    training success per ``block`` episodes at the level the curriculum set (:func:`plot_figure17_episodes`'s curves).

    ``metrics`` and ``episodes``: label -> the run's metrics.csv and episodes.csv. Returns the saved figure."""
    fig = new_figure(14, 4.8)
    ax, ax_train = fig.subplots(1, 2)
    ax_level = ax.twinx()
    for i, (label, csv_path) in enumerate(metrics.items()):
        curves = heldout_curves(csv_path, "group", accel)
        style = _smooth_style(i, 10)
        for j, c in enumerate(curves.values()):
            x = c["episodes"] / 1000
            ax.plot(x, 100 * c["success"], color=style["color"], alpha=0.3, lw=0.7)
            ax_level.plot(x, c["level"], color=style["color"], ls=":", lw=1.0, alpha=0.8,
                          label=f"{label}: curriculum level (one line a seed)" if j == 0 else None)
        iqm = iqm_curve([(c["episodes"], c["success"]) for c in curves.values()])
        if iqm is not None:
            ax.plot(iqm[0] / 1000, 100 * iqm[1], label=f"{label}: the seeds' IQM",
                    **{**style, "markevery": max(1, len(iqm[0]) // 10)})
        for j, (seed, outcomes) in enumerate(sorted(episode_outcomes(episodes[label]).items())):
            rate = 100 * success_per_block(outcomes, block)
            xb = (np.arange(len(rate)) + 1) * block / 1000
            ax_train.plot(xb, rate, color=style["color"], alpha=0.25, lw=0.6)
            ax_train.plot(xb, low_pass(rate, alpha), **{**_smooth_style(i, len(xb)), "lw": 1.2})
    ax.set_ylabel(f"held-out success at a_max {accel:g} [%]")
    ax_level.set_ylabel("curriculum level: the enemy's a_max [m/s²]")
    ax_level.set_ylim(0, 1.05)
    ax_train.set_ylabel(f"training success per {block} episodes [%]")
    for a, name in ((ax, f"the group at the paper's a_max {accel:g}, held-out episodes, sampled"),
                    (ax_train, "training episodes, at the curriculum's a_max (sampled, as trained)")):
        a.set_xlabel("training episodes [thousands]")
        a.set_ylim(-2, 102)
        a.grid(alpha=0.3)
        a.set_title(name, fontsize=10)
    fig.suptitle(title or f"Figure 17: success during training, from scratch (thin: raw, bold: first-order low-pass, "
                          f"alpha {alpha})")
    legend_below(fig, axes_height=4.8)
    return save_figure(fig, path)


def iqm_curve(curves: list[tuple[np.ndarray, np.ndarray]], points: int = 200):
    """The seeds' interquartile mean (the mean of the middle half, as rliable's ``aggregate_iqm``) on a common grid
    of training episodes, each seed's curve interpolated, up to the shortest run's last episode: ``(x, iqm)``, or
    None without a point."""
    curves = [(x, y) for x, y in curves if len(x)]
    if not curves:
        return None
    end = min(x[-1] for x, _ in curves)
    start = max(x[0] for x, _ in curves)
    grid = np.linspace(start, end, points) if end > start else np.asarray([end], float)
    return grid, trim_mean(np.asarray([np.interp(grid, x, y) for x, y in curves]), 0.25, axis=0)
