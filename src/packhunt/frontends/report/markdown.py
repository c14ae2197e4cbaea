"""REPORT.md, section by section, and report.json beside it (:func:`write_report`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from packhunt.app.paper import PAPER_TABLE3, PAPER_TABLE4, PAPER_TABLE5
from packhunt.app.results import format_cell, interval, outcome_share, pct, seconds
from packhunt.frontends.report.cells import report_cells, uncompared
from packhunt.frontends.report.config import (COMPARED_MODE, FLAGSHIP, HARDER_TABLE3, OURS, REPORT_MODES, RUN_FOLDERS,
                                              SCRATCH, YOURS, ReportConfig, compared, mode_label, ours_label, world_text)
from packhunt.frontends.report.targets import (TABLE4_AIMS, TABLE5_AIMS, iqm_flagship_target, iqm_floor_targets,
                                               iqm_target, paper_target, policy_key, seed_meets_target, seed_target,
                                               verdict)
from packhunt.io import atomic_write_text
from packhunt.params import ACTION_SPACES


def _header(cfg: ReportConfig, data: dict, command: str) -> list[str]:
    folders = ", ".join(f"`{getattr(cfg, name)}`" for name in RUN_FOLDERS)
    yours = [f"`{r['path']}`" for r in data.get("runs", ())]
    return [
        "# packhunt: reproduction of Wang et al. (2023), Tables 3-5 and Figures 17-23",
        "",
        *([_preview_note(cfg), ""] if cfg.preview else []),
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


def _preview_note(cfg: ReportConfig) -> str:
    """The preview's warning (``packhunt reproduce --quick``): its episodes and how wide its intervals are."""
    half = lambda n: 100 * 1.959964 * 0.5 / n ** 0.5  # noqa: E731 (a Wilson interval's half-width at 50%, about)
    return (f"**A preview** (`--quick`): {cfg.episodes} episodes a cell, so a cell's 95% interval is up to about "
            f"±{half(cfg.episodes):.0f} points wide (±{half(1000):.1f} at the full report's 1000), shown beside every "
            "cell of Tables 4 and 5. Its verdicts against the paper are a preview's too: `make reproduce` writes the "
            "report itself.")


def _per_seed(cells) -> str:
    """Each seed's success in order: ``98.7%, 99.1%, 97.4%`` (each after its seed index unless they are 0, 1, ...)."""
    plain = [c.get("seed_index") for c in cells] == list(range(len(cells)))
    return ", ".join(pct(c["success_rate"]) if plain else f"{c['seed_index']}: {pct(c['success_rate'])}" for c in cells)


def _table3_section(t3, cells: list, targets: list, seeds: dict | None = None) -> list[str]:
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
    return lines + [""] + _table3_targets(t3, targets, seeds) + [""]


def _table3_label(row: dict) -> str:
    if row["recipe"] == YOURS:
        return f"**{YOURS}**" + (f", trained in another world ({world_text(row['world'])}); played in the paper's, not "
                                 "compared with it" if row["world"] else "")
    return row["recipe"] if row["recipe"] == SCRATCH else f"with teacher: {row['recipe']}"


def _table3_cells(t3, recipe: str, space: str, mode: str) -> list:
    key = "fresh" if mode == "greedy" else "sampled"
    return [c for r in t3 if r["space"] == space and r["recipe"] == recipe for c in r[key]]


def _iqm_text(row: dict) -> str:
    """``IQM 98.6% [97.9%, 99.1%], worst 97.4% (seed index 2)``."""
    ci = "" if row["ci95"] is None else f" [{pct(row['ci95'][0])}, {pct(row['ci95'][1])}]"
    return f"IQM {pct(row['iqm'])}{ci}, worst {pct(row['worst'])} (seed index {row['worst_seed']})"


def _table3_targets(t3, targets: list, seeds: dict | None = None) -> list[str]:
    """The paper's Table 3 for the runs from scratch (every seed, both modes, bio ≥ 97% and original ≥ 89%), the two
    spaces' seed means (and at the harder a_max when both are ≥ 99%), and the flagship's bar: ≥ 99% at 0.45 in every
    seed, greedy; the targets are added to ``targets``."""
    lines = ["The paper's Table 3 as the bar for the runs from scratch, every seed at 0.45 in both modes (a seed meets "
             "it when the upper end of its Wilson 95% interval is at or above the paper's value), and the seeds' IQM "
             "with no margin:"]
    for space in ACTION_SPACES:
        for mode in REPORT_MODES:
            cells = _table3_cells(t3, SCRATCH, space, mode)
            if cells:
                paper = PAPER_TABLE3[space]
                who = dict(table="table3", policy=cells[0]["policy"], mode=mode)
                targets.append(seed_meets_target(f"{space}, {mode}, every seed meets {paper:.0%}", cells, paper,
                                                 kind="table3", **who))
                lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])}")
                if seeds and space in seeds:
                    targets.append(iqm_target(f"{space}, {mode}, the seeds' IQM ≥ {paper:.0%}", seeds[space][mode],
                                              {0.45: paper}, **who))
                    lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])} ({_iqm_text(seeds[space][mode][0])})")
    means = {(s, m): float(np.mean([c["success_rate"] for c in _table3_cells(t3, SCRATCH, s, m)]))
             for s in ACTION_SPACES for m in REPORT_MODES if _table3_cells(t3, SCRATCH, s, m)}
    if ("bio", "sampled") in means and ("original", "sampled") in means:
        lines += ["", "Bio-inspired against original from scratch, on the seed means at 0.45 (the paper: 97% against "
                  "89%): " + "; ".join(f"{m}: bio {pct(means['bio', m])}, original {pct(means['original', m])}"
                                       for m in REPORT_MODES if ("bio", m) in means)]
    harder = [r for r in t3 if r.get("harder")]
    if harder:
        lines.append("Both at ≥ 99%, so compared at harder enemies too (sampled, seed means): " + "; ".join(
            f"a_max {a:g}: " + ", ".join(f"{r['space']} {pct(np.mean([cells[i]['success_rate'] for cells in r['harder']]))}"
                                         for r in harder) for i, a in enumerate(HARDER_TABLE3)))
    flagship = [c for s in ACTION_SPACES for c in _table3_cells(t3, "flagship", s, "greedy")]
    if flagship:
        targets.append(seed_target("The flagship's bar, ≥ 99% at 0.45 in every seed of both spaces, greedy", flagship,
                                    0.99, policy_named=True, kind="flagship", table="table3", mode="greedy"))
        lines += ["", f"{targets[-1]['name']}: {verdict(targets[-1])}."]
    return lines + _your_table3_targets(t3, targets)


def _your_table3_targets(t3, targets: list) -> list[str]:
    """Each of your runs against the paper's Table 3, every seed at 0.45 in both modes (none from another world)."""
    lines = []
    for r in (r for r in t3 if r["recipe"] == YOURS):
        if r["paper"] is None:
            lines.append(f"- {YOURS} `{r['folder']}` ({r['space']}): not compared with the paper's "
                         f"{PAPER_TABLE3[r['space']]:.0%}, trained in another world ({world_text(r['world'])})")
            continue
        for mode, key in (("sampled", "sampled"), ("greedy", "fresh")):
            targets.append(seed_target(f"{YOURS} `{r['folder']}` ({r['space']}), {mode}, ≥ {r['paper']:.0%} in every "
                                        "seed shown", r[key], r["paper"], kind="table3", table="table3",
                                        policy=r["folder"], mode=mode))
            lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])}")
    return ["", "Your runs against the paper's Table 3:"] + lines if lines else []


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
    by_mode = {m: {keys[label]: c for label, c in curves.items() if (c[0]["mode"] or COMPARED_MODE) == m}
               for m in REPORT_MODES}
    lines = [f"## {title}", "", "Success at each enemy a_max [m/s²] (its ratio to our a_max), with sampled actions for "
             "the learned policies (the mode compared with the paper) and the scripted ones as they are:", ""]
    lines += _short_table(by_mode[COMPARED_MODE], paper, cfg.preview)
    if by_mode["greedy"]:
        lines += ["", "The same learned policies with greedy (argmax) actions:", ""] + _short_table(
            by_mode["greedy"], paper, cfg.preview)
    lines += ["", "Policies:", ""] + _legend(curves, keys) + [""]
    seeds = data.get("seeds", {}).get(key, {})
    if seeds:
        lines += _seeds_table(seeds, paper) + [""]
    lines += _details(f"{title.split(':')[0]}: every cell with its interval and its margin to the paper",
                      [(f"`{keys[c['label']]}`", c) for c in cells if c["table"] == key])
    return lines + _table_targets(data, keys, targets, key, paper, aims) + ["", figure, ""]


def _seeds_table(seeds: dict, paper: dict) -> list[str]:
    """Ours from scratch over its seeds, each mode: each row's IQM, its stratified bootstrap 95% interval and the
    worst seed (``seeds``: ``{space: {mode: rows}}`` of :mod:`.seeds`)."""
    lines = []
    for mode in REPORT_MODES:
        heads = [f"{SPACE_KEYS[s]}: IQM [95% CI], worst (seed)" for s in seeds]
        lines += [f"Ours from scratch over its seeds, {mode} (the interquartile mean across the seeds, its stratified "
                  "bootstrap 95% interval as rliable computes it, and the worst seed):", "",
                  "| a_max (ratio) | paper | " + " | ".join(heads) + " |", "|---|---:|" + "---|" * len(heads)]
        for i, row in enumerate(next(iter(seeds.values()))[mode]):
            a = row["enemy_max_accel"]
            lines.append(f"| {a:.2f} ({a / 0.3:.2f}) | {pct(paper.get(round(a, 4)))} | " + " | ".join(
                _iqm_cell(rows[mode][i]) for rows in seeds.values()) + " |")
        lines.append("")
    return lines


def _iqm_cell(row: dict) -> str:
    ci = "" if row["ci95"] is None else f" [{pct(row['ci95'][0])}, {pct(row['ci95'][1])}]"
    return f"{pct(row['iqm'])}{ci}, {pct(row['worst'])} ({row['worst_seed']})"


SPACE_KEYS = {"bio": "bio", "original": "orig"}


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
        targets.append(paper_target(f"`{keys[label]}`", cells, paper, key))
        lines.append(f"- {targets[-1]['name']}: {verdict(targets[-1])}")
    seeds = data.get("seeds", {}).get(key, {})
    if seeds:
        lines += ["", "Ours from scratch over its seeds: the IQM at or above the paper's value in every row (no "
                  "margin), and beyond the paper, at or above the flagship and the bars set for it:"]
    for space, by_mode in seeds.items():
        for mode, rows in by_mode.items():
            who = dict(table=key, policy=curves[mode_label(ours_label(space, 0), mode)][0]["policy"], mode=mode)
            found = [iqm_target("the IQM ≥ the paper's row", rows, paper, **who)]
            theirs = curves.get(mode_label(FLAGSHIP, mode))
            if theirs is not None:
                found.append(iqm_flagship_target(rows, theirs, **who))
            found += iqm_floor_targets(rows, aims, **who)
            targets += found
            lines.append(f"- `{SPACE_KEYS[space]}`, {mode}: " + "; ".join(f"{t['name']}: {verdict(t)}" for t in found))
    return lines


def _short_table(columns: dict, paper: dict, with_interval: bool = False) -> list[str]:
    """Rows: each enemy a_max (its ratio to ours); columns: the paper's, then ``{key: cells}``; a cell: success (and
    its interval, ``with_interval``)."""
    show = format_cell if with_interval else (lambda c: pct(c["success_rate"]))  # noqa: E731
    accels = [c["enemy_max_accel"] for c in next(iter(columns.values()))]
    lines = ["| a_max (ratio) | paper | " + " | ".join(columns) + " |", "|---|" + "---:|" * (len(columns) + 1)]
    for i, a in enumerate(accels):
        lines.append(f"| {a:.2f} ({a / 0.3:.2f}) | {pct(paper.get(round(a, 4)))} | "
                     + " | ".join(show(cells[i]) for cells in columns.values()) + " |")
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
    h = f["heldout"]
    lines = ["## Figure 17: training curves, from scratch", "", "![Figure 17](fig17_training.png)", "",
             f"Left: each seed's policy on the held-out episodes of the group at the paper's a_max {h['accel']:g} "
             "(sampled actions, the mode of the training's evaluation; `eval_cells` of the runs' `metrics.csv`), against "
             "the training episodes so far, with the seeds' IQM in bold and the curriculum's level (the enemy's a_max "
             "the training plays) on the second axis. Right: every training episode's outcome as it ended (`episodes.csv`),"
             f" as the success of each {f['block']} consecutive episodes at the level the curriculum set, so each rise "
             "shows as a drop. Episodes per seed: bio "
             f"{', '.join(f'{n:,}' for n in f['episodes']['bio'])}; original "
             f"{', '.join(f'{n:,}' for n in f['episodes']['original'])} (the paper: 45,000).", ""]
    if h["early"].get("bio") is None or h["early"].get("original") is None:
        return lines + ["The runs shipped log no held-out cells, so the paper's two facts are not measured here.", ""]
    slower, higher = h["early"]["bio"] < h["early"]["original"], h["end"]["bio"] > h["end"]["original"]
    lines += ["The paper's two facts, on the IQM of the seeds of each space (each seed's mean held-out success at "
              f"{h['accel']:g} over the first and the last quarter of its training episodes):", "",
              f"- bio-inspired slower early: {'yes' if slower else 'no'} (first quarter: bio {pct(h['early']['bio'])}, "
              f"original {pct(h['early']['original'])})",
              f"- bio-inspired higher at the end: {'yes' if higher else 'no'} (last quarter: bio {pct(h['end']['bio'])}, "
              f"original {pct(h['end']['original'])})"]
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
        per_mode = []
        for mode, key in (("sampled", "sampled"), ("greedy", "fresh")):
            per_mode.append(f"{mode}: " + "; ".join(f"{s} " + ", ".join(pct(c["success_rate"]) for c in t3[s][key])
                                                    for s in ACTION_SPACES if s in t3))
        lines += [f"**Bio-inspired vs original action space**, {recipe} runs (Table 3's claim, the paper: bio 97%, "
                  "original 89%; fresh episodes at 0.45, above, per seed, sampled as compared with the paper and "
                  "greedy beside it): " + " | ".join(per_mode) + ".", ""]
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


def write_report(out: Path, cfg: ReportConfig, data: dict, times: dict, command: str) -> Path:
    """REPORT.md (the sections of the stages ``data`` holds) and report.json (``data`` itself, with every cell in
    one flat list, ``cells``, and the targets, ``targets``) in ``out``."""
    cells, targets = report_cells(data), []
    lines = _header(cfg, data, command) + _table3_section(data["table3"], cells, targets,
                                                          data.get("seeds", {}).get("table3"))
    for table in TABLES:
        lines += _table_section(data, cfg, cells, targets, *table)
    if "beyond_teacher" in data:  # not with tables_only
        lines += _beyond_teacher_section(data["beyond_teacher"]) + _off_table_section(data["off_table"])
    lines += _figure17_section(data)
    if "demos" in data:
        lines += _demo_section(data["demos"]) + _scale_section(data["scale"], cfg)
    lines += _ablation_section(data, cfg)
    if (out / "ROBUSTNESS.md").exists():  # make robustness: the world the paper assumed away
        lines += ["## Beyond the paper's world: sensing delay, noise, lost messages", "",
                  "The shipped policies against what the paper's §5 assumed away: [ROBUSTNESS.md](ROBUSTNESS.md).", ""]
    lines += ["## Stage times (this run)", "", "| stage | seconds |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in times.items()]
    lines += [f"| total | {sum(times.values()):.1f} |", ""]
    path = out / "REPORT.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    report = dict(dict(config=dataclasses.asdict(cfg), times=times, **data), cells=cells, targets=targets)
    atomic_write_text(out / "report.json", json.dumps(report, indent=1, default=float))
    return path
