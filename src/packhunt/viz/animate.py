"""An animated GIF of one episode, after the paper's Videos S1/S2.

The static background (field, base with the enemy's detection circle, zones, legend, title) is
drawn once on an Agg canvas; each frame restores it and draws only what moves (the attack group's
shaded zone, fading trails, UAV squares, the enemy with its attack-range circle, the clock), then
the RGB frames are quantised to one shared palette and written with Pillow. Frames are about
:data:`FRAME_WIDTH_PX` wide, the legend in :data:`LEGEND_PT`-point type; groups are numbered from 0.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from PIL import Image

from packhunt.sim import swarm
from packhunt.io import atomic_path
from packhunt.params import UAVS_PER_GROUP
from packhunt.viz.plots import (
    ENEMY_COLOR,
    NUMBERING_NOTE,
    draw_background,
    episode_facts,
    field_geometry,
    group_color,
    legend_handles,
    trajectory_outcome,
)

FRAME_WIDTH_PX = 1100  # the width a frame aims at
LEGEND_PT = 12  # the legend's type size
FRAME_DPI = 100


def frame_indices(n_positions: int, max_frames: int) -> np.ndarray:
    """At most ``max_frames`` indices into ``n_positions`` positions, evenly spread, first and last included."""
    if n_positions <= 0:
        return np.zeros(0, int)
    n = max(1, min(int(max_frames), n_positions))
    if n == 1:
        return np.array([n_positions - 1])
    return np.unique(np.round(np.linspace(0, n_positions - 1, n)).astype(int))


def attack_groups_per_position(traj, length: float, n_groups: int) -> np.ndarray:
    """``[T+1]`` attack group at each recorded position: ``traj.attack_group[t]`` is the one used at step
    ``t`` (from position ``t``); the last position's is computed from the enemy's x like the env does."""
    enemy_x = np.asarray(traj.enemy_pos)[:, 0]
    from_x = np.array(swarm.attack_group(enemy_x, length, n_groups), dtype=int)
    recorded = np.asarray(traj.attack_group, dtype=int).reshape(-1)[: len(enemy_x) - 1]
    from_x[: len(recorded)] = recorded
    return from_x


class _Scene(NamedTuple):
    """The animation's figure: its static background (saved once) and the artists each frame redraws."""

    fig: Figure
    canvas: FigureCanvasAgg
    ax: object
    background: object
    shade: Rectangle  # the attack group's zone
    trails: LineCollection
    squares: object  # the UAVs
    ring: Circle  # the enemy's attack range
    enemy_dot: object
    clock: object


def frame_size(length: float, width: float, dpi: float = FRAME_DPI, width_px: float = FRAME_WIDTH_PX,
               legend_in: float = 4.3, margins_in: float = 1.9) -> tuple[float, float]:
    """A figure size [in], ``width_px`` wide at ``dpi``, whose field of ``length`` x ``width`` keeps its aspect
    beside a legend ``legend_in`` wide, with ``margins_in`` for the titles, the clock and the x axis; at most
    9.5 in tall."""
    width_in = width_px / dpi
    return width_in, min(9.5, (width_in - legend_in) * width / length + margins_in)


def body_colors(n_uavs: int) -> tuple[np.ndarray, np.ndarray]:
    """RGBA of each UAV (``[k, 4]``, its group's colour) and of the enemy (``[4]``)."""
    uav_rgba = np.array([to_rgba(group_color(g)) for g in np.arange(n_uavs) // UAVS_PER_GROUP])
    return uav_rgba, np.array(to_rgba(ENEMY_COLOR))


def animation_scene(geo: dict, n_groups: int, uav, enemy, title: str, dpi: int = FRAME_DPI) -> _Scene:
    """Draw the static background (field, base, zones, legend, ``title``) once and add the animated artists
    (at the positions ``uav [T+1, k, 2]`` and ``enemy [T+1, 2]`` of the first step)."""
    fig = Figure(figsize=frame_size(geo["length"], geo["width"], dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_background(ax, geo, n_groups)
    ax.legend(handles=legend_handles(n_groups)[:-2], loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize=LEGEND_PT, frameon=False, title=NUMBERING_NOTE, title_fontsize=LEGEND_PT - 2, alignment="left")
    ax.xaxis.label.set_fontsize(12)
    ax.yaxis.label.set_fontsize(12)
    ax.tick_params(labelsize=11)
    fig.suptitle(title, fontsize=14)
    ax.set_title(" ", fontsize=14)  # room for the clock above the axes
    fig.tight_layout()
    uav_rgba, enemy_rgba = body_colors(uav.shape[1])

    shade = Rectangle((0.0, 0.0), geo["length"] / n_groups, geo["width"], facecolor="0.5", alpha=0.12,
                      edgecolor="none", zorder=0.5, animated=True)
    ax.add_patch(shade)
    trails = LineCollection([], linewidths=1.6, capstyle="round", zorder=2, animated=True)
    ax.add_collection(trails)
    squares = ax.scatter(uav[0, :, 0], uav[0, :, 1], marker="s", s=55, c=uav_rgba, edgecolors="black", zorder=4,
                         animated=True)
    ring = Circle(enemy[0], geo["attack_range"], fill=False, edgecolor=ENEMY_COLOR, linestyle="--", linewidth=1.2,
                  zorder=3, animated=True)
    ax.add_patch(ring)
    enemy_dot = ax.scatter([enemy[0, 0]], [enemy[0, 1]], marker="o", s=90, c=[enemy_rgba], edgecolors="black",
                           linewidths=0.6, zorder=5, animated=True)
    clock = ax.text(0.0, 1.015, "", transform=ax.transAxes, ha="left", va="bottom", fontsize=13, animated=True)

    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    return _Scene(fig, canvas, ax, background, shade, trails, squares, ring, enemy_dot, clock)


def animate_trajectory(traj, params, n_groups: int, path, dt: float = 0.2, max_frames: int = 150, fps: int = 15,
                       *, base=None, trail_s: float = 12.0, dpi: int = FRAME_DPI, hold_last_s: float = 1.5,
                       policy: str | None = None, seed: int | None = None, title: str | None = None) -> int:
    """Write an animated GIF of ``traj`` at ``path``; returns the number of frames rendered.

    Frames are ``max_frames`` at most, evenly subsampled, the last position always included (and
    held ``hold_last_s`` seconds). The attack group's UAVs are drawn larger with a thick edge and
    its zone is shaded; each body leaves a trail of the last ``trail_s`` seconds that fades out.
    The base is ``(params.base_x, params.base_y)`` unless ``base`` (e.g. ``state.base``) is given.
    The title names ``policy`` and ``seed`` where given and the enemy's a_max, unless ``title`` is given.
    """
    geo = field_geometry(params, base)
    uav = np.asarray(traj.uav_pos, dtype=float)  # [T+1, k, 2]
    enemy = np.asarray(traj.enemy_pos, dtype=float)  # [T+1, 2]
    n_pos, n_uavs = uav.shape[0], uav.shape[1]
    attack = attack_groups_per_position(traj, geo["length"], n_groups)
    outcome = trajectory_outcome(traj)

    if title is None:
        title = episode_facts(policy, seed, float(np.asarray(params.enemy_max_accel)))
    group_of = np.arange(n_uavs) // UAVS_PER_GROUP
    scene = animation_scene(geo, n_groups, uav, enemy, title, dpi)
    uav_rgba, enemy_rgba = body_colors(n_uavs)
    trail_steps = max(1, int(round(trail_s / dt)))

    images = []
    for i in frame_indices(n_pos, max_frames):
        a = int(attack[i])
        text = f"t = {i * dt:.1f} s, attack group {a}" + (f"  [{outcome}]" if i == n_pos - 1 else "")
        segments, colors = _trail(uav, enemy, i, trail_steps, uav_rgba, enemy_rgba)
        _draw_frame(scene, geo["length"] / n_groups if n_groups > 1 else None, a, group_of == a, uav[i], enemy[i],
                    segments, colors, text)
        images.append(np.asarray(scene.canvas.buffer_rgba())[..., :3].copy())
    scene.fig.clear()

    _write_gif(images, path, fps=fps, hold_last_s=hold_last_s)
    return len(images)


def _draw_frame(scene: _Scene, zone: float | None, attack: int, is_attack, uav, enemy, segments, colors,
                text: str) -> None:
    """Restore the background and draw what moves: the attack group's zone (``zone``: its width, None with one
    group), the trails, the enemy's range, the UAVs (``uav [k, 2]``, the attack group's larger), the enemy, the clock."""
    ax = scene.ax
    scene.canvas.restore_region(scene.background)
    if zone is not None:
        scene.shade.set_x(attack * zone)
        scene.shade.set_facecolor(group_color(attack))
        ax.draw_artist(scene.shade)
    if segments:
        scene.trails.set_segments(segments)
        scene.trails.set_color(colors)
        ax.draw_artist(scene.trails)
    scene.ring.set_center(enemy)
    ax.draw_artist(scene.ring)
    scene.squares.set_offsets(uav)
    scene.squares.set_sizes(np.where(is_attack, 85.0, 35.0))
    scene.squares.set_linewidths(np.where(is_attack, 2.2, 0.5))
    ax.draw_artist(scene.squares)
    scene.enemy_dot.set_offsets(enemy[None])
    ax.draw_artist(scene.enemy_dot)
    scene.clock.set_text(text)
    ax.draw_artist(scene.clock)


def _trail(uav, enemy, i: int, trail_steps: int, uav_rgba, enemy_rgba, n_bands: int = 10):
    """Polylines of every body's last ``trail_steps`` positions up to ``i``, in ``n_bands`` pieces
    whose alpha falls with age. Returns ``(segments, rgba)`` for a LineCollection."""
    start = max(0, i - trail_steps)
    if i <= start:
        return [], np.zeros((0, 4))
    edges = np.unique(np.round(np.linspace(start, i, n_bands + 1)).astype(int))
    segments, colors = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        age = (i - 0.5 * (lo + hi)) / trail_steps  # 0 newest .. 1 oldest
        alpha = float(np.clip(0.9 * (1.0 - age), 0.05, 0.9))
        piece = uav[lo : hi + 1]  # [n, k, 2]
        for j in range(piece.shape[1]):
            segments.append(piece[:, j])
            colors.append((*uav_rgba[j][:3], alpha))
        segments.append(enemy[lo : hi + 1])
        colors.append((*enemy_rgba[:3], alpha))
    return segments, np.array(colors)


def _write_gif(images: list[np.ndarray], path, *, fps: int, hold_last_s: float) -> None:
    """Quantise ``images`` (RGB ``[H, W, 3]``) to one palette and save them as a looping GIF, atomically."""
    if not images:
        raise ValueError("no frames to write")
    sample = np.concatenate([images[j] for j in frame_indices(len(images), 6)], axis=0)
    palette = Image.fromarray(sample).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames = [Image.fromarray(img).quantize(palette=palette, dither=Image.Dither.NONE) for img in images]
    frame_ms = max(20, int(round(1000.0 / max(fps, 1))))
    durations = [frame_ms] * len(frames)
    durations[-1] = max(frame_ms, int(round(1000.0 * hold_last_s)))
    with atomic_path(path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0,
                       optimize=False)
