"""Static figures of one episode, after §4.3 of the paper.

* :func:`plot_trajectory`: the field, our base with the enemy's detection circle, the zones, every
  UAV's path coloured by its group with its number beside its final square, and the enemy's path
  (Figures 20 and 22).
* :func:`plot_state_curves`: for each group, the speeds of its UAVs and of the enemy, and the
  distance of each of its UAVs to the enemy (Figures 21 and 23).

Groups, zones and UAVs are numbered from 0, as the env's infos and PettingZoo's agents ``uav_0 ...``
are (the paper's figures count from 1; the legends say so). Titles name the outcome and the time,
and, where given, the policy, the seed and the enemy's a_max (:func:`episode_facts`).

Both take a :class:`~packhunt.core.evaluate.Trajectory`, write a PNG atomically and return the figure
(``plot_trajectory`` can draw on a given axis instead, and :func:`draw_trajectory` takes the position
arrays). They use matplotlib's object API on the Agg canvas (no pyplot, so no global backend switch
and no figure registry to leak).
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
from packhunt.viz.success import new_figure

# What the legends say of the numbering.
NUMBERING_NOTE = "numbered from 0\n(the paper's figures: from 1)"
UAV_NUMBER_GID = "uav-number"  # the gid of each UAV's number on the trajectory figure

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


def episode_facts(policy: str | None = None, seed: int | None = None, enemy_max_accel: float | None = None) -> str:
    """What a title says of the run: ``"policy formation, seed 0, enemy a_max 0.45 m/s²"``, each fact given."""
    facts = [f"policy {policy}" if policy is not None else None, f"seed {seed}" if seed is not None else None,
             f"enemy a_max {float(enemy_max_accel):g} m/s²" if enemy_max_accel is not None else None]
    return ", ".join(f for f in facts if f)


def episode_title(traj, dt: float, facts: str = "") -> str:
    """The outcome and the time of ``traj``, then ``facts`` (:func:`episode_facts`) on a second line."""
    head = f"{trajectory_outcome(traj)}, t = {traj.steps * dt:.1f} s"
    return f"{head}\n{facts}" if facts else head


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
                    (g + 0.5) * zone, width - 1.5, f"zone {g}", ha="center", va="top", fontsize=10,
                    color="0.3", zorder=2,
                    bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.7),
                )
    margin = 0.03 * max(length, width)
    ax.set_xlim(-margin, length + margin)
    ax.set_ylim(-margin, width + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def group_label(g: int) -> str:
    """``"group 1 (UAVs 4-7)"``: 0-based, as the env's infos."""
    return f"group {g} (UAVs {g * UAVS_PER_GROUP}-{(g + 1) * UAVS_PER_GROUP - 1})"


def legend_handles(n_groups: int, *, with_ranges: bool = True) -> list:
    handles = [
        Line2D([], [], color=group_color(g), marker="s", markersize=7, label=group_label(g)) for g in range(n_groups)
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


def plot_trajectory(traj, params, n_groups: int, path=None, title: str | None = None, *, dt: float = 0.2,
                    base=None, dpi: int = 120, ax=None, policy: str | None = None, seed: int | None = None) -> Figure:
    """Draw ``traj`` on the field like Figures 20/22 and save a PNG at ``path``, or draw it on ``ax``.

    Paths of UAVs ``4g .. 4g+3`` are drawn in group ``g``'s colour, a hollow square at each
    start and a filled one at each end with the UAV's 0-based number beside it (numbers kept clear
    of each other and of the markers); the enemy's path is red, with its attack-range circle
    (``params.attack_range``) at its end. The title is the outcome and the episode's time
    (``traj.steps * dt``), then ``policy``, ``seed`` (where given) and the enemy's a_max, unless
    ``title`` is given. The base is ``(params.base_x, params.base_y)`` unless ``base`` (e.g.
    ``state.base``) is given.

    With ``ax`` (a matplotlib axis) it draws there, lays out ``ax``'s figure and saves nothing;
    without it, it makes its own figure and writes ``path`` atomically. Returns the figure.
    """
    if (ax is None) == (path is None):
        raise ValueError("plot_trajectory: give either path (to save a PNG) or ax (to draw on), not both")
    if title is None:
        title = episode_title(traj, dt, episode_facts(policy, seed, _f(params.enemy_max_accel)))
    uav = np.asarray(traj.uav_pos, dtype=float)
    enemy = np.asarray(traj.enemy_pos, dtype=float)
    geo = field_geometry(params, base)
    if ax is not None:
        draw_trajectory(ax, uav, enemy, geo, n_groups, title)
        return ax.figure
    fig = Figure(figsize=figure_size(geo["length"], geo["width"]), dpi=dpi)
    FigureCanvasAgg(fig)
    draw_trajectory(fig.add_subplot(1, 1, 1), uav, enemy, geo, n_groups, title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.15)
    return fig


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
              frameon=False, title=NUMBERING_NOTE, title_fontsize=8, alignment="left")
    fig = ax.figure
    fig.tight_layout()

    # Numbers beside the final squares, placed once the layout (and so the data->pixel map) is fixed.
    fig.canvas.draw()
    markers = np.concatenate([uav[-1], uav[0], enemy[[0, -1]], geo["base"][None]])
    _number_uavs(ax, uav[-1], markers)


def _number_uavs(ax, ends: np.ndarray, markers: np.ndarray, marker_pt: float = 9.0) -> None:
    """Each UAV's 0-based number beside its final square (``ends [k, 2]``), on the side away from its group's
    centre where that is free: no number's box meets another's, nor a marker's (``markers [m, 2]``, boxes of
    ``marker_pt`` points), nor leaves the axes where a free spot inside is found. A number pushed far from its
    square gets a thin line to it."""
    n_uavs = len(ends)
    groups = np.arange(n_uavs) // UAVS_PER_GROUP
    centres = np.stack([ends[groups == groups[i]].mean(axis=0) for i in range(n_uavs)])
    texts = [
        ax.annotate(str(i), ends[i], xytext=(0.0, 0.0), textcoords="offset points", ha="center", va="center",
                    fontsize=9, fontweight="bold", color=group_color(groups[i]), zorder=7, gid=UAV_NUMBER_GID,
                    bbox=dict(boxstyle="round,pad=0.1", facecolor="white", edgecolor="none", alpha=0.6))
        for i in range(n_uavs)
    ]
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    px_per_pt = fig.dpi / 72.0
    sizes = np.array([[e.width, e.height] for e in (t.get_window_extent(renderer) for t in texts)])
    to_px = ax.transData.transform
    points, away = to_px(ends), to_px(ends) - to_px(centres)
    half = 0.5 * marker_pt * px_per_pt
    blocked = [np.concatenate([m - half, m + half]) for m in to_px(markers)]
    placed = []
    for i in range(n_uavs):
        centre, far = _free_spot(points[i], away[i], sizes[i] + 3.0 * px_per_pt, placed + blocked,
                                 ax.get_window_extent(renderer), 0.6 * half + 2.0 * px_per_pt)
        placed.append(np.concatenate([centre - 0.5 * sizes[i], centre + 0.5 * sizes[i]]))
        texts[i].xyann = tuple((centre - points[i]) / px_per_pt)
        if far:
            line = ax.transData.inverted().transform(np.stack([points[i], centre]))
            ax.plot(line[:, 0], line[:, 1], color=group_color(groups[i]), linewidth=0.6, alpha=0.8, zorder=6.5)


def _free_spot(point, away, size, taken: list, inside, gap: float) -> tuple[np.ndarray, bool]:
    """The centre [px] of a box of ``size`` near ``point``, ``gap`` px from it or farther, meeting none of the
    boxes ``taken`` (``[x0, y0, x1, y1]``) and inside the bbox ``inside``; the directions nearest ``away`` are
    tried first, then farther rings. Returns ``(centre, far)``, ``far`` when it is off the first two rings."""
    start = np.arctan2(away[1], away[0]) if np.hypot(*away) > 1.0 else np.pi / 4
    turns = np.pi / 8 * np.array([0, 1, -1, 2, -2, 3, -3, 4, -4, 5, -5, 6, -6, 7, -7, 8])
    fallback = None
    for ring, scale in enumerate((1.0, 1.6, 2.4, 3.4, 4.6, 6.0, 8.0)):
        for angle in start + turns:
            u = np.array([np.cos(angle), np.sin(angle)])
            # distance to the box's edge along u, plus the gap
            reach = gap * scale + 0.5 * min(size[0] / max(abs(u[0]), 1e-9), size[1] / max(abs(u[1]), 1e-9))
            centre = point + reach * u
            box = np.concatenate([centre - 0.5 * size, centre + 0.5 * size])
            fallback = centre if fallback is None else fallback
            if _inside(box, inside) and not any(_meets(box, t) for t in taken):
                return centre, ring >= 2
    return fallback, False


def _meets(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _inside(box, bbox) -> bool:
    return box[0] >= bbox.x0 and box[1] >= bbox.y0 and box[2] <= bbox.x1 and box[3] <= bbox.y1


def _state_arrays(traj, dt: float) -> dict:
    """Time [s], the UAVs' and the enemy's speeds [m/s], and each UAV's distance to the enemy [m] of ``traj``."""
    uav_pos = np.asarray(traj.uav_pos, dtype=float)
    enemy_pos = np.asarray(traj.enemy_pos, dtype=float)
    return dict(
        dt=dt, t=np.arange(uav_pos.shape[0]) * dt,
        uav_speed=np.linalg.norm(np.asarray(traj.uav_vel, dtype=float), axis=-1),  # [T+1, k]
        enemy_speed=np.linalg.norm(np.asarray(traj.enemy_vel, dtype=float), axis=-1),  # [T+1]
        dist=np.linalg.norm(uav_pos - enemy_pos[:, None, :], axis=-1),  # [T+1, k]
    )


def plot_state_curves(traj, n_groups: int, path, dt: float = 0.2, *, attack_range: float = 5.0, dpi: int = 110,
                      policy: str | None = None, seed: int | None = None, enemy_max_accel: float | None = None,
                      title: str | None = None) -> Figure:
    """Per group one row like Figures 21/23: (a) speeds of its UAVs and of the enemy, (b) distances.

    Saves a PNG at ``path`` and returns the figure. Speeds are ``|v|`` [m/s]; distances are each UAV's to the
    enemy [m], with a dashed line at ``attack_range``. Each row's legend stands right of it. The title is the
    outcome and the time, then ``policy``, ``seed`` and ``enemy_max_accel`` where given, unless ``title`` is
    given; a last line says the numbering is 0-based.
    """
    arrays = _state_arrays(traj, dt)
    fig = new_figure(13.5, 1.0 + 3.0 * n_groups, dpi=dpi)
    axes = fig.subplots(n_groups, 2, squeeze=False, sharex=True)
    speed_top = 1.08 * max(float(arrays["uav_speed"].max(initial=0.0)), float(arrays["enemy_speed"].max(initial=0.0)),
                           1e-3)
    for g in range(n_groups):
        _state_row(axes[g], g, n_groups, arrays, attack_range, speed_top)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if title is None:
        title = episode_title(traj, dt, episode_facts(policy, seed, enemy_max_accel))
    fig.suptitle(f"{title}\ngroups and UAVs numbered from 0 (the paper's Figures 21/23 count from 1)", fontsize=11)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return fig


def _state_row(axes_row, g: int, n_groups: int, arrays: dict, attack_range: float, speed_top: float) -> None:
    """Group ``g``'s speeds (left) and distances to the enemy (right), its legend right of the row."""
    ax_v, ax_d = axes_row
    t, n_uavs = arrays["t"], arrays["uav_speed"].shape[1]
    members = list(range(g * UAVS_PER_GROUP, min((g + 1) * UAVS_PER_GROUP, n_uavs)))
    for m, i in enumerate(members):
        color = MEMBER_COLORS[m % len(MEMBER_COLORS)]
        ax_v.plot(t, arrays["uav_speed"][:, i], color=color, linewidth=1.2, label=f"UAV {i}")
        ax_d.plot(t, arrays["dist"][:, i], color=color, linewidth=1.2)
    ax_v.plot(t, arrays["enemy_speed"], color=ENEMY_COLOR, linewidth=1.4, linestyle="--", label="enemy (speed)")
    ax_d.axhline(attack_range, color="0.3", linestyle="--", linewidth=1.0, label="attack range")
    ax_v.set_ylim(0.0, speed_top)
    ax_d.set_ylim(0.0, 1.08 * max(float(arrays["dist"][:, members].max(initial=0.0)), attack_range, 1e-3))
    letters = "abcdefghijklmnopqrstuvwxyz"
    k, l = letters[(2 * g) % 26], letters[(2 * g + 1) % 26]
    ax_v.set_title(f"({k}) speed" + (f" of group {g}" if n_groups > 1 else ""), fontsize=10)
    ax_d.set_title(f"({l}) distance " + (f"between group {g} and the enemy" if n_groups > 1 else "to the enemy"),
                   fontsize=10)
    ax_v.set_ylabel("speed [m/s]")
    ax_d.set_ylabel("distance [m]")
    for ax in (ax_v, ax_d):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(0.0, max(t[-1], arrays["dt"]))
    handles = ax_v.get_legend_handles_labels()[0] + ax_d.get_legend_handles_labels()[0]
    ax_d.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=9,
                frameon=False)
