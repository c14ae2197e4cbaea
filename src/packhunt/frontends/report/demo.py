"""Figures 20-23 and the two GIFs: one episode of the flagship's group and of its swarm, drawn, with the facts the
report checks against the paper's §4.3."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from packhunt.app import trained
from packhunt.app.paper import PAPER_GROUP_DEMO_TIME_S, PAPER_SWARM_DEMO_TIME_S
from packhunt.core.evaluate import simulate
from packhunt.frontends.report.config import REPORT_WORLD, ReportConfig
from packhunt.params import UAVS_PER_GROUP
from packhunt.sim.outcome import OUTCOME_NAMES, Outcome
from packhunt.viz.animate import animate_trajectory
from packhunt.viz.html import write_episode_html
from packhunt.viz.plots import plot_state_curves, plot_trajectory


def demos(cfg: ReportConfig, out: Path, group_folder: str, swarm_folder: str):
    """Figures 20-23 and the two GIFs; returns the facts the report checks against §4.3."""
    return {"group": _group_demo(cfg, out, group_folder), "swarm": _swarm_demo(cfg, out, swarm_folder)}


def _group_demo(cfg: ReportConfig, out: Path, folder: str) -> dict:
    """Figures 20-21 and the group's GIF: the flagship at a_max 0.45."""
    learned = trained.load(folder)
    env, params = learned.play_env("group", world=REPORT_WORLD, enemy_max_accel=0.45)  # its obs_stack's env
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(cfg.seed))
    _, state = env.reset(key_layout, params)
    traj = simulate(env, params, learned.policy(env), key_run, state)
    _draw_episode(traj, state, env, params, out, ("fig20_group_trajectory.png", "fig21_group_curves.png",
                                                  "group_episode.gif", "group_episode.html"), cfg,
                  f"Figures 20-21: {folder}, group of 4, a_max^enemy 0.45 m/s\u00b2, layout seed {cfg.seed}",
                  (folder, cfg.seed))
    return dict(seed=cfg.seed, outcome=OUTCOME_NAMES[traj.outcome], time_s=traj.steps * env.config.dt,
                surround=_surround(traj), paper_time_s=PAPER_GROUP_DEMO_TIME_S)


def _swarm_demo(cfg: ReportConfig, out: Path, folder: str) -> dict:
    """Figures 22-23 and the swarm's GIF: the first seed where the enemy breaks through group 2 and group 1 intercepts
    (counted from 0; the paper's groups 3 and 2), as in the paper (else the first seed searched)."""
    learned = trained.load(folder, 0)
    env, params = learned.play_env("swarm", 3, world=REPORT_WORLD, enemy_max_accel=0.75)  # its obs_stack's env
    chosen_policy = learned.policy(env)
    chosen, first = None, None
    for seed in range(cfg.seed, cfg.seed + cfg.demo_seeds):
        key_layout, key_run = jax.random.split(jax.random.PRNGKey(seed))
        _, state = env.reset(key_layout, params)
        traj = simulate(env, params, chosen_policy, key_run, state)
        first = first or (seed, state, traj)
        groups = list(dict.fromkeys(int(g) for g in traj.attack_group))
        if traj.outcome == Outcome.SUCCESS and groups[:2] == [2, 1] and int(traj.attack_group[-1]) == 1:
            chosen = (seed, state, traj)
            break
    seed, state, traj = chosen or first
    _draw_episode(traj, state, env, params, out, ("fig22_swarm_trajectory.png", "fig23_swarm_curves.png",
                                                  "swarm_episode.gif", "swarm_episode.html"), cfg,
                  f"Figures 22-23: {folder}, swarm of 12, a_max^enemy 0.75 m/s\u00b2, layout seed {seed}", (folder, seed))
    handovers = list(dict.fromkeys(int(g) for g in traj.attack_group))  # groups count from 0
    return dict(seed=seed, outcome=OUTCOME_NAMES[traj.outcome], time_s=traj.steps * env.config.dt,
                attack_groups=handovers, found=chosen is not None, searched=cfg.demo_seeds,
                paper_time_s=PAPER_SWARM_DEMO_TIME_S)


def _draw_episode(traj, state, env, params, out: Path, figures: tuple[str, str, str, str], cfg: ReportConfig,
                  title: str, who: tuple[str, int]) -> None:
    """The trajectory figure, the curves figure, the GIF and the browser page (titled ``title``) of one episode,
    named ``figures``; their titles name the policy and the layout seed, ``who``."""
    dt, base, groups = env.config.dt, np.asarray(env.core_state(state).base), env.n_groups
    policy_name, seed = who
    plot_trajectory(traj, params, groups, out / figures[0], dt=dt, base=base, policy=policy_name, seed=seed)
    plot_state_curves(traj, groups, out / figures[1], dt=dt, attack_range=float(params.attack_range),
                      policy=policy_name, seed=seed, enemy_max_accel=float(params.enemy_max_accel))
    animate_trajectory(traj, params, groups, out / figures[2], dt=dt, max_frames=cfg.gif_frames, base=base,
                       policy=policy_name, seed=seed)
    write_episode_html(traj, env, params, out / figures[3], base=base, title=title)


def _surround(traj) -> dict:
    """At the last step, the largest angular gap between the four UAVs seen from the enemy: < 180 degrees means
    they surround it (the paper's U-shaped closing formation ends as a ring)."""
    rel = np.asarray(traj.uav_pos[-1][:UAVS_PER_GROUP]) - np.asarray(traj.enemy_pos[-1])
    angles = np.sort(np.degrees(np.arctan2(rel[:, 1], rel[:, 0])))
    gaps = np.diff(np.concatenate([angles, angles[:1] + 360.0]))
    return dict(max_gap_deg=float(gaps.max()), surrounded=bool(gaps.max() < 180.0))
