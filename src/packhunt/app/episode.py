"""One episode of a scripted policy, as ``packhunt simulate`` runs it: its world and start, the run, the files it
writes (the trajectory's ``.npz``, the plots, the GIF, the page) and its summary.

    episode = run_scripted("swarm", policy="formation", seed=2, steps=50, enemy_max_accel=0.6)
    write_files(episode, trajectory="traj.npz", plot="t.png")
    summary(episode)["outcome"]   # 'running', 'success', 'exposed' or 'timeout'

The trajectory file (:func:`save_trajectory`) holds the arrays of :data:`TRAJECTORY_KEYS`: per step ``[T+1, ...]``
positions and velocities, ``[T, ...]`` actions, rewards and attack groups, then the base, ``dt`` and the outcome's
code (:data:`packhunt.sim.outcome.OUTCOME_NAMES`).
"""

from __future__ import annotations

import io
from typing import Any, NamedTuple

import jax
import numpy as np

from packhunt.core.factory import make
from packhunt.core.evaluate import Trajectory, simulate
from packhunt.core.scripted import get_policy
from packhunt.core.sensed_view import sensed_enemy
from packhunt.io import atomic_write_bytes
from packhunt.params import value_text
from packhunt.sim.layout import load_layout
from packhunt.sim.outcome import OUTCOME_NAMES
from packhunt.viz.animate import animate_trajectory
from packhunt.viz.html import write_episode_html
from packhunt.viz.plots import plot_state_curves, plot_trajectory

TRAJECTORY_KEYS = ("uav_pos", "uav_vel", "enemy_pos", "enemy_vel", "actions", "reward", "attack_group", "base", "dt",
                   "outcome")
"""the arrays of a trajectory file, in order."""


class Episode(NamedTuple):
    """An episode that ran: its trajectory, the state it started from, its env and params, and who played it."""

    traj: Trajectory
    start: Any
    env: Any
    params: Any
    policy: str
    seed: int
    ghost: Any = None  # where each UAV senses the enemy, [T+1, k, 2], in an env that senses (the viewer's ghosts)

    @property
    def base(self) -> np.ndarray:
        """our base's position [2]."""
        return np.asarray(self.env.core_state(self.start).base)


def run_scripted(scenario: str = "group", groups: int | None = None, action_space: str = "bio",
                 policy: str = "heuristic", seed: int = 0, steps: int | None = None, init=None,
                 **overrides) -> Episode:
    """One episode of the scripted ``policy`` (:func:`packhunt.core.scripted.get_policy`) in ``make(scenario,
    groups, action_space, **overrides)``, from the layout of ``seed`` or the bodies of the JSON file ``init``, for
    at most ``steps`` (default: until it ends); the layout takes one half of ``PRNGKey(seed)``, the run the other."""
    env, params = make(scenario, groups=groups, action_space=action_space, **overrides)
    scripted = get_policy(policy, env)
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(seed))
    if init:
        _, state = env.reset_to(load_layout(init, env.n_uavs, params), params)
    else:
        _, state = env.reset(key_layout, params)
    n_steps = env.max_steps if steps is None else min(steps, env.max_steps)
    return Episode(simulate(env, params, scripted, key_run, state, n_steps), state, env, params, policy, seed,
                   sensed_enemy(env, params, scripted, key_run, state, n_steps))


def write_files(episode: Episode, trajectory=None, plot=None, curves=None, animate=None, html=None) -> list[str]:
    """The files of ``episode`` asked for: the arrays (:func:`save_trajectory`), the trajectory plot (like Figures
    20/22), the curves of speeds and distances (21/23), the GIF (Videos S1/S2), the page that plays it offline.
    Returns the paths written, in that order."""
    traj, env, params, dt, base = episode.traj, episode.env, episode.params, episode.env.config.dt, episode.base
    if trajectory:
        save_trajectory(trajectory, traj, base, dt)
    run = dict(policy=episode.policy, seed=episode.seed)  # the titles name them and the enemy's a_max
    if plot:
        plot_trajectory(traj, params, env.n_groups, plot, dt=dt, base=base, **run)
    if curves:
        plot_state_curves(traj, env.n_groups, curves, dt=dt, attack_range=float(params.attack_range),
                          enemy_max_accel=float(params.enemy_max_accel), **run)
    if animate:
        animate_trajectory(traj, params, env.n_groups, animate, dt=dt, base=base, **run)
    if html:
        write_episode_html(traj, env, params, html, base=base, ghost=episode.ghost,
                           title=f"packhunt simulate: {env.config.scenario} of {env.n_uavs} UAVs, policy "
                                 f"{episode.policy}, a_max^enemy {float(params.enemy_max_accel):g} m/s\u00b2, seed "
                                 f"{episode.seed}")
    return [str(path) for path in (trajectory, plot, curves, animate, html) if path]


def summary(episode: Episode) -> dict:
    """What ``packhunt simulate --json`` prints: the outcome, its steps and time, who played in which world (where it
    has sensing ranges, ``sensing_ranges`` as ``--param`` writes them and the values this episode drew,
    ``sensing_drawn``), and the bodies at the end."""
    traj, env = episode.traj, episode.env
    return {**_core_summary(episode), **drawn_sensing(env, episode.start), "final": {
        "uav_pos": traj.uav_pos[-1].tolist(),
        "uav_vel": traj.uav_vel[-1].tolist(),
        "enemy_pos": traj.enemy_pos[-1].tolist(),
        "enemy_vel": traj.enemy_vel[-1].tolist(),
    }}


def drawn_sensing(env, start) -> dict:
    """``{"sensing_ranges": {name: "LOW:HIGH"}, "sensing_drawn": {name: value}}`` of an episode that started at
    ``start`` in ``env`` with sensing ranges (the values its reset drew, :func:`packhunt.sim.sensing.draw`; the delay
    in s); ``{}`` without ranges."""
    ranges = env.config.sensing_ranges
    if not ranges:
        return {}
    drawn = env.core_state(start).sensing.drawn
    return {"sensing_ranges": {name: value_text((low, high)) for name, low, high in ranges},
            "sensing_drawn": {name: round(float(value), 6) for name, value in sorted(drawn.items())}}


def _core_summary(episode: Episode) -> dict:
    traj, env = episode.traj, episode.env
    return {
        "outcome": OUTCOME_NAMES[traj.outcome],
        "steps": traj.steps,
        "time_s": round(traj.steps * env.config.dt, 6),
        "scenario": env.config.scenario,
        "groups": env.n_groups,
        "action_space": env.config.action_space,
        "policy": episode.policy,
        "seed": episode.seed,
        "enemy_max_accel": float(episode.params.enemy_max_accel),
    }


def save_trajectory(path, traj: Trajectory, base, dt: float) -> None:
    """The trajectory file: the arrays of :data:`TRAJECTORY_KEYS` as one ``.npz``, written atomically."""
    arrays = {name: getattr(traj, name) for name in TRAJECTORY_KEYS[:7]}
    buf = io.BytesIO()
    np.savez(buf, **arrays, base=base, dt=np.float64(dt), outcome=np.int32(traj.outcome))
    atomic_write_bytes(path, buf.getvalue())
