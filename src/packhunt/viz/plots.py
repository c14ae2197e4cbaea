"""Static figures of one episode, after §4.3 of the paper.

* :func:`plot_trajectory`: the field, our base with the enemy's detection circle, the zones, every
  UAV's path coloured by its group with its number beside its final square, and the enemy's path
  (Figures 20 and 22).
* :func:`plot_state_curves`: for each group, the speeds of its UAVs and of the enemy, and the
  distance of each of its UAVs to the enemy (Figures 21 and 23).

Both take a :class:`~packhunt.evaluate.Trajectory` and write a PNG atomically (``plot_trajectory``
can draw on a given axis instead, and :func:`draw_trajectory` takes the position arrays). They use
matplotlib's object API on the Agg canvas (no pyplot, so no global backend switch and no figure
registry to leak).
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from packhunt.io import atomic_path
from packhunt.params import UAVS_PER_GROUP
from packhunt.sim.outcome import OUTCOME_NAMES

ENEMY_COLOR = "tab:red"
BASE_COLOR = "black"
# Group colours: matplotlib's tab10 without its red, which is the enemy's.
GROUP_COLORS = (
    "tab:blue",
    "tab:green",
    "tab:orange",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
    "tab:gray",
)
# Colours of the four UAVs of one group in the state curves.
MEMBER_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")


def group_color(g: int) -> str:
    return GROUP_COLORS[g % len(GROUP_COLORS)]


def _f(value) -> float:
    return float(np.asarray(value))


def field_geometry(params, base=None) -> dict:
    """Host floats of the field, base and ranges of ``params``; ``base`` (e.g. ``state.base`` of a
    loaded layout) overrides ``(params.base_x, params.base_y)``."""
    base = np.array([_f(params.base_x), _f(params.base_y)]) if base is None else np.asarray(base, float).reshape(2)
    return {
        "length": _f(params.field_length),
        "width": _f(params.field_width),
        "base": base,
        "detect_range": _f(params.detect_range),
        "attack_range": _f(params.attack_range),
    }


def trajectory_outcome(traj) -> str:
    return OUTCOME_NAMES.get(int(traj.outcome), str(int(traj.outcome)))


def figure_size(length: float, width: float, height: float = 6.0, extra_width: float = 2.4) -> tuple[float, float]:
    """A figure size whose axes keep the field's aspect, with room for labels and a legend on the right.

    About 1.1 in of the height goes to the title and the x label; the rest holds the field.
    """
    return (min(18.0, (height - 1.1) * length / width + extra_width), height)


def draw_background(ax, geo: dict, n_groups: int, *, zone_labels: bool = True) -> None:
    """Field rectangle, base with the enemy's detection circle, dashed zone boundaries."""
    length, width = geo["length"], geo["width"]
    ax.add_patch(Rectangle((0.0, 0.0), length, width, fill=False, edgecolor="0.2", linewidth=1.2, zorder=1))
    base = geo["base"]
    ax.add_patch(
        Circle(
            base, geo["detect_range"], facecolor="0.6", alpha=0.25, edgecolor="0.3", linestyle="--",
            linewidth=1.0, zorder=1,
        )
    )
    ax.plot(*base, marker="o", markersize=11, color=BASE_COLOR, markerfacecolor="white", markeredgewidth=2.0, zorder=5)
    ax.plot(*base, marker="o", markersize=4, color=BASE_COLOR, zorder=5)
    if n_groups > 1:
        zone = length / n_groups
        for g in range(1, n_groups):
            ax.plot([g * zone, g * zone], [0.0, width], color="0.45", linestyle="--", linewidth=1.0, zorder=1)
        if zone_labels:
            for g in range(n_groups):
                ax.text(
                    (g + 0.5) * zone, width - 1.5, f"zone {g + 1}", ha="center", va="top", fontsize=10,
                    color="0.3", zorder=2,
                    bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.7),
                )
    margin = 0.03 * max(length, width)
    ax.set_xlim(-margin, length + margin)
    ax.set_ylim(-margin, width + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def legend_handles(n_groups: int, *, with_ranges: bool = True) -> list:
    handles = [
        Line2D([], [], color=group_color(g), marker="s", markersize=7, label=f"group {g + 1}") for g in range(n_groups)
    ]
    handles.append(Line2D([], [], color=ENEMY_COLOR, marker="o", markersize=7, label="enemy"))
    handles.append(
        Line2D([], [], color=BASE_COLOR, marker="o", markersize=9, markerfacecolor="white", markeredgewidth=2.0,
               linestyle="none", label="base")
    )
    if with_ranges:
        handles.append(
            Line2D([], [], color="0.3", marker="o", markersize=13, markerfacecolor=(0.6, 0.6, 0.6, 0.25),
                   linestyle="none", label="detection range")
        )
        handles.append(
            Line2D([], [], color=ENEMY_COLOR, marker="o", markersize=13, markerfacecolor="none", linestyle="none",
                   label="attack range")
        )
    handles.append(
        Line2D([], [], color="0.3", marker="s", markerfacecolor="white", linestyle="none", label="start")
    )
    handles.append(Line2D([], [], color="0.3", marker="s", linestyle="none", label="end"))
    return handles


def _label_offsets(ax, points: np.ndarray, anchors: np.ndarray, obstacles: np.ndarray, dpi: float,
                   distance_pt: float = 11.0, min_sep_pt: float = 12.0, iterations: int = 200) -> np.ndarray:
    """Offsets in points for labels of ``points`` that keep clear of each other and of ``obstacles``.

    Each label starts ``distance_pt`` away from its point, on the side away from its ``anchor``
    (e.g. its group's centre), then a few rounds of pairwise repulsion (in display space)
    separate labels closer than ``min_sep_pt``, while a spring keeps each one near its point.
    """
    to_px = ax.transData.transform
    pts = to_px(points)
    anc = to_px(anchors)
    obs = to_px(obstacles) if len(obstacles) else np.zeros((0, 2))
    scale = dpi / 72.0
    dist, sep = distance_pt * scale, min_sep_pt * scale
    n = len(pts)
    direction = pts - anc
    length = np.linalg.norm(direction, axis=1)
    # Points sitting on their anchor: spread evenly round it.
    fallback = np.stack([np.cos(np.arange(n) * np.pi / 2 + np.pi / 4), np.sin(np.arange(n) * np.pi / 2 + np.pi / 4)], 1)
    direction = np.where(length[:, None] > 1e-6 * scale + 2.0, direction / np.maximum(length, 1e-9)[:, None], fallback)
    labels = pts + dist * direction
    for _ in range(iterations):
        delta = labels[:, None, :] - labels[None, :, :]
        d = np.linalg.norm(delta, axis=-1) + np.eye(n) * 1e9
        push = np.where((d < sep)[..., None], delta / np.maximum(d, 1e-6)[..., None] * (sep - d)[..., None], 0.0)
        move = 0.5 * push.sum(axis=1)
        # Keep off every marker (own point included).
        for others in (pts, obs):
            if len(others) == 0:
                continue
            delta = labels[:, None, :] - others[None, :, :]
            d = np.linalg.norm(delta, axis=-1)
            near = 0.95 * dist
            move += np.where((d < near)[..., None], delta / np.maximum(d, 1e-6)[..., None] * (near - d)[..., None], 0.0).sum(1)
        # Spring back toward the resting distance from the own point.
        rel = labels - pts
        r = np.linalg.norm(rel, axis=1)
        move -= 0.1 * np.maximum(r - 1.6 * dist, 0.0)[:, None] * rel / np.maximum(r, 1e-6)[:, None]
        if np.max(np.abs(move)) < 0.05:
            break
        labels = labels + move
    return (labels - pts) / scale


def plot_trajectory(traj, params, n_groups: int, path=None, title: str | None = None, *, dt: float = 0.2,
                    base=None, dpi: int = 120, ax=None) -> None:
    """Draw ``traj`` on the field like Figures 20/22 and save a PNG at ``path``, or draw it on ``ax``.

    Paths of UAVs ``4g .. 4g+3`` are drawn in group ``g``'s colour, a hollow square at each
    start and a filled one at each end with the UAV's 1-based number beside it; the enemy's path
    is red, with its attack-range circle (``params.attack_range``) at its end. The title is the
    outcome and the episode's time (``traj.steps * dt``) unless ``title`` is given. The base is
    ``(params.base_x, params.base_y)`` unless ``base`` (e.g. ``state.base``) is given.

    With ``ax`` (a matplotlib axis) it draws there, lays out ``ax``'s figure and saves nothing;
    without it, it makes its own figure and writes ``path`` atomically.
    """
    if (ax is None) == (path is None):
        raise ValueError("plot_trajectory: give either path (to save a PNG) or ax (to draw on), not both")
    if title is None:
        title = f"{trajectory_outcome(traj)}, t = {traj.steps * dt:.1f} s"
    uav = np.asarray(traj.uav_pos, dtype=float)
    enemy = np.asarray(traj.enemy_pos, dtype=float)
    geo = field_geometry(params, base)
    if ax is not None:
        draw_trajectory(ax, uav, enemy, geo, n_groups, title)
        return
    fig = Figure(figsize=figure_size(geo["length"], geo["width"]), dpi=dpi)
    FigureCanvasAgg(fig)
    draw_trajectory(fig.add_subplot(1, 1, 1), uav, enemy, geo, n_groups, title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.15)
    fig.clear()


def draw_trajectory(ax, uav: np.ndarray, enemy: np.ndarray, geo: dict, n_groups: int, title: str) -> None:
    """The drawing of :func:`plot_trajectory` on ``ax``: ``uav [T+1, k, 2]`` and ``enemy [T+1, 2]`` positions
    on the field of ``geo`` (:func:`field_geometry`); lays out ``ax``'s figure (``tight_layout``), then
    places the UAVs' numbers."""
    draw_background(ax, geo, n_groups)
    for i in range(uav.shape[1]):
        color = group_color(i // UAVS_PER_GROUP)
        ax.plot(uav[:, i, 0], uav[:, i, 1], color=color, linewidth=1.3, alpha=0.9, zorder=3)
        ax.plot(*uav[0, i], marker="s", markersize=7, color=color, markerfacecolor="white", markeredgewidth=1.5, zorder=4)
        ax.plot(*uav[-1, i], marker="s", markersize=7, color=color, markeredgecolor="black", markeredgewidth=0.6, zorder=6)

    ax.plot(enemy[:, 0], enemy[:, 1], color=ENEMY_COLOR, linewidth=1.6, zorder=3)
    ax.plot(*enemy[0], marker="o", markersize=8, color=ENEMY_COLOR, markerfacecolor="white", markeredgewidth=1.8, zorder=4)
    ax.plot(*enemy[-1], marker="o", markersize=8, color=ENEMY_COLOR, markeredgecolor="black", markeredgewidth=0.6, zorder=6)
    ax.add_patch(
        Circle(enemy[-1], geo["attack_range"], fill=False, edgecolor=ENEMY_COLOR, linestyle="--", linewidth=1.2, zorder=4)
    )

    ax.set_title(title)
    ax.legend(handles=legend_handles(n_groups), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9,
              frameon=False)
    fig = ax.figure
    fig.tight_layout()

    # Numbers beside the final squares, placed once the layout (and so the data->pixel map) is fixed.
    fig.canvas.draw()
    _number_uavs(ax, uav[-1], np.stack([enemy[-1], geo["base"]]), fig.dpi)


def _number_uavs(ax, ends: np.ndarray, obstacles: np.ndarray, dpi: float) -> None:
    """Each UAV's 1-based number beside its final square (``ends [k, 2]``), away from its group's centre."""
    n_uavs = len(ends)
    groups = np.arange(n_uavs) // UAVS_PER_GROUP
    anchors = np.stack([ends[groups == groups[i]].mean(axis=0) for i in range(n_uavs)])
    offsets = _label_offsets(ax, ends, anchors, obstacles, dpi)
    for i in range(n_uavs):
        ax.annotate(
            str(i + 1), ends[i], xytext=offsets[i], textcoords="offset points", ha="center", va="center",
            fontsize=9, fontweight="bold", color=group_color(i // UAVS_PER_GROUP), zorder=7,
            bbox=dict(boxstyle="round,pad=0.1", facecolor="white", edgecolor="none", alpha=0.6),
        )


def plot_state_curves(traj, n_groups: int, path, dt: float = 0.2, *, attack_range: float = 5.0,
                      dpi: int = 110) -> None:
    """Per group one row like Figures 21/23: (a) speeds of its UAVs and of the enemy, (b) distances.

    Saves a PNG at ``path``. Speeds are ``|v|`` [m/s]; distances are each UAV's to the enemy [m],
    with a dashed line at ``attack_range``.
    """
    uav_pos = np.asarray(traj.uav_pos, dtype=float)
    uav_vel = np.asarray(traj.uav_vel, dtype=float)
    enemy_pos = np.asarray(traj.enemy_pos, dtype=float)
    enemy_vel = np.asarray(traj.enemy_vel, dtype=float)
    t = np.arange(uav_pos.shape[0]) * dt
    uav_speed = np.linalg.norm(uav_vel, axis=-1)  # [T+1, k]
    enemy_speed = np.linalg.norm(enemy_vel, axis=-1)  # [T+1]
    dist = np.linalg.norm(uav_pos - enemy_pos[:, None, :], axis=-1)  # [T+1, k]
    n_uavs = uav_pos.shape[1]

    fig = Figure(figsize=(12.0, 0.6 + 3.0 * n_groups), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_groups, 2, squeeze=False, sharex=True)
    letters = "abcdefghijklmnopqrstuvwxyz"
    # Headroom above the curves for a one-row legend.
    speed_top = 1.35 * max(float(uav_speed.max(initial=0.0)), float(enemy_speed.max(initial=0.0)), 1e-3)
    for g in range(n_groups):
        ax_v, ax_d = axes[g]
        members = range(g * UAVS_PER_GROUP, min((g + 1) * UAVS_PER_GROUP, n_uavs))
        for m, i in enumerate(members):
            color = MEMBER_COLORS[m % len(MEMBER_COLORS)]
            ax_v.plot(t, uav_speed[:, i], color=color, linewidth=1.2, label=f"UAV {i + 1}")
            ax_d.plot(t, dist[:, i], color=color, linewidth=1.2, label=f"UAV {i + 1}")
        ax_v.plot(t, enemy_speed, color=ENEMY_COLOR, linewidth=1.4, linestyle="--", label="enemy")
        ax_d.axhline(attack_range, color="0.3", linestyle="--", linewidth=1.0, label="attack range")
        ax_v.set_ylim(0.0, speed_top)
        ax_d.set_ylim(0.0, 1.35 * max(float(dist[:, list(members)].max(initial=0.0)), attack_range, 1e-3))
        k, l = letters[(2 * g) % 26], letters[(2 * g + 1) % 26]
        group = f" of group {g + 1}" if n_groups > 1 else ""
        ax_v.set_title(f"({k}) speed{group}", fontsize=10)
        ax_d.set_title(f"({l}) distance{(' between group ' + str(g + 1) + ' and the enemy') if n_groups > 1 else ' to the enemy'}",
                       fontsize=10)
        ax_v.set_ylabel("speed [m/s]")
        ax_d.set_ylabel("distance [m]")
        for ax in (ax_v, ax_d):
            ax.grid(True, alpha=0.3)
            ax.set_xlim(0.0, max(t[-1], dt))
            ax.legend(fontsize=8, loc="upper center", ncol=5, framealpha=0.8, handlelength=1.5, columnspacing=1.0)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    fig.clear()
