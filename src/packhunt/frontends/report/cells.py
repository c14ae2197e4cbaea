"""The report's evaluations: the cells of Tables 3-5 (every policy on the same episodes, in the paper's world), the
flagship run's stages against its teacher, the swarm past the paper's table, the scale study and the backup ablation;
your runs beside the paper; and every cell in one flat list (report.json's ``cells``)."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.app import trained
from packhunt.app.paper import PAPER_TABLE3, PAPER_TABLE4, PAPER_TABLE5
from packhunt.core.factory import make
from packhunt.core.evaluate import evaluate_grid, summarize_results
from packhunt.core.scripted import get_policy
from packhunt.frontends.report.config import (COMPARED_MODE, FLAGSHIP, HARDER_TABLE3, REPORT_MODES, REPORT_WORLD,
                                              SCRATCH, TEACHER_LABELS, YOURS, ReportConfig, mode_label, other_world,
                                              ours_label, run_header, world_text)
from packhunt.io import read_csv_rows
from packhunt.train import checkpoint
from packhunt.train.metrics import METRICS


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


def _seeds_cells(seeds: list[trained.TrainedPolicy], env, params, cfg: ReportConfig, modes, accels,
                 policy) -> dict[str, list[list[dict]]]:
    """The report's cells of ``seeds`` (the seeds of one run folder, ``policy``: its path as given) in each of
    ``modes`` at ``accels``, tagged: ``{mode: [seed][a_max]}``; one compiled program plays every seed and mode
    (:func:`trained.modes_grid`: each seed's cells in a mode are those of its own grid in that mode)."""
    grids = [trained.modes_grid(learned, env, params, modes, cfg.seed, cfg.episodes, accels) for learned in seeds]
    return {mode: [_tag(g[mode], policy, mode, learned.seed_index) for learned, g in zip(seeds, grids)]
            for mode in modes}


def scale_t_max(groups: int, base_t_max: float = 500.0) -> float:
    """t_max of a swarm of ``groups``: the paper's 500 s up to its 175 m field (3 groups), then in proportion."""
    return base_t_max * max(1.0, groups / 3.0)


def table3(cfg: ReportConfig, yours: list[dict] = (), table4: dict | None = None):
    """Final training success of the runs from scratch, the flagship runs and the eq. (40) runs (their logs), and a
    fresh greedy and sampled evaluation of every seed at 0.45, then each of ``yours`` (:func:`user_runs`) in its
    action space. A seed's cell that ``table4`` (:func:`success_vs_accel` of the group) holds is taken from it: the
    same policy, mode and episodes. Where both spaces from scratch are at >= 99% sampled (seed means), their seeds
    also play :data:`HARDER_TABLE3` sampled (``harder``: per seed, the cells)."""
    runs = (("bio", SCRATCH, cfg.bio_scratch), ("original", SCRATCH, cfg.original_scratch),
            ("bio", "flagship", cfg.bio), ("original", "flagship", cfg.original),
            ("bio", "eq. (40), a_max 0.45", cfg.bio_eq40), ("original", "eq. (40), a_max 0.45", cfg.original_eq40))
    known = _cells_by_policy(table4 or {}, 0.45)
    rows = [_table3_row(space, recipe, folder, cfg, known) for space, recipe, folder in runs]
    rows += [_table3_row(r["action_space"], YOURS, r["path"], cfg, known, r["seed_indices"], r["world"]) for r in yours]
    scratch = [r for r in rows if r["recipe"] == SCRATCH]
    if all(np.mean([c["success_rate"] for c in r["sampled"]]) >= 0.99 for r in scratch):
        for r in scratch:
            seeds = [trained.load(r["folder"], i) for i in range(r["seeds"])]
            env, params = seeds[0].plain_env("group", world=REPORT_WORLD)
            r["harder"] = _seeds_cells(seeds, env, params, cfg, ("sampled",), HARDER_TABLE3, r["folder"])["sampled"]
    return rows


def _cells_by_policy(table: dict, accel: float) -> dict:
    """``{(policy, mode, seed_index): cell}`` of a table's learned cells at ``accel``."""
    return {(c["policy"], c["mode"], c["seed_index"]): c for cells in table.values() for c in cells
            if c["seed_index"] is not None and round(c["enemy_max_accel"], 4) == round(accel, 4)}


def _table3_row(space: str, recipe: str, folder: str, cfg: ReportConfig, known: dict, seed_indices=None,
                world=None) -> dict:
    """A row of Table 3: the run's training log and its seeds (``seed_indices``, default every one) at 0.45 in the
    paper's world, each cell from ``known`` (:func:`_cells_by_policy`) where it is there; ``paper`` is None for a run
    trained in another ``world`` (the fields that differ)."""
    config = trained.load(folder).config
    indices = range(config.run.num_seeds) if seed_indices is None else seed_indices
    seeds = [trained.load(folder, i) for i in indices]
    env, params = seeds[0].plain_env("group", world=REPORT_WORLD)
    # the seeds whose cells known lacks, in both modes
    missing = [s for s in seeds if any((str(folder), m, s.seed_index) not in known for m in REPORT_MODES)]
    ran = _seeds_cells(missing, env, params, cfg, REPORT_MODES, [0.45], folder) if missing else {}
    at = {(m, s.seed_index): c for m, cells in ran.items() for s, (c,) in zip(missing, cells)}
    cells = {m: [known.get((str(folder), m, s.seed_index)) or at[m, s.seed_index] for s in seeds] for m in REPORT_MODES}
    fresh = [dict(c, seed_index=s.seed_index, train_seed=config.run.seed + s.seed_index)
             for s, c in zip(seeds, cells["greedy"])]
    sampled = cells["sampled"]
    return dict(space=space, recipe=recipe, folder=str(folder), seeds=len(fresh), **_training_log(folder), fresh=fresh,
                sampled=sampled, paper=None if world else PAPER_TABLE3[space], world=dict(world or {}))


def _training_log(folder) -> dict:
    """``env_steps``, ``logged_success`` and ``logged_episodes`` of a run's last PPO chunk, from the metrics.csv beside
    its checkpoint (``logged``: whether it has one with a PPO chunk; if not, the checkpoint's env-steps).
    ``logged_success`` is None where no training episode ended in that chunk."""
    source = checkpoint.resolve(folder)
    csv = source.parent / METRICS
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


def _both_modes(learned: trained.TrainedPolicy, env, params, cfg: ReportConfig, accels, label: str, policy) -> dict:
    """``{mode_label(label, mode): cells}`` for the report's modes, :data:`REPORT_MODES`, the compared one (sampled)
    first (``policy``: the checkpoint path as given), both modes in one program."""
    cells = _seeds_cells([learned], env, params, cfg, REPORT_MODES, accels, policy)
    return {mode_label(label, mode): cells[mode][0] for mode in REPORT_MODES}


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
        out[table] = {i: [_margin(c, paper) for c in data[table][mode_label(label, COMPARED_MODE)]]
                      for i, label in run["labels"].items()}
    return out


def uncompared(data: dict) -> set[str]:
    """The rows of Tables 4 and 5 that get no margin to the paper: each mode of your runs from another world."""
    return {mode_label(label, mode) for run in data.get("runs", ()) if not run["compared"]
            for label in run["labels"].values() for mode in REPORT_MODES}


def run_stages(cfg: ReportConfig) -> list[tuple[str, str]]:
    """The flagship run's other policies, ``[(label, checkpoint)]``: the end of its warm start and its end
    (clone.ckpt, final.ckpt, where shipped)."""
    stages = (("clone.ckpt", "its run at the end of the warm start (DAgger)"), ("final.ckpt", "its run at the end (after PPO)"))
    return [(label, str(Path(cfg.bio) / name)) for name, label in stages if (Path(cfg.bio) / name).exists()]


def success_vs_accel(cfg: ReportConfig, scenario: str, groups: int, yours: list[dict] = ()):
    """Every policy of Tables 4/5 over ``cfg.enemy_max_accels``: {label: [cells]}, each learned policy in both modes,
    each seed of ``yours`` (:func:`user_runs`) after the shipped ones; all in the paper's world."""
    accels = cfg.enemy_max_accels
    out = {}
    env, params = make(scenario, groups=groups, action_space="bio")
    rows = learned_rows(cfg) + [(label, r["path"], i) for r in yours for i, label in r["labels"].items()]
    for folder, group in itertools.groupby(rows, key=lambda row: row[1]):  # one folder's seeds
        group = list(group)
        seeds = [trained.load(folder, index) for _, _, index in group]
        space_env, space_params = seeds[0].plain_env(scenario, groups, world=REPORT_WORLD)
        by_mode = _seeds_cells(seeds, space_env, space_params, cfg, REPORT_MODES, accels, folder)
        for i, (label, _, _) in enumerate(group):
            out.update({mode_label(label, mode): by_mode[mode][i] for mode in REPORT_MODES})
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
