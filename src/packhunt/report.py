"""The reproduction report: Tables 3-5 and Figures 17-23 of the paper, ours beside the paper's, and beyond.

``packhunt reproduce`` (``make reproduce``) evaluates the shipped checkpoints (no training) and writes
``results/REPORT.md`` with its images beside it. Every number in the report is computed by this run;
the paper's numbers are the constants below, copied from its Tables 3-5 and §4.3.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from packhunt import policy
from packhunt.env import make
from packhunt.evaluate import evaluate_grid, simulate, summarize_results
from packhunt.io import atomic_write_text, read_csv_rows
from packhunt.params import ACTION_SPACES, UAVS_PER_GROUP, ConfigError
from packhunt.policies import get_policy
from packhunt.results import format_cell, outcome_share, pct, seconds
from packhunt.sim.outcome import OUTCOME_NAMES, Outcome
from packhunt.viz.animate import animate_trajectory
from packhunt.viz.plots import plot_state_curves, plot_trajectory
from packhunt.viz.success import Curve, plot_scale, plot_success_vs_ratio
from packhunt.viz.training import plot_figure17

PAPER_ACCELS = (0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9)
PAPER_TABLE3 = {"original": 0.89, "bio": 0.97}  # final success after 45,000 training episodes
PAPER_TABLE4 = dict(zip(PAPER_ACCELS, (0.97, 0.97, 0.90, 0.88, 0.78, 0.63, 0.50, 0.36, 0.10, 0.02)))  # attack group
PAPER_TABLE5 = dict(zip(PAPER_ACCELS, (1.00, 1.00, 0.96, 0.96, 0.95, 0.94, 0.91, 0.82, 0.69, 0.53)))  # swarm of 12
PAPER_GROUP_DEMO_TIME_S = 26.0  # §4.3, Figures 20/21
PAPER_SWARM_DEMO_TIME_S = 47.0  # §4.3, Figures 22/23


@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """What ``packhunt reproduce`` evaluates; the defaults are the report's."""

    out: str = "results"
    """folder of REPORT.md and its images."""
    episodes: int = 1000
    """fresh episodes per cell of Tables 3-5 and the ablations."""
    seed: int = 0
    """PRNG seed of the evaluation episodes (the same episodes for every policy)."""
    bio: str = "checkpoints/bio"
    """run folder of the paper-faithful bio-inspired policy (trained on the paper's layout at 0.45)."""
    original: str = "checkpoints/original"
    """run folder of the original-action-space policy."""
    beyond: str = "checkpoints/bio-swarm"
    """run folder of the beyond-the-paper policy (randomised layout and enemy a_max during training); its seed with
    the best held-out score of its own training run is used."""
    enemy_max_accels: tuple = PAPER_ACCELS
    """enemy a_max of Tables 4 and 5 [m/s^2]."""
    scale_groups: tuple = (2, 3, 4, 6, 8, 12)
    """swarm sizes of the scale study, in groups of 4."""
    scale_enemy_max_accels: tuple = (0.6, 0.75, 0.9)
    """enemy a_max of the scale study and of the backup ablation [m/s^2]."""
    scale_episodes: int = 100
    """episodes per cell of the scale study."""
    demo_seeds: int = 40
    """seeds searched for the swarm demo's handover episode."""
    gif_frames: int = 120
    """frames of each animated GIF at most."""
    baselines: tuple = ("formation", "heuristic")
    """scripted policies evaluated beside ours (bio-inspired space)."""
    ablations: str = "docs/ablations"
    """folder of the training ablations' results (``make ablation-reward``, ``make ablation-grouping``): they
    need training runs of their own, so the report shows their committed tables rather than rerunning them."""

    def validate(self) -> "ReportConfig":
        for name in ("episodes", "scale_episodes", "demo_seeds", "gif_frames"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} = {value!r} is out of range; allowed: an integer >= 1")
        for name in ("enemy_max_accels", "scale_enemy_max_accels"):
            if not getattr(self, name) or min(getattr(self, name)) <= 0:
                raise ConfigError(f"{name} = {getattr(self, name)!r} is out of range; allowed: a non-empty list of numbers > 0")
        if not self.scale_groups or min(self.scale_groups) < 2:
            raise ConfigError(f"scale_groups = {self.scale_groups} is out of range; allowed: integers >= 2")
        for name in ("bio", "original", "beyond"):
            if not Path(getattr(self, name)).exists():
                raise ConfigError(f"{name} = {getattr(self, name)!r}: no such run folder or checkpoint")
        return self


class _Stages:
    """Times each stage and prints it as it ends."""

    def __init__(self, echo):
        self.echo, self.times, self.t0 = echo, {}, time.perf_counter()

    def run(self, name, fn, *args, **kwargs):
        start = time.perf_counter()
        result = fn(*args, **kwargs)
        self.times[name] = time.perf_counter() - start
        self.echo(f"[{time.perf_counter() - self.t0:6.1f} s] {name}: {self.times[name]:.1f} s")
        return result


def _greedy_grid(learned: policy.TrainedPolicy, env, params, cfg: ReportConfig, enemy_max_accels, episodes=None):
    """The report's cells of a learned policy: greedy, on the report's episodes."""
    return learned.grid(env, params, "greedy", cfg.seed, episodes or cfg.episodes, enemy_max_accels)


def scale_t_max(groups: int, base_t_max: float = 500.0) -> float:
    """t_max of a swarm of ``groups``: the paper's 500 s up to its 175 m field (3 groups), then in proportion."""
    return base_t_max * max(1.0, groups / 3.0)


# -- stages ---------------------------------------------------------------------------------------
def table3(cfg: ReportConfig):
    """Final training success of both spaces (their logs) and a fresh greedy evaluation of every seed at 0.45."""
    rows = []
    for space, folder in (("original", cfg.original), ("bio", cfg.bio)):
        config = policy.load(folder).config
        ppo = [r for r in read_csv_rows(Path(folder) / "metrics.csv") if r.get("phase", "ppo") == "ppo"]
        last_chunk = max(int(r["chunk"]) for r in ppo)
        last = [r for r in ppo if int(r["chunk"]) == last_chunk]
        episodes = sum(int(r["episodes"]) for r in last)
        logged = sum(float(r["success_rate"]) * int(r["episodes"]) for r in last) / max(episodes, 1)
        env, params = make("group", action_space=config.action_space)
        fresh = []
        for i in range(config.num_seeds):
            cell = _greedy_grid(policy.load(folder, i), env, params, cfg, [0.45])[0]
            fresh.append(dict(cell, seed_index=i, train_seed=config.seed + i))
        rows.append(dict(space=space, folder=str(folder), seeds=config.num_seeds, env_steps=int(last[0]["env_steps"]),
                         logged_success=logged, logged_episodes=episodes, fresh=fresh, paper=PAPER_TABLE3[space]))
    return rows


def success_vs_accel(cfg: ReportConfig, scenario: str, groups: int):
    """Every policy of Tables 4/5 over ``cfg.enemy_max_accels``: {label: [cells]}."""
    out = {}
    env, params = make(scenario, groups=groups, action_space="bio")
    for label, folder, index in (("ours (paper layout, a_max 0.45)", cfg.bio, 0),
                                 ("ours, beyond (randomised layout and a_max)", cfg.beyond, None)):
        learned = policy.load(folder, index)
        space_env, space_params = make(scenario, groups=groups, action_space=learned.config.action_space)
        out[label] = _greedy_grid(learned, space_env, space_params, cfg, cfg.enemy_max_accels)
    for name in cfg.baselines:
        out[f"scripted {name}"] = evaluate_grid(env, params, get_policy(name, env), cfg.seed, cfg.episodes,
                                                cfg.enemy_max_accels)
    return out


def scale_study(cfg: ReportConfig, folder: str):
    """Swarm success vs number of groups with the policy trained on 4, and the evaluation's cost per UAV-step."""
    learned = policy.load(folder, None)
    accels = cfg.scale_enemy_max_accels
    rows = []
    for g in cfg.scale_groups:
        env, params = make("swarm", groups=g, action_space=learned.config.action_space, t_max=scale_t_max(g))
        args = (params, jax.random.PRNGKey(cfg.seed), learned.actor_params, jnp.asarray(accels, jnp.float32))
        static = dict(env=env, actor_spec=learned.spec, mode="greedy", n_episodes=cfg.scale_episodes, lanes=None)
        t0 = time.perf_counter()
        compiled = policy.actor_episode_grid.lower(*args, **static).compile()
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = jax.block_until_ready(compiled(*args))
        run_s = time.perf_counter() - t0
        outcome, steps = np.asarray(result.outcome), np.asarray(result.steps)
        uav_steps = float(steps.sum()) * env.n_uavs
        for i, a in enumerate(accels):
            cell = summarize_results(outcome[i], steps[i], env.config.dt)
            rows.append(dict(cell, groups=g, uavs=env.n_uavs, field_length=float(params.field_length),
                             t_max=env.config.t_max, enemy_max_accel=float(a), run_s=run_s, compile_s=compile_s,
                             ns_per_uav_step=1e9 * run_s / uav_steps))
    return rows


def backup_ablation(cfg: ReportConfig, folder: str, table5=None):
    """The swarm of 12 with its backup groups under the PD controller (eqs 17-20) vs left where they start.

    The PD cells are Table 5's own where it has them (the same policy and episodes give the same results)."""
    learned = policy.load(folder, None)
    accels = cfg.scale_enemy_max_accels
    out = {}
    for label, gains in (("PD backups (eqs 17-20)", {}), ("static backups (k_p = k_d = 0)", dict(pd_kp=0.0, pd_kd=0.0))):
        known = {round(c["enemy_max_accel"], 4): c for c in (table5 or [])}
        if not gains and all(round(a, 4) in known for a in accels):
            out[label] = [known[round(a, 4)] for a in accels]
            continue
        env, params = make("swarm", groups=3, action_space=learned.config.action_space, **gains)
        out[label] = _greedy_grid(learned, env, params, cfg, accels)
    return out


def _draw_episode(traj, state, env, params, out: Path, figures: tuple[str, str, str], cfg: ReportConfig) -> None:
    """The trajectory figure, the curves figure and the GIF of one episode, named ``figures``."""
    dt, base, groups = env.config.dt, np.asarray(state.base), env.n_groups
    plot_trajectory(traj, params, groups, out / figures[0], dt=dt, base=base)
    plot_state_curves(traj, groups, out / figures[1], dt=dt, attack_range=float(params.attack_range))
    animate_trajectory(traj, params, groups, out / figures[2], dt=dt, max_frames=cfg.gif_frames, base=base)


def _group_demo(cfg: ReportConfig, out: Path, folder: str) -> dict:
    """Figures 20-21 and the group's GIF: the paper-faithful policy at a_max 0.45."""
    learned = policy.load(folder)
    env, params = make("group", action_space=learned.config.action_space, enemy_max_accel=0.45)
    env = learned.wrap(env)  # the env of its obs_stack (env itself for 1)
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(cfg.seed))
    _, state = env.reset(key_layout, params)
    traj = simulate(env, params, learned.policy(env), key_run, state)
    _draw_episode(traj, state, env, params, out, ("fig20_group_trajectory.png", "fig21_group_curves.png",
                                                  "group_episode.gif"), cfg)
    return dict(seed=cfg.seed, outcome=OUTCOME_NAMES[traj.outcome], time_s=traj.steps * env.config.dt,
                surround=_surround(traj), paper_time_s=PAPER_GROUP_DEMO_TIME_S)


def _swarm_demo(cfg: ReportConfig, out: Path, folder: str) -> dict:
    """Figures 22-23 and the swarm's GIF: the first seed where the enemy breaks through group 3 and group 2
    intercepts, as in the paper (else the first seed searched)."""
    learned = policy.load(folder, None)
    env, params = make("swarm", groups=3, action_space=learned.config.action_space, enemy_max_accel=0.75)
    env = learned.wrap(env)  # the env of its obs_stack (env itself for 1)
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
                                                  "swarm_episode.gif"), cfg)
    handovers = [int(g) + 1 for g in dict.fromkeys(int(g) for g in traj.attack_group)]
    return dict(seed=seed, outcome=OUTCOME_NAMES[traj.outcome], time_s=traj.steps * env.config.dt,
                attack_groups=handovers, found=chosen is not None, searched=cfg.demo_seeds,
                paper_time_s=PAPER_SWARM_DEMO_TIME_S)


def demos(cfg: ReportConfig, out: Path, group_folder: str, swarm_folder: str):
    """Figures 20-23 and the two GIFs; returns the facts the report checks against §4.3."""
    return {"group": _group_demo(cfg, out, group_folder), "swarm": _swarm_demo(cfg, out, swarm_folder)}


def _surround(traj) -> dict:
    """At the last step, the largest angular gap between the four UAVs seen from the enemy: < 180 degrees means
    they surround it (the paper's U-shaped closing formation ends as a ring)."""
    rel = np.asarray(traj.uav_pos[-1][:UAVS_PER_GROUP]) - np.asarray(traj.enemy_pos[-1])
    angles = np.sort(np.degrees(np.arctan2(rel[:, 1], rel[:, 0])))
    gaps = np.diff(np.concatenate([angles, angles[:1] + 360.0]))
    return dict(max_gap_deg=float(gaps.max()), surrounded=bool(gaps.max() < 180.0))


# -- figures 18/19 and the scale plot: cells to arrays ------------------------------------------------------
def _curve(cells, x_key: str = "enemy_max_accel") -> Curve:
    return Curve(np.asarray([c[x_key] for c in cells]), np.asarray([c["success_rate"] for c in cells]),
                 np.asarray([c["ci95"][0] for c in cells]), np.asarray([c["ci95"][1] for c in cells]))


def plot_table_figure(curves: dict, paper: dict, path, title: str) -> None:
    """Figure 18 or 19 from a table's cells ``{label: [cells]}`` and the paper's ``{a_max: rate}``."""
    accels = sorted(paper)
    plot_success_vs_ratio({label: _curve(cells) for label, cells in curves.items()}, accels,
                          [paper[a] for a in accels], path, title)


def plot_scale_figure(rows, path) -> None:
    """The scale study's figure from its rows: success per enemy a_max against the size, and the cost."""
    curves = {a: _curve([r for r in rows if r["enemy_max_accel"] == a], "uavs")
              for a in sorted({r["enemy_max_accel"] for r in rows})}
    per_size = {r["uavs"]: r["ns_per_uav_step"] for r in rows}
    plot_scale(curves, list(per_size), list(per_size.values()), path)


# -- the report ------------------------------------------------------------------------------------------------
def _table_vs_paper(curves: dict, paper: dict) -> list[str]:
    labels = list(curves)
    lines = ["| enemy a_max [m/s²] | ratio | paper | " + " | ".join(labels) + " |",
             "|---:|---:|---:|" + "---|" * len(labels)]
    for i, a in enumerate(curves[labels[0]]):
        accel = a["enemy_max_accel"]
        ref = paper.get(round(accel, 4))
        cells = []
        for label in labels:
            c = curves[label][i]
            diff = "" if ref is None else f" ({100 * (c['success_rate'] - ref):+.1f})"
            cells.append(format_cell(c) + diff)
        lines.append(f"| {accel:.2f} | {accel / 0.3:.2f} | {pct(ref)} | " + " | ".join(cells) + " |")
    return lines


def _targets(curves: dict, paper: dict, point: float, point_target: float, high=None) -> list[str]:
    """Per policy: every row at or above the paper's (a 100% row needs >= 99%) and the named targets."""
    out = []
    for label, cells in curves.items():
        by = {round(c["enemy_max_accel"], 4): c["success_rate"] for c in cells}
        below = [a for a in by if a in paper and by[a] < (0.99 if paper[a] >= 1.0 else paper[a])]
        checks = [f"no row below the paper's: {'yes' if not below else 'no (' + ', '.join(f'{a:g}' for a in below) + ')'}"]
        if point in by:
            checks.append(f"≥ {point_target:.0%} at {point:g}: {'yes' if by[point] >= point_target else 'no'} ({pct(by[point])})")
        if high and high[0] in by:
            checks.append(f"≥ {high[1]:.0%} at {high[0]:g}: {'yes' if by[high[0]] >= high[1] else 'no'} ({pct(by[high[0]])})")
        out.append(f"- **{label}**: " + "; ".join(checks))
    return out


def write_report(out: Path, cfg: ReportConfig, data: dict, times: dict, command: str) -> Path:
    t3, t4, t5 = data["table3"], data["table4"], data["table5"]
    lines = [
        "# packhunt: reproduction of Wang et al. (2023), Tables 3-5 and Figures 17-23",
        "",
        f"Written by `{command}`. Every number below was computed by that run from the shipped checkpoints "
        f"(`{cfg.bio}`, `{cfg.original}`, `{cfg.beyond}`); the paper's numbers are copied from its tables. "
        f"Episodes: {cfg.episodes} a cell (episode seed {cfg.seed}; the same episodes for every policy of a table); "
        "intervals are Wilson 95%. Our UAVs' a_max is 0.3 m/s² (Table 1), so the ratio is a_max^enemy / 0.3. "
        "Learned policies act greedily (argmax). The paper-faithful policy is seed 0 of its run; the beyond-the-paper "
        "policy is the seed of its run that scored best on that run's own held-out episodes (not these).",
        "",
        "## Table 3: final success rate of the two action spaces",
        "",
        "| action space | paper | ours: training log (last chunk) | ours: fresh greedy evaluation at a_max 0.45, per seed |",
        "|---|---:|---:|---|",
    ]
    for r in t3:
        fresh = ", ".join(f"seed {f['train_seed']}: {format_cell(f)}" for f in r["fresh"])
        lines.append(f"| {r['space']} | {pct(r['paper'])} | {pct(r['logged_success'])} over {r['logged_episodes']} "
                     f"sampled episodes, {r['seeds']} seeds, {r['env_steps'] / 1e6:.2f}M env-steps | {fresh} |")
    lines += ["", "The training log counts the training episodes of the last PPO chunk (sampled actions) of all seeds.", ""]
    lines += ["## Table 4: the attack group of 4 vs the enemy's a_max (Figure 18)", ""]
    lines += _table_vs_paper(t4, PAPER_TABLE4)
    lines += ["", "Brackets after a cell: ours minus the paper's, in percentage points.", "", "Targets (issue 5):"]
    lines += _targets(t4, PAPER_TABLE4, 0.75, 0.75)
    lines += ["", "![Figure 18](fig18_group_success.png)", ""]
    lines += ["## Table 5: the swarm of 12 in 3 groups vs the enemy's a_max (Figure 19)", ""]
    lines += _table_vs_paper(t5, PAPER_TABLE5)
    lines += ["", "Targets (issue 5):"]
    lines += _targets(t5, PAPER_TABLE5, 0.75, 0.95, high=(0.9, 0.75))
    lines += ["", "![Figure 19](fig19_swarm_success.png)", ""]
    lines += _figure17_section(data)
    lines += _demo_section(data["demos"])
    lines += _scale_section(data["scale"], cfg)
    lines += _ablation_section(data, cfg)
    lines += ["## Stage times (this run)", "", "| stage | seconds |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in times.items()]
    lines += [f"| total | {sum(times.values()):.1f} |", ""]
    path = out / "REPORT.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    atomic_write_text(out / "report.json", json.dumps(dict(config=dataclasses.asdict(cfg), times=times, **data),
                                                      indent=1, default=float))
    return path


def _figure17_section(data) -> list[str]:
    f = data["figure17"]
    lines = ["## Figure 17: training curves", "", "![Figure 17](fig17_training.png)", "",
             "The paper's facts, checked on the held-out greedy success of each run (mean over its seeds):", ""]
    early, end = f["early"], f["end"]
    slower = early["bio"] < early["original"]
    higher = end["bio"] > end["original"]
    lines.append(f"- bio-inspired slower early: {'yes' if slower else 'no'} (mean of the first quarter of the evaluations: "
                 f"bio {pct(early['bio'])}, original {pct(early['original'])})")
    lines.append(f"- bio-inspired higher at the end: {'yes' if higher else 'no'} (mean of the last quarter: "
                 f"bio {pct(end['bio'])}, original {pct(end['original'])})")
    lines += ["", "Both runs start from a scripted teacher (DAgger, shaded), so their early curves say little about "
              "exploration from scratch, which is what the paper's figure shows.", ""]
    return lines


def _demo_section(d) -> list[str]:
    g, s = d["group"], d["swarm"]
    lines = ["## Figures 20-23: demonstrations", "",
             f"Group of 4, a_max^enemy = 0.45, layout seed {g['seed']}: **{g['outcome']}** after {g['time_s']:.1f} s "
             f"(paper: interception near {g['paper_time_s']:.0f} s; ours {g['time_s'] - g['paper_time_s']:+.1f} s). "
             f"At the end the UAVs' largest angular gap round the enemy is {g['surround']['max_gap_deg']:.0f}° "
             f"({'they surround it' if g['surround']['surrounded'] else 'they do not surround it'}; the paper describes "
             "a U-shaped formation closing round the enemy).", "",
             "![Figure 20](fig20_group_trajectory.png)", "", "![Figure 21](fig21_group_curves.png)", "",
             "![group episode](group_episode.gif)", ""]
    found = ("found" if s["found"] else f"not found in {s['searched']} seeds; shown: the first seed")
    lines += [f"Swarm of 12, a_max^enemy = 0.75, layout seed {s['seed']} (an episode where the enemy breaks through "
              f"group 3 and group 2 intercepts, as in the paper: {found}): **{s['outcome']}** after {s['time_s']:.1f} s "
              f"(paper: near {s['paper_time_s']:.0f} s; ours {s['time_s'] - s['paper_time_s']:+.1f} s); attack groups in "
              f"order: {' → '.join(map(str, s['attack_groups']))}.", "",
              "![Figure 22](fig22_swarm_trajectory.png)", "", "![Figure 23](fig23_swarm_curves.png)", "",
              "![swarm episode](swarm_episode.gif)", ""]
    return lines


def _scale_section(rows, cfg) -> list[str]:
    lines = ["## Scale: swarm success vs number of groups", "",
             f"The beyond-the-paper policy (trained on 4) plays the attack group; the field grows 58.3 m a zone and "
             f"t_max = 500 s x max(1, G / 3). {cfg.scale_episodes} episodes a cell; failures split into exposed and "
             "timeout. Cost: the wall-clock of each size's program (all its cells, compiled beforehand) over the "
             "UAV-steps its episodes took.", "",
             "| groups | UAVs | field [m] | t_max [s] | enemy a_max | success | exposed | timeout | mean t [s] | ns / UAV-step |",
             "|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['groups']} | {r['uavs']} | {r['field_length']:.1f} | {r['t_max']:.0f} | {r['enemy_max_accel']:g} | "
                     f"{format_cell(r)} | {outcome_share(r, 'exposed')} | {outcome_share(r, 'timeout')} | "
                     f"{seconds(r['mean_time_s'])} | {r['ns_per_uav_step']:.0f} |")
    cost = {r["uavs"]: r["ns_per_uav_step"] for r in rows}
    if 12 in cost:
        ratios = {u: c / cost[12] for u, c in cost.items()}
        worst = max(ratios.values())
        lines += ["", "Cost per UAV-step relative to 12 UAVs: " + ", ".join(f"{u}: {x:.2f}x" for u, x in ratios.items())
                  + f"; target (no size above 1.5x): {'yes' if worst <= 1.5 else 'no'}. The cost falls with size because "
                  "each step's fixed overhead (the loop, the queue, one actor call per attack group) is shared by more UAVs."]
    lines += ["", "![scale](scale.png)", ""]
    return lines


def _ablation_section(data, cfg) -> list[str]:
    lines = ["## The paper's claims, tested", ""]
    t3 = {r["space"]: r for r in data["table3"]}
    lines += ["**Bio-inspired vs original action space** (Table 3's claim; 3 training seeds each, fresh greedy episodes "
              "at 0.45, above): " + "; ".join(
                  f"{s}: " + ", ".join(pct(f["success_rate"]) for f in t3[s]["fresh"]) for s in ACTION_SPACES) + ".", ""]
    lines += ["**Backup groups under the PD controller vs static** (swarm of 12, the beyond-the-paper policy):", "",
              "| backups | " + " | ".join(f"a_max {a:g}" for a in cfg.scale_enemy_max_accels) + " |",
              "|---|" + "---|" * len(cfg.scale_enemy_max_accels)]
    for label, cells in data["backups"].items():
        lines.append(f"| {label} | " + " | ".join(format_cell(c) for c in cells) + " |")
    lines += [""]
    for name, title, target in TRAINING_ABLATIONS:
        lines += _training_ablation(Path(cfg.ablations), name, title, target)
    return lines


# The ablations that train: (results file stem, title, make target).
TRAINING_ABLATIONS = (
    ("reward", "Dense vs sparse reward (§3.3.3), PPO from scratch, group of 4 at a_max 0.45", "ablation-reward"),
    ("grouping", "Grouping vs one MAPPO policy trained directly on 8 and 12 UAVs (§3.2), a_max 0.45",
     "ablation-grouping"),
)


def _training_ablation(folder: Path, name: str, title: str, target: str) -> list[str]:
    """The committed table of a training ablation, with the command that made it; or why it is missing."""
    table, results = folder / f"{name}.md", folder / f"{name}.json"
    if not (table.exists() and results.exists()):
        return [f"**{title}**: no results in {folder} (run `make {target}`).", ""]
    command = json.loads(results.read_text()).get("command", f"make {target}")
    return [f"**{title}** (from `{results}`, made by `make {target}`, i.e. `{command}`; not rerun by this report):",
            "", table.read_text().rstrip(), ""]


def build_report(cfg: ReportConfig, echo=print, command: str = "packhunt reproduce") -> Path:
    """Run every stage and write ``cfg.out/REPORT.md``; returns its path."""
    cfg = cfg.validate()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    stages = _Stages(echo)
    data = {}
    data["table3"] = stages.run("Table 3 (both spaces, every seed)", table3, cfg)
    data["table4"] = stages.run("Table 4 (group sweep)", success_vs_accel, cfg, "group", 1)
    data["table5"] = stages.run("Table 5 (swarm sweep)", success_vs_accel, cfg, "swarm", 3)

    def figures():
        plot_table_figure(data["table4"], PAPER_TABLE4, out / "fig18_group_success.png",
                          "Figure 18: attack group of 4 vs the enemy's acceleration")
        plot_table_figure(data["table5"], PAPER_TABLE5, out / "fig19_swarm_success.png",
                          "Figure 19: swarm of 12 (3 groups) vs the enemy's acceleration")
        runs = {"bio-inspired": Path(cfg.bio) / "metrics.csv", "original": Path(cfg.original) / "metrics.csv"}
        plot_figure17(runs, out / "fig17_training.png")
        data["figure17"] = _figure17_facts(runs)

    stages.run("Figures 17-19", figures)
    data["demos"] = stages.run("Figures 20-23 and GIFs", demos, cfg, out, cfg.bio, cfg.beyond)
    data["scale"] = stages.run("scale study", scale_study, cfg, cfg.beyond)
    stages.run("scale plot", plot_scale_figure, data["scale"], out / "scale.png")
    beyond_cells = next(v for k, v in data["table5"].items() if k.startswith("ours, beyond"))
    data["backups"] = stages.run("backup ablation", backup_ablation, cfg, cfg.beyond, beyond_cells)
    path = write_report(out, cfg, data, stages.times, command)
    echo(f"wrote {path} ({sum(stages.times.values()):.1f} s)")
    return path


def _figure17_facts(runs) -> dict:
    early, end = {}, {}
    for label, csv_path in runs.items():
        key = "bio" if label.startswith("bio") else "original"
        rows = [r for r in read_csv_rows(csv_path) if r.get("eval_success") not in (None, "", "nan")]
        chunks = sorted({int(r["chunk"]) for r in rows})
        quarter = max(1, len(chunks) // 4)
        mean_over = lambda cs: float(np.mean([float(r["eval_success"]) for r in rows if int(r["chunk"]) in cs]))  # noqa: E731
        early[key], end[key] = mean_over(set(chunks[:quarter])), mean_over(set(chunks[-quarter:]))
    return dict(early=early, end=end)
