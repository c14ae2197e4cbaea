"""An animated GIF of one episode, after the paper's Videos S1/S2.

The static background (field, base with the enemy's detection circle, zones, legend) is drawn
once on an Agg canvas; each frame restores it and draws only what moves (the attack group's
shaded zone, fading trails, UAV squares, the enemy with its attack-range circle, the clock), then
the RGB frames are quantised to one shared palette and written with Pillow.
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

from packhunt import swarm
from packhunt.io import atomic_path
from packhunt.params import UAVS_PER_GROUP
from packhunt.viz.plots import (
    ENEMY_COLOR,
    draw_background,
    field_geometry,
    figure_size,
    group_color,
    legend_handles,
    trajectory_outcome,
)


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


def _scene(geo: dict, n_groups: int, uav, enemy, uav_rgba, enemy_rgba, dpi: int) -> _Scene:
    """Draw the static background (field, base, zones, legend) once and add the animated artists."""
    fig = Figure(figsize=figure_size(geo["length"], geo["width"], height=5.0, extra_width=2.3), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_background(ax, geo, n_groups)
    ax.legend(handles=legend_handles(n_groups)[:-2], loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9,
              frameon=False)
    ax.set_title(" ")  # room for the clock above the axes
    fig.tight_layout()

    shade = Rectangle((0.0, 0.0), geo["length"] / n_groups, geo["width"], facecolor="0.5", alpha=0.12,
                      edgecolor="none", zorder=0.5, animated=True)
    ax.add_patch(shade)
    trails = LineCollection([], linewidths=1.6, capstyle="round", zorder=2, animated=True)
    ax.add_collection(trails)
    squares = ax.scatter(uav[0, :, 0], uav[0, :, 1], marker="s", s=40, c=uav_rgba, edgecolors="black", zorder=4,
                         animated=True)
    ring = Circle(enemy[0], geo["attack_range"], fill=False, edgecolor=ENEMY_COLOR, linestyle="--", linewidth=1.2,
                  zorder=3, animated=True)
    ax.add_patch(ring)
    enemy_dot = ax.scatter([enemy[0, 0]], [enemy[0, 1]], marker="o", s=70, c=[enemy_rgba], edgecolors="black",
                           linewidths=0.6, zorder=5, animated=True)
    clock = ax.text(0.0, 1.015, "", transform=ax.transAxes, ha="left", va="bottom", fontsize=12, animated=True)

    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    return _Scene(fig, canvas, ax, background, shade, trails, squares, ring, enemy_dot, clock)


def animate_trajectory(traj, params, n_groups: int, path, dt: float = 0.2, max_frames: int = 150, fps: int = 15,
                       *, base=None, trail_s: float = 12.0, dpi: int = 80, hold_last_s: float = 1.5) -> int:
    """Write an animated GIF of ``traj`` at ``path``; returns the number of frames rendered.

    Frames are ``max_frames`` at most, evenly subsampled, the last position always included (and
    held ``hold_last_s`` seconds). The attack group's UAVs are drawn larger with a thick edge and
    its zone is shaded; each body leaves a trail of the last ``trail_s`` seconds that fades out.
    The base is ``(params.base_x, params.base_y)`` unless ``base`` (e.g. ``state.base``) is given.
    """
    geo = field_geometry(params, base)
    uav = np.asarray(traj.uav_pos, dtype=float)  # [T+1, k, 2]
    enemy = np.asarray(traj.enemy_pos, dtype=float)  # [T+1, 2]
    n_pos, n_uavs = uav.shape[0], uav.shape[1]
    attack = attack_groups_per_position(traj, geo["length"], n_groups)
    outcome = trajectory_outcome(traj)

    group_of = np.arange(n_uavs) // UAVS_PER_GROUP
    uav_rgba = np.array([to_rgba(group_color(g)) for g in group_of])
    enemy_rgba = np.array(to_rgba(ENEMY_COLOR))
    scene = _scene(geo, n_groups, uav, enemy, uav_rgba, enemy_rgba, dpi)
    trail_steps = max(1, int(round(trail_s / dt)))

    images = []
    for i in frame_indices(n_pos, max_frames):
        a = int(attack[i])
        text = f"t = {i * dt:.1f} s, attack group {a + 1}" + (f"  [{outcome}]" if i == n_pos - 1 else "")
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
