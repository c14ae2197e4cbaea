"""The reproduction report: Tables 3-5 and Figures 17-23 of the paper, ours beside the paper's, and beyond.

``packhunt reproduce`` (``make reproduce``) evaluates the shipped checkpoints (no training) and writes
``results/REPORT.md`` with its images beside it. Every number in the report is computed by this run;
the paper's numbers are the constants of :mod:`packhunt.app.paper`, copied from its Tables 3-5 and §4.3.

``packhunt reproduce --checkpoint PATH`` (:attr:`ReportConfig.runs`) adds your own runs as rows of Tables 3-5, on the
same episodes, in both modes and always in the paper's world; a run trained in another world (its checkpoint's
EnvParams overrides, :attr:`packhunt.train.config.TrainConfig.env`) is labelled with the fields that differ and
gets no margin to the paper. ``report.json`` holds every table's cells, the same cells in one flat list (``cells``:
each named by its table, policy, mode, seed index, groups and a_max, :data:`JOIN_KEYS`), the targets met or missed
(``targets``) and, under ``runs``, what each of yours is.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.app import trained
from packhunt.app.paper import (PAPER_ACCELS, PAPER_GROUP_DEMO_TIME_S, PAPER_SWARM_DEMO_TIME_S, PAPER_TABLE3,
                                PAPER_TABLE4, PAPER_TABLE5)
from packhunt.core.env import make
from packhunt.core.evaluate import evaluate_grid, simulate, summarize_results
from packhunt.io import atomic_write_text, read_csv_rows
from packhunt.params import ACTION_SPACES, UAVS_PER_GROUP, ConfigError, EnvParams
from packhunt.fields import FieldError, check_all, field
from packhunt.core.scripted import get_policy
from packhunt.app.results import format_cell, interval, outcome_share, pct, seconds
from packhunt.sim.outcome import OUTCOME_NAMES, Outcome
from packhunt.train import checkpoint
from packhunt.train.config import from_dict
from packhunt.train.runner import EPISODES
from packhunt.viz.animate import animate_trajectory
from packhunt.viz.html import write_episode_html
from packhunt.viz.plots import plot_state_curves, plot_trajectory
from packhunt.viz.success import Curve, plot_scale, plot_success_vs_ratio
from packhunt.viz.training import episode_outcomes, plot_figure17_episodes, success_per_block



@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """What ``packhunt reproduce`` evaluates; the defaults are the report's."""

    out: str = "results"
    """folder of REPORT.md and its images."""
    episodes: int = field(1000, int, ge=1, allowed="an integer >= 1")
    """fresh episodes per cell of Tables 3-5 and the ablations."""
    seed: int = field(0, int, ge=0)
    """PRNG seed of the evaluation episodes (the same episodes for every policy)."""
    bio: str = "checkpoints/bio"
    """run folder of the flagship bio-inspired policy (stacked observations, trained on the group and the swarm's
    attack-group states with the enemy's a_max spread); its seed index 0 is the one every table shows."""
    original: str = "checkpoints/original"
    """run folder of the flagship's recipe in the original action space."""
    bio_eq40: str = "checkpoints/bio-eq40"
    """run folder of the paper-faithful bio-inspired policy: eq. (40) alone, trained on the group at a_max 0.45."""
    original_eq40: str = "checkpoints/original-eq40"
    """run folder of the same in the original action space."""
    bio_scratch: str = "checkpoints/bio-scratch"
    """run folder of the bio-inspired policy learned from scratch (no teacher, a curriculum on the enemy):
    Table 3's "ours" and Figure 17 (its episodes.csv)."""
    original_scratch: str = "checkpoints/original-scratch"
    """run folder of the same recipe in the original action space."""
    bio_stack_045: str = "checkpoints/bio-stack-045"
    """run folder of the stacked policy trained on the group at a_max 0.45 alone: does seeing motion alone carry
    over to faster enemies?"""
    enemy_max_accels: tuple = field(PAPER_ACCELS, float, many=True, gt=0)
    """enemy a_max of Tables 4 and 5 [m/s^2]."""
    beyond_teacher_enemy_max_accels: tuple = field((0.75, 0.8, 0.9), float, many=True, gt=0)
    """enemy a_max at which the flagship run's stages (the end of DAgger, the end of PPO) face its teacher [m/s^2]."""
    off_table_enemy_max_accels: tuple = field((0.95, 1.0), float, many=True, gt=0)
    """enemy a_max past the paper's tables at which the flagship plays the swarm of 12 [m/s^2]."""
    scale_groups: tuple = field((2, 3, 4, 5, 6, 7, 8), int, many=True, ge=2)
    """swarm sizes of the scale study, in groups of 4."""
    scale_enemy_max_accels: tuple = field((0.6, 0.75, 0.9), float, many=True, gt=0)
    """enemy a_max of the scale study and of the backup ablation [m/s^2]."""
    scale_episodes: int = field(100, int, ge=1, allowed="an integer >= 1")
    """episodes per cell of the scale study."""
    demo_seeds: int = field(40, int, ge=1, allowed="an integer >= 1")
    """seeds searched for the swarm demo's handover episode."""
    gif_frames: int = field(120, int, ge=1, allowed="an integer >= 1")
    """frames of each animated GIF at most."""
    baselines: tuple = ("formation", "formation-tuned", "heuristic")
    """scripted policies evaluated beside ours (bio-inspired space)."""
    ablations: str = "docs/ablations"
    """folder of the training ablations' results (``make ablation-reward``, ``make ablation-grouping``): they
    need training runs of their own, so the report shows their committed tables rather than rerunning them."""
    runs: tuple = ()
    """your checkpoints (files, or run folders: their best.ckpt), each a row of Tables 3-5 beside the paper's and the
    shipped ones, on the same episodes and in the paper's world (``packhunt reproduce --checkpoint PATH``)."""
    run_seed_index: int | None = None
    """the seed index of each of ``runs`` to show (None: every seed)."""
    tables_only: bool = False
    """Tables 3-5 and Figures 17-19 only: no demonstrations, stages, off-table cells, scale study or backup ablation."""

    def validate(self) -> "ReportConfig":
        try:
            check_all(self)  # every ranged field against its fields.Rule
        except FieldError as err:
            raise ConfigError(str(err)) from None
        for name in RUN_FOLDERS:
            if not Path(getattr(self, name)).exists():
                raise ConfigError(f"{name} = {getattr(self, name)!r}: no such run folder or checkpoint")
        if self.run_seed_index is not None and not self.runs:
            raise ConfigError("run_seed_index picks a seed of your runs; give runs too")
        for path in self.runs:
            _, _, config = run_header(path)
            if self.run_seed_index is not None and not 0 <= self.run_seed_index < config.run.num_seeds:
                raise ConfigError(f"--seed-index {self.run_seed_index} is out of range for {path}; allowed: 0 to "
                                  f"{config.run.num_seeds - 1}")
        return self


RUN_FOLDERS = ("bio", "original", "bio_eq40", "original_eq40", "bio_stack_045", "bio_scratch", "original_scratch")
SCRATCH = "from scratch (no teacher)"
OURS = "ours: from scratch"
# The modes every learned policy plays in Tables 3-5: sampled, the mode compared with the paper (ML-Agents samples at
# inference unless DeterministicInference is set; decision T23), and greedy beside it.
MODES = ("sampled", "greedy")
REPORT_WORLD = "paper"
"""the world every policy plays in here, whatever world it was trained in (:data:`packhunt.train.play.WORLDS`)."""
HARDER_TABLE3 = (0.55, 0.65, 0.75)  # where Table 3's spaces are compared when both are at >= 99% at 0.45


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


def _tag(cells, policy, mode, seed_index) -> list[dict]:
    """``cells`` with the keys that name who played them in report.json: ``policy`` (the checkpoint path as given, or
    the scripted policy's name), ``mode`` (sampled or greedy; None for a scripted policy) and ``seed_index`` (None for
    a scripted policy)."""
    return [dict(c, policy=str(policy), mode=mode, seed_index=seed_index) for c in cells]


def _greedy_grid(learned: trained.TrainedPolicy, env, params, cfg: ReportConfig, enemy_max_accels, policy):
    """The report's cells of a learned policy (``policy``: its checkpoint path as given): greedy, on the report's
    episodes."""
    cells = learned.grid(env, params, "greedy", cfg.seed, cfg.episodes, enemy_max_accels)
    return _tag(cells, policy, "greedy", learned.seed_index)


def scale_t_max(groups: int, base_t_max: float = 500.0) -> float:
    """t_max of a swarm of ``groups``: the paper's 500 s up to its 175 m field (3 groups), then in proportion."""
    return base_t_max * max(1.0, groups / 3.0)


# -- stages ---------------------------------------------------------------------------------------
def table3(cfg: ReportConfig, yours: list[dict] = ()):
    """Final training success of the runs from scratch, the flagship runs and the eq. (40) runs (their logs), and a
    fresh greedy and sampled evaluation of every seed at 0.45, then each of ``yours`` (:func:`user_runs`) in its
    action space. Where both spaces from scratch are at >= 99% sampled (seed means), their seeds also play
    :data:`HARDER_TABLE3` sampled (``harder``: per seed, the cells)."""
    runs = (("bio", SCRATCH, cfg.bio_scratch), ("original", SCRATCH, cfg.original_scratch),
            ("bio", "flagship", cfg.bio), ("original", "flagship", cfg.original),
            ("bio", "eq. (40), a_max 0.45", cfg.bio_eq40), ("original", "eq. (40), a_max 0.45", cfg.original_eq40))
    rows = [_table3_row(space, recipe, folder, cfg) for space, recipe, folder in runs]
    rows += [_table3_row(r["action_space"], YOURS, r["path"], cfg, r["seed_indices"], r["world"]) for r in yours]
    scratch = [r for r in rows if r["recipe"] == SCRATCH]
    if all(np.mean([c["success_rate"] for c in r["sampled"]]) >= 0.99 for r in scratch):
        for r in scratch:
            seeds = [trained.load(r["folder"], i) for i in range(r["seeds"])]
            env, params = seeds[0].plain_env("group", world=REPORT_WORLD)
            r["harder"] = [_tag(learned.grid(env, params, "sampled", cfg.seed, cfg.episodes, HARDER_TABLE3), r["folder"],
                                "sampled", learned.seed_index) for learned in seeds]
    return rows


def _table3_row(space: str, recipe: str, folder: str, cfg: ReportConfig, seed_indices=None, world=None) -> dict:
    """A row of Table 3: the run's training log and its seeds (``seed_indices``, default every one) at 0.45 in the
    paper's world; ``paper`` is None for a run trained in another ``world`` (the fields that differ)."""
    first = trained.load(folder)
    config = first.config
    env, params = first.plain_env("group", world=REPORT_WORLD)
    fresh, sampled = [], []
    for i in range(config.run.num_seeds) if seed_indices is None else seed_indices:
        learned = trained.load(folder, i)
        cell = _greedy_grid(learned, env, params, cfg, [0.45], folder)[0]
        fresh.append(dict(cell, seed_index=i, train_seed=config.run.seed + i))
        sampled += _tag(learned.grid(env, params, "sampled", cfg.seed, cfg.episodes, [0.45]), folder, "sampled", i)
    return dict(space=space, recipe=recipe, folder=str(folder), seeds=len(fresh), **_training_log(folder), fresh=fresh,
                sampled=sampled, paper=None if world else PAPER_TABLE3[space], world=dict(world or {}))


def _training_log(folder) -> dict:
    """``env_steps``, ``logged_success`` and ``logged_episodes`` of a run's last PPO chunk, from the metrics.csv beside
    its checkpoint (``logged``: whether it has one with a PPO chunk; if not, the checkpoint's env-steps).
    ``logged_success`` is None where no training episode ended in that chunk."""
    source = checkpoint.resolve(folder)
    csv = source.parent / "metrics.csv"
    ppo = [r for r in read_csv_rows(csv) if r.get("phase", "ppo") == "ppo"] if csv.is_file() else []
    if not ppo:
        steps = checkpoint.read_header(source)[0].get("env_steps", 0)
        return dict(env_steps=int(steps), logged=False, logged_success=None, logged_episodes=0)
    last_chunk = max(int(r["chunk"]) for r in ppo)
    last = [r for r in ppo if int(r["chunk"]) == last_chunk]
    episodes = sum(int(r["episodes"]) for r in last)
    logged = sum(float(r["success_rate"]) * int(r["episodes"]) for r in last) / episodes if episodes else None
    return dict(env_steps=int(last[0]["env_steps"]), logged=True, logged_success=logged, logged_episodes=episodes)


def learned_rows(cfg: ReportConfig) -> list[tuple[str, str, int]]:
    """The learned policies of Tables 4 and 5, ``[(label, checkpoint, seed index)]``: ours (every seed of each action
    space's run from scratch, seed index 0 first), then the flagship (its seed index 0), which copied a scripted
    teacher. Each plays in both modes."""
    rows = []
    for space, folder in (("bio", cfg.bio_scratch), ("original", cfg.original_scratch)):
        seeds = trained.load(folder).config.run.num_seeds
        rows += [(ours_label(space, i), folder, i) for i in range(seeds)]
    return rows + [(FLAGSHIP, cfg.bio, 0)]


def ours_label(space: str, index: int) -> str:
    """Ours in Tables 4 and 5: a seed of the run from scratch in ``space``."""
    return f"{OURS}, {'bio-inspired' if space == 'bio' else 'original'} space, seed index {index}"


def mode_label(label: str, mode: str) -> str:
    """A learned policy's column in Tables 4 and 5 for one mode: 'LABEL [sampled]' or 'LABEL [greedy]'."""
    return f"{label} [{mode}]"


def _both_modes(learned: trained.TrainedPolicy, env, params, cfg: ReportConfig, accels, label: str, policy) -> dict:
    """``{mode_label(label, mode): cells}`` for the report's modes, the compared one (sampled) first (``policy``: the
    checkpoint path as given)."""
    return {mode_label(label, mode): _tag(learned.grid(env, params, mode, cfg.seed, cfg.episodes, accels), policy, mode,
                                          learned.seed_index) for mode in MODES}


# -- your runs beside the paper ----------------------------------------------------------------------------------
YOURS = "your run"


def run_header(path) -> tuple[Path, dict, object]:
    """``(checkpoint file, header, TrainConfig)`` of one of your runs (a file, or a run folder: its best.ckpt);
    :class:`ConfigError` naming it if it is missing or unreadable."""
    if not Path(path).exists():
        raise ConfigError(f"checkpoint {path}: no such file or folder")
    source = checkpoint.resolve(path)
    meta, _ = checkpoint.read_header(source)
    return source, meta, from_dict(meta["config"])


def other_world(overrides: dict) -> dict:
    """The fields of a run's EnvParams overrides whose value is not the paper's (Table 1, :class:`EnvParams`'
    defaults): {} for a run trained in the paper's world."""
    paper = EnvParams()
    return {name: float(value) for name, value in sorted(overrides.items())
            if not hasattr(paper, name) or not np.isclose(float(value), float(getattr(paper, name)))}


def world_text(world: dict) -> str:
    """``attack_range=8, weight_encircle=5``."""
    return ", ".join(f"{name}={value:g}" for name, value in world.items())


def user_runs(cfg: ReportConfig) -> list[dict]:
    """Each of ``cfg.runs`` as the report adds it: ``path`` (as given), ``checkpoint`` (the file read),
    ``action_space``, ``seed_indices`` (``cfg.run_seed_index``, else every seed), ``world`` (:func:`other_world` of
    its checkpoint's overrides), ``compared`` (in the paper's world: it gets margins to the paper) and ``labels``
    ({seed index: its label in Tables 4 and 5})."""
    out = []
    for path in dict.fromkeys(str(p) for p in cfg.runs):
        source, _, config = run_header(path)
        indices = list(range(config.run.num_seeds)) if cfg.run_seed_index is None else [cfg.run_seed_index]
        run = dict(path=path, checkpoint=str(source), action_space=config.action_space, seed_indices=indices,
                   world=other_world(config.env_overrides))
        run["compared"] = not run["world"]
        where = f", trained in another world ({world_text(run['world'])})" if run["world"] else ""
        run["labels"] = {i: f"{YOURS} {path} ({config.action_space} space), seed index {i}{where}" for i in indices}
        out.append(run)
    return out


def _margin(cell: dict, paper: dict):
    """A cell minus the paper's at its a_max, in points (None where the paper has no value)."""
    ref = paper.get(round(cell["enemy_max_accel"], 4))
    return None if ref is None else 100 * (cell["success_rate"] - ref)


def run_margins(run: dict, data: dict) -> dict | None:
    """One of your runs against the paper, in points; None for a run trained in another world. ``table3``: per mode,
    each seed at 0.45; ``table4``, ``table5``: per seed index, each a_max, sampled (the mode compared with it)."""
    if not run["compared"]:
        return None
    row = next(r for r in data["table3"] if r["recipe"] == YOURS and r["folder"] == run["path"])
    out = {"table3": {mode: [100 * (c["success_rate"] - row["paper"]) for c in row[key]]
                      for mode, key in (("sampled", "sampled"), ("greedy", "fresh"))}}
    for table, paper in (("table4", PAPER_TABLE4), ("table5", PAPER_TABLE5)):
        out[table] = {i: [_margin(c, paper) for c in data[table][mode_label(label, MODES[0])]]
                      for i, label in run["labels"].items()}
    return out


def uncompared(data: dict) -> set[str]:
    """The rows of Tables 4 and 5 that get no margin to the paper: each mode of your runs from another world."""
    return {mode_label(label, mode) for run in data.get("runs", ()) if not run["compared"]
            for label in run["labels"].values() for mode in MODES}


def run_stages(cfg: ReportConfig) -> list[tuple[str, str]]:
    """The flagship run's other policies, ``[(label, checkpoint)]``: the end of its warm start and its end
    (clone.ckpt, final.ckpt, where shipped)."""
    stages = (("clone.ckpt", "its run at the end of the warm start (DAgger)"), ("final.ckpt", "its run at the end (after PPO)"))
    return [(label, str(Path(cfg.bio) / name)) for name, label in stages if (Path(cfg.bio) / name).exists()]


FLAGSHIP = "flagship (stacked, group + swarm states, a_max spread)"
TEACHER_LABELS = {"formation": "scripted formation (the teacher)",
                  "formation-tuned": "scripted formation-tuned (its gains for fast enemies)"}


def success_vs_accel(cfg: ReportConfig, scenario: str, groups: int, yours: list[dict] = ()):
    """Every policy of Tables 4/5 over ``cfg.enemy_max_accels``: {label: [cells]}, each learned policy in both modes,
    each seed of ``yours`` (:func:`user_runs`) after the shipped ones; all in the paper's world."""
    accels = cfg.enemy_max_accels
    out = {}
    env, params = make(scenario, groups=groups, action_space="bio")
    rows = learned_rows(cfg) + [(label, r["path"], i) for r in yours for i, label in r["labels"].items()]
    for label, folder, index in rows:
        learned = trained.load(folder, index)
        space_env, space_params = learned.plain_env(scenario, groups, world=REPORT_WORLD)
        out.update(_both_modes(learned, space_env, space_params, cfg, accels, label, folder))
    for name in cfg.baselines:
        label = TEACHER_LABELS.get(name, f"scripted {name}")
        out[label] = _scripted(name, env, params, cfg, accels)
    return out


def _scripted(name: str, env, params, cfg: ReportConfig, accels) -> list[dict]:
    """The cells of the scripted policy ``name`` on the report's episodes."""
    return _tag(evaluate_grid(env, params, get_policy(name, env), cfg.seed, cfg.episodes, accels), name, None, None)


def beyond_teacher(cfg: ReportConfig, table4: dict, table5: dict) -> dict:
    """The flagship run against its teacher at ``cfg.beyond_teacher_enemy_max_accels``: {scenario: {label: [cells]}}
    of the teacher, the flagship and the flagship run's other stages, on the same episodes (Table 4/5's cells where
    they have them)."""
    accels = cfg.beyond_teacher_enemy_max_accels
    out = {}
    for scenario, groups, table in (("group", 1, table4), ("swarm", 3, table5)):
        env, params = make(scenario, groups=groups, action_space="bio")
        rows = {TEACHER_LABELS["formation"]: _cells_at(table.get(TEACHER_LABELS["formation"]), accels) or _scripted(
            "formation", env, params, cfg, accels)}
        for label, folder in [(FLAGSHIP, cfg.bio)] + run_stages(cfg):
            learned = trained.load(folder, 0)
            space_env, space_params = learned.plain_env(scenario, groups, world=REPORT_WORLD)
            rows[label] = (_cells_at(table.get(mode_label(label, "greedy")), accels)
                           or _greedy_grid(learned, space_env, space_params, cfg, accels, folder))
        out[scenario] = rows
    return out


def _cells_at(cells, accels):
    """``cells`` at each of ``accels`` in order, or None unless it has every one."""
    by = {round(c["enemy_max_accel"], 4): c for c in cells or ()}
    return [by[round(a, 4)] for a in accels] if all(round(a, 4) in by for a in accels) else None


def off_table(cfg: ReportConfig):
    """Ours (seed index 0), the flagship and the teacher in the swarm of 12 past the paper's fastest enemy, the learned
    ones in both modes: {label: [cells]}."""
    out = {}
    for label, folder in ((ours_label("bio", 0), cfg.bio_scratch), (ours_label("original", 0), cfg.original_scratch),
                          (FLAGSHIP, cfg.bio)):
        learned = trained.load(folder, 0)
        env, params = learned.plain_env("swarm", 3, world=REPORT_WORLD)
        out.update(_both_modes(learned, env, params, cfg, cfg.off_table_enemy_max_accels, label, folder))
    env, params = make("swarm", groups=3, action_space="bio")
    out[TEACHER_LABELS["formation"]] = _scripted("formation", env, params, cfg, cfg.off_table_enemy_max_accels)
    return out


def scale_study(cfg: ReportConfig, folder: str):
    """Swarm success vs number of groups with the policy trained on 4, and the evaluation's cost per UAV-step."""
    learned = trained.load(folder, 0)
    accels = cfg.scale_enemy_max_accels
    rows = []
    for g in cfg.scale_groups:
        env, params = learned.plain_env("swarm", g, world=REPORT_WORLD, t_max=scale_t_max(g))
        args = (params, jax.random.PRNGKey(cfg.seed), learned.actor_params, jnp.asarray(accels, jnp.float32))
        static = dict(env=env, actor_spec=learned.spec, mode="greedy", n_episodes=cfg.scale_episodes, lanes=None)
        t0 = time.perf_counter()
        compiled = trained.actor_episode_grid.lower(*args, **static).compile()
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = jax.block_until_ready(compiled(*args))
        run_s = time.perf_counter() - t0
        outcome, steps = np.asarray(result.outcome), np.asarray(result.steps)
        uav_steps = float(steps.sum()) * env.n_uavs
        for i, a in enumerate(accels):
            cell = summarize_results(outcome[i], steps[i], env.config.dt)
            rows += _tag([dict(cell, groups=g, uavs=env.n_uavs, field_length=float(params.field_length),
                               t_max=env.config.t_max, enemy_max_accel=float(a), run_s=run_s, compile_s=compile_s,
                               ns_per_uav_step=1e9 * run_s / uav_steps)], folder, "greedy", 0)
    return rows


def backup_ablation(cfg: ReportConfig, folder: str, table5=None):
    """The swarm of 12 with its backup groups under the PD controller (eqs 17-20) vs left where they start.

    The PD cells are Table 5's own where it has them (the same policy and episodes give the same results)."""
    learned = trained.load(folder, 0)
    accels = cfg.scale_enemy_max_accels
    out = {}
    for label, gains in (("PD backups (eqs 17-20)", {}), ("static backups (k_p = k_d = 0)", dict(pd_kp=0.0, pd_kd=0.0))):
        known = {round(c["enemy_max_accel"], 4): c for c in (table5 or [])}
        if not gains and all(round(a, 4) in known for a in accels):
            out[label] = [known[round(a, 4)] for a in accels]
            continue
        env, params = learned.plain_env("swarm", 3, world=REPORT_WORLD, **gains)
        out[label] = _greedy_grid(learned, env, params, cfg, accels, folder)
    return out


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


# -- report.json's flat cells ------------------------------------------------------------------------------------
JOIN_KEYS = ("table", "policy", "mode", "seed_index", "groups", "enemy_max_accel")
"""What names one cell of report.json's ``cells``: two reports join on these (``benchmarks/report_invariant.py``)."""


def report_cells(data: dict) -> list[dict]:
    """Every evaluated cell of ``data`` in one flat list: :data:`JOIN_KEYS`, the row's ``label``, ``episodes``,
    ``success_rate`` and ``ci95``; where the cell is compared with the paper, the paper's value (``paper``) and the
    cell minus it in points (``margin_points``), else both None."""
    out = []

    def add(table, label, cells, paper=None):
        for c in cells:
            ref = None if paper is None else paper.get(round(c["enemy_max_accel"], 4))
            out.append(dict(table=table, **{k: c[k] for k in JOIN_KEYS[1:]}, label=label, episodes=c["episodes"],
                            success_rate=c["success_rate"], ci95=c["ci95"], paper=ref,
                            margin_points=None if ref is None else 100 * (c["success_rate"] - ref)))

    for r in data["table3"]:
        label = f"{r['recipe']}, {r['space']} space"
        add("table3", label, r["sampled"] + r["fresh"], None if r["paper"] is None else {0.45: r["paper"]})
        for cells in r.get("harder", ()):
            add("table3_harder", label, cells)
    skip = uncompared(data)
    for table, paper in (("table4", PAPER_TABLE4), ("table5", PAPER_TABLE5)):
        for label, cells in data[table].items():
            add(table, label, cells, None if label in skip else paper)
    for label, cells in data.get("off_table", {}).items():
        add("off_table", label, cells)
    for scenario, rows in data.get("beyond_teacher", {}).items():
        for label, cells in rows.items():
            add(f"beyond_teacher/{scenario}", label, cells)
    for label, cells in data.get("backups", {}).items():
        add(f"backups/{label}", label, cells)
    add("scale", FLAGSHIP, data.get("scale", ()))
    return out


# -- targets: met or missed, with the margin ---------------------------------------------------------------------
def _target(name: str, met: bool, margin: float, worst=None, worst_at=None, missed_at=(), **who) -> dict:
    """One target as report.json holds it: ``met``, the worst margin to its bar in points, the worst success
    (``worst``) and where it is (``worst_at``), the a_max it is missed at (``missed_at``), and ``who`` it is of."""
    return dict(dict.fromkeys(("table", "kind", "policy", "mode", "seed_index")), **who, name=name, met=bool(met),
                margin_points=100 * margin, worst=worst, worst_at=worst_at, missed_at=[float(a) for a in missed_at])


def verdict(t: dict) -> str:
    """A target as text: ``met (worst 97.4% at seed index 2, +0.4 points)``, ``missed by 4.7 points (worst 92.3% at
    seed index 1)``, ``missed by 12.9 points (below at 0.45, 0.5)``."""
    worst = [] if t["worst"] is None else [f"worst {pct(t['worst'])}" + (f" at {t['worst_at']}" if t["worst_at"] else "")]
    if t["met"]:
        margin = f"{t['margin_points']:+.1f} points" if worst else f"worst margin {t['margin_points']:+.1f} points"
        return f"met ({', '.join(worst + [margin])})"
    below = [f"below at {', '.join(f'{a:g}' for a in t['missed_at'])}"] if t["missed_at"] else []
    return f"missed by {-t['margin_points']:.1f} points" + (f" ({'; '.join(worst + below)})" if worst or below else "")


def _who(cell: dict, table: str) -> dict:
    return dict(table=table, policy=cell["policy"], mode=cell["mode"], seed_index=cell["seed_index"])


def _seed_target(name: str, cells: list, floor: float, policy_named=False, **who) -> dict:
    """Every seed's cell at or above ``floor``; ``policy_named``: its worst names its checkpoint too."""
    worst = min(cells, key=lambda c: c["success_rate"])
    where = (f"`{worst['policy']}` " if policy_named else "") + f"seed index {worst['seed_index']}"
    rate = worst["success_rate"]
    return _target(name, rate >= floor, rate - floor, rate, where, **who)


def _paper_target(name: str, cells: list, paper: dict, table: str) -> dict:
    """A row against the paper's: every a_max at or above it (a row of 100%: at or above 99%)."""
    by = {round(c["enemy_max_accel"], 4): c["success_rate"] for c in cells}
    floors = {a: 0.99 if paper[a] >= 1.0 else paper[a] for a in sorted(by) if a in paper}
    below = [a for a, floor in floors.items() if by[a] < floor]
    margin = min(by[a] - floor for a, floor in floors.items()) if floors else float("nan")
    return _target(name, not below, margin, missed_at=below, kind="paper", **_who(cells[0], table))


def _floor_targets(cells: list, floors, table: str) -> list[dict]:
    """Each ``(a_max, floor)`` of ``floors`` that ``cells`` have: every cell at those a_max at or above the floor."""
    by = {round(c["enemy_max_accel"], 4): c["success_rate"] for c in cells}
    out = []
    for accels, floor in floors:
        have = [(by[round(a, 4)], a) for a in accels if round(a, 4) in by]
        if have:
            rate, at = min(have)
            where = f"at {accels[0]:g}" if len(accels) == 1 else f"at every a_max from {accels[0]:g} to {accels[-1]:g}"
            out.append(_target(f"≥ {floor:.0%} {where}", rate >= floor, rate - floor, rate, f"a_max {at:g}",
                               kind="floor", **_who(cells[0], table)))
    return out


def _flagship_target(mine: list, theirs: list, table: str) -> dict:
    """``mine`` at or above the flagship's cells (``theirs``) at every a_max."""
    gaps = [(c["enemy_max_accel"], c["success_rate"] - f["success_rate"]) for c, f in zip(mine, theirs)]
    behind = [a for a, gap in gaps if gap < 0]
    return _target("at or above the flagship (`flag`) in every cell", not behind, min(g for _, g in gaps),
                   missed_at=behind, kind="flagship", **_who(mine[0], table))


# -- the report ------------------------------------------------------------------------------------------------
def compared(curves: dict) -> dict:
    """The policies compared with the paper: each learned one's sampled cells, and the scripted ones."""
    return {label: cells for label, cells in curves.items() if not label.endswith(f"[{MODES[1]}]")}


# The bars beyond the paper for ours from scratch: (a_max the floor holds at, floor).
TABLE4_AIMS = ((PAPER_ACCELS, 0.90),)
TABLE5_AIMS = ((tuple(a for a in PAPER_ACCELS if a <= 0.75), 0.99), ((0.9,), 0.95))
SCRIPTED_KEYS = {"formation": "form", "formation-tuned": "tuned", "heuristic": "heur"}


def policy_key(label: str, cell: dict, cfg: ReportConfig, runs=()) -> str:
    """The short column key of a row of Tables 4 and 5, from who played its cells: ``bio0``, ``orig0``, ... (ours
    from scratch, by seed index), ``flag`` (the flagship), ``form``, ``tuned``, ``heur`` (the scripted policies),
    ``y1s0`` (your first run, seed index 0)."""
    policy, index = cell["policy"], cell["seed_index"]
    if cell["mode"] is None:
        return SCRIPTED_KEYS.get(policy, policy)
    if label.startswith(YOURS):
        return f"y{[r['path'] for r in runs].index(policy) + 1}s{index}"
    if policy == cfg.bio:
        return "flag"
    return {cfg.bio_scratch: "bio", cfg.original_scratch: "orig"}.get(policy, policy) + str(index)


def _short_table(columns: dict, paper: dict) -> list[str]:
    """Rows: each enemy a_max (its ratio to ours); columns: the paper's, then ``{key: cells}``; a cell: success."""
    accels = [c["enemy_max_accel"] for c in next(iter(columns.values()))]
    lines = ["| a_max (ratio) | paper | " + " | ".join(columns) + " |", "|---|" + "---:|" * (len(columns) + 1)]
    for i, a in enumerate(accels):
        lines.append(f"| {a:.2f} ({a / 0.3:.2f}) | {pct(paper.get(round(a, 4)))} | "
                     + " | ".join(pct(cells[i]["success_rate"]) for cells in columns.values()) + " |")
    return lines


def _legend(curves: dict, keys: dict) -> list[str]:
    """A line per key of a table: the policy's full label and its checkpoint (both modes share a key)."""
    out = {}
    for label, cells in curves.items():
        mode, policy = cells[0]["mode"], cells[0]["policy"]
        name = label.removesuffix(f" [{mode}]") if mode else label
        out.setdefault(keys[label], f"- `{keys[label]}`: {name}" + ("" if mode is None or policy in name else
                                                                    f" (`{policy}`)"))
    return list(out.values())


def _details(summary: str, rows) -> list[str]:
    """A folded table (an HTML details block) of ``rows`` [(who, a cell of :func:`report_cells`)]: each cell's
    success, its Wilson 95% interval and its margin to the paper."""
    lines = ["<details>", f"<summary>{summary}</summary>", "",
             "| policy | mode | a_max | success | 95% CI | minus the paper [points] |", "|---|---|---:|---:|---|---:|"]
    for who, c in rows:
        margin = "-" if c["margin_points"] is None else f"{c['margin_points']:+.1f}"
        lines.append(f"| {who} | {c['mode'] or '-'} | {c['enemy_max_accel']:.2f} | {pct(c['success_rate'])} | "
                     f"{interval(c)} | {margin} |")
    return lines + ["", "</details>"]


def _header(cfg: ReportConfig, data: dict, command: str) -> list[str]:
    folders = ", ".join(f"`{getattr(cfg, name)}`" for name in RUN_FOLDERS)
    yours = [f"`{r['path']}`" for r in data.get("runs", ())]
    return [
        "# packhunt: reproduction of Wang et al. (2023), Tables 3-5 and Figures 17-23",
        "",
        f"Written by `{command}`. Every number below was computed by that run from the shipped checkpoints "
        f"({folders}){' and yours (' + ', '.join(yours) + ')' if yours else ''}; the paper's numbers are copied from "
        "its tables. "
        + ("Tables 3-5 and Figures 17-19 only (`--tables-only`). " if cfg.tables_only else "") +
        f"Episodes: {cfg.episodes} a cell (episode seed {cfg.seed}; the same episodes for every policy of a table); "
        "intervals are Wilson 95%, in the folded tables and in `report.json`. Our UAVs' a_max is 0.3 m/s² (Table 1), "
        "so the ratio is a_max^enemy / 0.3. "
        "**Learned policies are compared with the paper on sampled actions** (drawn from the policy's distribution), "
        "the mode the paper's tool most likely reported: Unity ML-Agents samples at inference unless "
        "`BehaviorParameters.DeterministicInference` is set, and it is off by default (docs/decisions.md, T23). Each "
        "learned policy's greedy (argmax) success is shown too. A paper row of 100% counts as met at ≥ 99%. "
        f"\"{OURS}\" (Table 3's ours, Figure 17, the `bio` and `orig` columns of Tables 4 and 5) is learned without "
        "any teacher, demonstration or scripted policy (`--preset scratch`); the flagship and the other runs of Table 3 "
        "started from a scripted teacher (DAgger of `formation`, then PPO with a pull toward it), and are labelled so."
        + (f" \"{YOURS}\" rows play in the paper's world whatever world they trained in; one trained in another is "
           "labelled with the fields that differ and gets no margin to the paper." if yours else ""),
        "",
    ]


# Tables 4 and 5: (title, data key, the paper's, the bars beyond it, the figure).
TABLES = (("Table 4: the attack group of 4 vs the enemy's a_max (Figure 18)", "table4", PAPER_TABLE4, TABLE4_AIMS,
           "![Figure 18](fig18_group_success.png)"),
          ("Table 5: the swarm of 12 in 3 groups vs the enemy's a_max (Figure 19)", "table5", PAPER_TABLE5, TABLE5_AIMS,
           "![Figure 19](fig19_swarm_success.png)"))


def _table_section(data: dict, cfg: ReportConfig, cells: list, targets: list, title: str, key: str, paper: dict,
                   aims, figure: str) -> list[str]:
    """A table of Tables 4 and 5: success per policy key at each a_max (sampled, then greedy), the legend, every
    cell with its interval and margin (folded), the targets (added to ``targets``) and the figure."""
    curves = data[key]
    keys = {label: policy_key(label, c[0], cfg, data.get("runs", ())) for label, c in curves.items()}
    by_mode = {m: {keys[label]: c for label, c in curves.items() if (c[0]["mode"] or MODES[0]) == m} for m in MODES}
    lines = [f"## {title}", "", "Success at each enemy a_max [m/s²] (its ratio to our a_max), with sampled actions for "
             "the learned policies (the mode compared with the paper) and the scripted ones as they are:", ""]
    lines += _short_table(by_mode["sampled"], paper)
    if by_mode["greedy"]:
        lines += ["", "The same learned policies with greedy (argmax) actions:", ""] + _short_table(by_mode["greedy"], paper)
    lines += ["", "Policies:", ""] + _legend(curves, keys) + [""]
    lines += _details(f"{title.split(':')[0]}: every cell with its interval and its margin to the paper",
                      [(f"`{keys[c['label']]}`", c) for c in cells if c["table"] == key])
    return lines + _table_targets(data, keys, targets, key, paper, aims) + ["", figure, ""]


def _table_targets(data: dict, keys: dict, targets: list, key: str, paper: dict, aims) -> list[str]:
    """Each compared row against the paper's, and ours from scratch (seed index 0) against the flagship and the bars
    beyond the paper, in each mode; the targets are added to ``targets``."""
    curves, skip = data[key], uncompared(data)
    lines = ["", "Against the paper (sampled; the scripted policies as they are), every a_max at or above the paper's:"]
    for label, cells in compared(curves).items():
        if label in skip:
            lines.append(f"- `{keys[label]}`: not compared with the paper: trained in another world, played in the "
                         "paper's here")
            continue
        targets.append(_paper_target(f"`{keys[label]}`", cells, paper, key))
        lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])}")
    lines += ["", "Beyond the paper, ours from scratch (seed index 0) against the flagship and the bars set for it:"]
    for label, mode in ((mode_label(ours_label(s, 0), m), m) for s in ACTION_SPACES for m in MODES):
        mine, theirs = curves.get(label), curves.get(mode_label(FLAGSHIP, mode))
        if mine is not None and theirs is not None:
            found = [_flagship_target(mine, theirs, key)] + _floor_targets(mine, aims, key)
            targets += found
            lines.append(f"- `{keys[label]}`, {mode}: " + "; ".join(f"{t['name']}: {verdict(t)}" for t in found))
    return lines


def write_report(out: Path, cfg: ReportConfig, data: dict, times: dict, command: str) -> Path:
    """REPORT.md (the sections of the stages ``data`` holds) and report.json (``data`` itself, with every cell in
    one flat list, ``cells``, and the targets, ``targets``) in ``out``."""
    cells, targets = report_cells(data), []
    lines = _header(cfg, data, command) + _table3_section(data["table3"], cells, targets)
    for table in TABLES:
        lines += _table_section(data, cfg, cells, targets, *table)
    if "beyond_teacher" in data:  # not with tables_only
        lines += _beyond_teacher_section(data["beyond_teacher"]) + _off_table_section(data["off_table"])
    lines += _figure17_section(data)
    if "demos" in data:
        lines += _demo_section(data["demos"]) + _scale_section(data["scale"], cfg)
    lines += _ablation_section(data, cfg)
    lines += ["## Stage times (this run)", "", "| stage | seconds |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in times.items()]
    lines += [f"| total | {sum(times.values()):.1f} |", ""]
    path = out / "REPORT.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    report = dict(dict(config=dataclasses.asdict(cfg), times=times, **data), cells=cells, targets=targets)
    atomic_write_text(out / "report.json", json.dumps(report, indent=1, default=float))
    return path


def _per_seed(cells) -> str:
    """Each seed's success in order: ``98.7%, 99.1%, 97.4%`` (each after its seed index unless they are 0, 1, ...)."""
    plain = [c.get("seed_index") for c in cells] == list(range(len(cells)))
    return ", ".join(pct(c["success_rate"]) if plain else f"{c['seed_index']}: {pct(c['success_rate'])}" for c in cells)


def _table3_section(t3, cells: list, targets: list) -> list[str]:
    lines = ["## Table 3: final success rate of the two action spaces", "",
             f"Ours is learned **{SCRATCH}**: no teacher, no demonstrations, a curriculum on the enemy's a_max "
             "(`--preset scratch`). The runs that started from the scripted teacher follow, labelled.", "",
             "| action space | run | paper | training log: success | its episodes | env-steps | sampled at 0.45, per "
             "seed | greedy at 0.45, per seed |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in t3:
        log = ("no metrics.csv" if not r["logged"] else "none ended" if r["logged_success"] is None
               else pct(r["logged_success"]))
        lines.append(f"| {r['space']} | {_table3_label(r)} (`{r['folder']}`) | {pct(r['paper'])} | {log} | "
                     f"{r['logged_episodes']:,} | {r['env_steps'] / 1e6:.2f}M | {_per_seed(r['sampled'])} | "
                     f"{_per_seed(r['fresh'])} |")
    lines += ["", "The training log counts the training episodes of the last PPO chunk (sampled actions) of all seeds, at "
              "the enemy a_max the run trained at then: the curriculum's level for the runs from scratch, a spread over "
              f"[0.45, 1.0] for the flagship. The fresh columns are {t3[0]['fresh'][0]['episodes']} new episodes at 0.45 "
              "for each seed's best.ckpt, in the order of the seed index.", ""]
    lines += _details("Table 3: every seed with its interval and its margin to the paper",
                      [(f"`{c['policy']}` seed index {c['seed_index']}", c) for c in cells if c["table"] == "table3"])
    return lines + [""] + _table3_targets(t3, targets) + [""]


def _table3_label(row: dict) -> str:
    if row["recipe"] == YOURS:
        return f"**{YOURS}**" + (f", trained in another world ({world_text(row['world'])}); played in the paper's, not "
                                 "compared with it" if row["world"] else "")
    return row["recipe"] if row["recipe"] == SCRATCH else f"with teacher: {row['recipe']}"


def _your_table3_targets(t3, targets: list) -> list[str]:
    """Each of your runs against the paper's Table 3, every seed at 0.45 in both modes (none from another world)."""
    lines = []
    for r in (r for r in t3 if r["recipe"] == YOURS):
        if r["paper"] is None:
            lines.append(f"- {YOURS} `{r['folder']}` ({r['space']}): not compared with the paper's "
                         f"{PAPER_TABLE3[r['space']]:.0%}, trained in another world ({world_text(r['world'])})")
            continue
        for mode, key in (("sampled", "sampled"), ("greedy", "fresh")):
            targets.append(_seed_target(f"{YOURS} `{r['folder']}` ({r['space']}), {mode}, ≥ {r['paper']:.0%} in every "
                                        "seed shown", r[key], r["paper"], kind="table3", table="table3",
                                        policy=r["folder"], mode=mode))
            lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])}")
    return ["", "Your runs against the paper's Table 3:"] + lines if lines else []


def _table3_cells(t3, recipe: str, space: str, mode: str) -> list:
    key = "fresh" if mode == "greedy" else "sampled"
    return [c for r in t3 if r["space"] == space and r["recipe"] == recipe for c in r[key]]


def _table3_targets(t3, targets: list) -> list[str]:
    """The paper's Table 3 for the runs from scratch (every seed, both modes, bio ≥ 97% and original ≥ 89%), the two
    spaces' seed means (and at the harder a_max when both are ≥ 99%), and the flagship's bar: ≥ 99% at 0.45 in every
    seed, greedy; the targets are added to ``targets``."""
    lines = ["The paper's Table 3 as the bar for the runs from scratch, every seed at 0.45 in both modes:"]
    for space in ACTION_SPACES:
        for mode in MODES:
            cells = _table3_cells(t3, SCRATCH, space, mode)
            if cells:
                floor = PAPER_TABLE3[space]
                targets.append(_seed_target(f"{space}, {mode}, ≥ {floor:.0%} in every seed", cells, floor,
                                            kind="table3", table="table3", policy=cells[0]["policy"], mode=mode))
                lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])}")
    means = {(s, m): float(np.mean([c["success_rate"] for c in _table3_cells(t3, SCRATCH, s, m)]))
             for s in ACTION_SPACES for m in MODES if _table3_cells(t3, SCRATCH, s, m)}
    if ("bio", "sampled") in means and ("original", "sampled") in means:
        lines += ["", "Bio-inspired against original from scratch, on the seed means at 0.45 (the paper: 97% against "
                  "89%): " + "; ".join(f"{m}: bio {pct(means['bio', m])}, original {pct(means['original', m])}"
                                       for m in MODES if ("bio", m) in means)]
    harder = [r for r in t3 if r.get("harder")]
    if harder:
        lines.append("Both at ≥ 99%, so compared at harder enemies too (sampled, seed means): " + "; ".join(
            f"a_max {a:g}: " + ", ".join(f"{r['space']} {pct(np.mean([cells[i]['success_rate'] for cells in r['harder']]))}"
                                         for r in harder) for i, a in enumerate(HARDER_TABLE3)))
    flagship = [c for s in ACTION_SPACES for c in _table3_cells(t3, "flagship", s, "greedy")]
    if flagship:
        targets.append(_seed_target("The flagship's bar, ≥ 99% at 0.45 in every seed of both spaces, greedy", flagship,
                                    0.99, policy_named=True, kind="flagship", table="table3", mode="greedy"))
        lines += ["", f"{targets[-1]['name']}: {verdict(targets[-1])}."]
    return lines + _your_table3_targets(t3, targets)


def _beyond_teacher_section(data: dict) -> list[str]:
    lines = ["## Beyond the teacher: the flagship run, stage by stage", "",
             "The teacher and the flagship are their cells of Tables 4 and 5; the run's policy at the end of its "
             "warm start and at its end are evaluated on the same episodes.", ""]
    for scenario, rows in data.items():
        accels = [c["enemy_max_accel"] for c in next(iter(rows.values()))]
        lines += [f"**{'Group of 4' if scenario == 'group' else 'Swarm of 12'}**", "",
                  "| policy | " + " | ".join(f"a_max {a:g}" for a in accels) + " |", "|---|" + "---|" * len(accels)]
        lines += [f"| {label} | " + " | ".join(format_cell(c) for c in cells) + " |" for label, cells in rows.items()]
        lines.append("")
    return lines


def _off_table_section(cells: dict) -> list[str]:
    accels = [c["enemy_max_accel"] for c in next(iter(cells.values()))]
    lines = ["## Off the paper's table: the swarm of 12 against faster enemies", "",
             "| policy | " + " | ".join(f"a_max {a:g} (ratio {a / 0.3:.2f})" for a in accels) + " |",
             "|---|" + "---|" * len(accels)]
    lines += [f"| {label} | " + " | ".join(format_cell(c) for c in row) + " |" for label, row in cells.items()]
    return lines + [""]


def _figure17_section(data) -> list[str]:
    f = data["figure17"]
    lines = ["## Figure 17: training curves, from scratch", "", "![Figure 17](fig17_training.png)", "",
             f"Every training episode's outcome as it ended (sampled actions, `episodes.csv` of the runs from scratch), "
             f"as the success rate of each {f['block']} consecutive episodes. Episodes per seed: bio "
             f"{', '.join(f'{n:,}' for n in f['episodes']['bio'])}; original "
             f"{', '.join(f'{n:,}' for n in f['episodes']['original'])}. The curriculum raises the enemy's a_max as the "
             "policy succeeds, so each rise shows as a drop. The paper's two facts, on the mean over the seeds:", ""]
    early, end = f["early"], f["end"]
    slower = early["bio"] < early["original"]
    higher = end["bio"] > end["original"]
    lines.append(f"- bio-inspired slower early: {'yes' if slower else 'no'} (success over the first quarter of the "
                 f"episodes: bio {pct(early['bio'])}, original {pct(early['original'])})")
    lines.append(f"- bio-inspired higher at the end: {'yes' if higher else 'no'} (over the last quarter: "
                 f"bio {pct(end['bio'])}, original {pct(end['original'])})")
    return lines + [""]


def _demo_section(d) -> list[str]:
    g, s = d["group"], d["swarm"]
    lines = ["## Figures 20-23: demonstrations", "",
             f"Group of 4, a_max^enemy = 0.45, layout seed {g['seed']}: **{g['outcome']}** after {g['time_s']:.1f} s "
             f"(paper: interception near {g['paper_time_s']:.0f} s; ours {g['time_s'] - g['paper_time_s']:+.1f} s). "
             f"At the end the UAVs' largest angular gap round the enemy is {g['surround']['max_gap_deg']:.0f}° "
             f"({'they surround it' if g['surround']['surrounded'] else 'they do not surround it'}; the paper describes "
             "a U-shaped formation closing round the enemy).", "",
             "![Figure 20](fig20_group_trajectory.png)", "", "![Figure 21](fig21_group_curves.png)", "",
             "![group episode](group_episode.gif)", "",
             "[The group's episode in the browser](group_episode.html): a page that plays it, offline.", ""]
    found = ("found" if s["found"] else f"not found in {s['searched']} seeds; shown: the first seed")
    lines += [f"Swarm of 12, a_max^enemy = 0.75, layout seed {s['seed']} (an episode where the enemy breaks through "
              f"group 2 and group 1 intercepts, counted from 0; the paper's groups 3 and 2: {found}): "
              f"**{s['outcome']}** after {s['time_s']:.1f} s (paper: near {s['paper_time_s']:.0f} s; ours "
              f"{s['time_s'] - s['paper_time_s']:+.1f} s); attack groups in order, from 0: "
              f"{' → '.join(map(str, s['attack_groups']))}.", "",
              "![Figure 22](fig22_swarm_trajectory.png)", "", "![Figure 23](fig23_swarm_curves.png)", "",
              "![swarm episode](swarm_episode.gif)", "",
              "[The swarm's episode in the browser](swarm_episode.html): a page that plays it, offline.", ""]
    return lines


def _scale_section(rows, cfg) -> list[str]:
    lines = ["## Scale: swarm success vs number of groups", "",
             f"The flagship (trained on one group of 4) plays the attack group; the field grows 58.3 m a zone and "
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
                  + f"; target, no size above 1.5x: {'met' if worst <= 1.5 else 'missed'} (worst {worst:.2f}x). "
                  "The cost falls with size because "
                  "each step's fixed overhead (the loop, the queue, one actor call per attack group) is shared by more UAVs."]
    lines += ["", "![scale](scale.png)", ""]
    return lines


def _ablation_section(data, cfg) -> list[str]:
    lines = ["## The paper's claims, tested", ""]
    for recipe in dict.fromkeys(r["recipe"] for r in data["table3"] if r["recipe"] != YOURS):
        t3 = {r["space"]: r for r in data["table3"] if r["recipe"] == recipe}
        lines += [f"**Bio-inspired vs original action space**, {recipe} runs (Table 3's claim; fresh greedy episodes "
                  "at 0.45, above, per seed): " + "; ".join(
                      f"{s}: " + ", ".join(pct(f["success_rate"]) for f in t3[s]["fresh"]) for s in ACTION_SPACES if s in t3)
                  + ".", ""]
    if "backups" in data:  # not with tables_only
        lines += ["**Backup groups under the PD controller vs static** (swarm of 12, the flagship):", "",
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
    ("reward", "Dense vs sparse reward (§3.3.3): eq. (48)'s potential form, as printed, its success term alone; "
     "PPO from scratch, group of 4 at a_max 0.45", "ablation-reward"),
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
    data = {"runs": user_runs(cfg)}
    data["table3"] = stages.run("Table 3 (both spaces, every seed)", table3, cfg, data["runs"])
    data["table4"] = stages.run("Table 4 (group sweep)", success_vs_accel, cfg, "group", 1, data["runs"])
    data["table5"] = stages.run("Table 5 (swarm sweep)", success_vs_accel, cfg, "swarm", 3, data["runs"])
    for run in data["runs"]:
        run["margin_points"] = run_margins(run, data)

    def figures():
        plot_table_figure(compared(data["table4"]), PAPER_TABLE4, out / "fig18_group_success.png",
                          "Figure 18: attack group of 4 vs the enemy's acceleration (learned: sampled)")
        plot_table_figure(compared(data["table5"]), PAPER_TABLE5, out / "fig19_swarm_success.png",
                          "Figure 19: swarm of 12 (3 groups) vs the enemy's acceleration (learned: sampled)")
        runs = {"bio-inspired": Path(cfg.bio_scratch) / EPISODES, "original": Path(cfg.original_scratch) / EPISODES}
        plot_figure17_episodes(runs, out / "fig17_training.png")
        data["figure17"] = _figure17_facts(runs)

    stages.run("Figures 17-19", figures)
    if not cfg.tables_only:
        _beyond_the_tables(cfg, out, data, stages)
    path = write_report(out, cfg, data, stages.times, command)
    echo(f"wrote {path} ({sum(stages.times.values()):.1f} s)")
    return path


def _beyond_the_tables(cfg: ReportConfig, out: Path, data: dict, stages: _Stages) -> None:
    """The stages after Tables 3-5 and Figures 17-19, into ``data``."""
    data["beyond_teacher"] = stages.run("the flagship run's stages vs its teacher", beyond_teacher, cfg,
                                        data["table4"], data["table5"])
    data["off_table"] = stages.run("off the table (swarm, faster enemies)", off_table, cfg)
    data["demos"] = stages.run("Figures 20-23 and GIFs", demos, cfg, out, cfg.bio, cfg.bio)
    data["scale"] = stages.run("scale study", scale_study, cfg, cfg.bio)
    stages.run("scale plot", plot_scale_figure, data["scale"], out / "scale.png")
    data["backups"] = stages.run("backup ablation", backup_ablation, cfg, cfg.bio,
                                 data["table5"][mode_label(FLAGSHIP, "greedy")])


def _figure17_facts(runs, block: int = 100) -> dict:
    """The paper's two facts on Figure 17's curves: the success per ``block`` training episodes over the first and
    the last quarter of each seed's blocks, averaged over the seeds, for each space; and the episodes per seed."""
    early, end, episodes = {}, {}, {}
    for label, csv_path in runs.items():
        key = "bio" if label.startswith("bio") else "original"
        per_seed = [success_per_block(o, block) for o in episode_outcomes(csv_path).values()]
        quarter = [max(1, len(r) // 4) for r in per_seed]
        early[key] = float(np.mean([r[:q].mean() for r, q in zip(per_seed, quarter)]))
        end[key] = float(np.mean([r[-q:].mean() for r, q in zip(per_seed, quarter)]))
        episodes[key] = [len(r) * block for r in per_seed]
    return dict(early=early, end=end, episodes=episodes, block=block)
