"""ROBUSTNESS.md and robustness.json: a table per factor (success with its Wilson 95% interval, folded), the
combined setting's loss per policy, the figures."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from packhunt.frontends.robustness.cells import GAP_TARGET, LOSS_TARGET, find, row_policies
from packhunt.frontends.robustness.config import COMBINED, FACTORS, RobustnessConfig
from packhunt.io import atomic_write_text


def pct(rate: float) -> str:
    return f"{100 * rate:.1f}%"


def with_interval(cell: dict) -> str:
    low, high = cell["ci95"]
    return f"{pct(cell['success_rate'])} [{100 * low:.1f}, {100 * high:.1f}]"


def _value(factor: dict, row: dict) -> str:
    return ", ".join(f"{v:g}" for v in row.values())


def _fields(factor: dict) -> str:
    """The fields a factor's columns give, in order: ``position_noise, velocity_noise``."""
    return ", ".join(factor["rows"][0])


def _factor_section(name: str, factor: dict, cells, cfg: RobustnessConfig, policies) -> list[str]:
    """One factor's figure and its folded table: a row per policy and scenario, a column per a_max and value."""
    columns = [(a, row) for a in cfg.enemy_max_accels for row in factor["rows"]]
    head = " | ".join(f"{a:g}: {_value(factor, row)}" for a, row in columns)
    lines = [f"## {factor['title']}", "", f"![{factor['title']}](robustness_{name}.png)", "",
             "<details>", f"<summary>{factor['title']}: success (Wilson 95%) at each a_max^enemy: "
             f"{_fields(factor)}</summary>", "",
             f"| policy | scenario | {head} |", "|---|---|" + "---:|" * len(columns)]
    for policy in policies:
        for scenario in ("group", "swarm"):
            values = [with_interval(find(cells, policy, scenario, a, row)) for a, row in columns]
            lines.append(f"| {policy} | {scenario} | " + " | ".join(values) + " |")
    return lines + ["", "</details>", ""]


def _combined_section(losses) -> list[str]:
    setting = ", ".join(f"{k} {v:g}" for k, v in COMBINED.items())
    lines = ["## The combined setting against the paper's world", "",
             f"Combined: {setting}. Loss at the combined setting = success in the paper's world minus success at "
             "the combined setting, in points, with Newcombe's 95% interval of the difference.", "",
             "| policy | scenario | a_max^enemy | paper's world | combined | loss at the combined setting |",
             "|---|---|---:|---:|---:|---:|"]
    for r in losses:
        low, high = r["loss_ci95"]
        lines.append(f"| {r['policy']} | {r['scenario']} | {r['enemy_max_accel']:g} | {pct(r['paper_world'])} | "
                     f"{pct(r['combined'])} | {100 * r['loss']:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}] |")
    return lines + [""]


def _iqm_text(value: dict) -> str:
    interval = value["ci95"]
    shown = f" [{100 * interval[0]:.1f}, {100 * interval[1]:.1f}]" if interval else ""
    return f"{pct(value['iqm'])}{shown} ({value['seeds']})"


def _targets_section(rows) -> list[str]:
    """The robust policies' IQM over their seeds against the two targets (issue 35)."""
    if not rows:
        return ["## The robust policies", "",
                "No robust policies here (`checkpoints/*-robust`, `--preset robust`).", ""]
    lines = ["## The robust policies against their targets", "",
             "The interquartile mean over each run's seeds, with its stratified bootstrap 95% interval (as the "
             "report's, rliable's) and the seeds counted. Targets: a loss at the combined setting of at most "
             f"{100 * LOSS_TARGET:g} points, and in the paper's world at most {100 * GAP_TARGET:g} points below the "
             "same space's seeds from scratch.", "",
             "| space | scenario | a_max^enemy | robust, paper's world | robust, combined | loss | from scratch, "
             "paper's world | robust below it |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['space']} | {r['scenario']} | {r['enemy_max_accel']:g} | {_iqm_text(r['paper_world'])} | "
                     f"{_iqm_text(r['combined'])} | {100 * r['loss']:+.1f} ({'met' if r['loss_met'] else 'missed'}) | "
                     f"{_iqm_text(r['scratch_paper_world'])} | {100 * r['below_scratch']:+.1f} "
                     f"({'met' if r['below_scratch_met'] else 'missed'}) |")
    return lines + [""]


def write_robustness(out: Path, cfg: RobustnessConfig, cells, losses, robust, times: dict, command: str) -> Path:
    """ROBUSTNESS.md and robustness.json (the config, the times, every cell, the combined losses, the robust
    policies' targets) in ``out``."""
    policies = row_policies(cells)
    lines = ["# packhunt: robustness to what the paper assumed away (sensing delay, noise, lost messages)", "",
             *([f"**A preview** (`--quick`): {cfg.episodes} episodes a cell.", ""] if cfg.preview else []),
             f"Written by `{command}`. {cfg.episodes} episodes a cell (episode seed {cfg.seed}; the same episodes "
             "for every policy and row). Learned policies play sampled actions (the report's compared mode, decision "
             "T23): seed 0 of the flagship and of each run from scratch, every seed of the robust runs (and then the "
             "same space's other seeds from scratch in the paper's world only, for their targets); `formation` is "
             "scripted. Every env senses, the ring held at 1.0 s; a policy's rows at one a_max are one program "
             "(docs/decisions.md, R13). The paper's world is the row of zeros. "
             "Our UAVs act on what they sense; the world, the enemy and the interception rule are the true ones "
             "(W8). See [REPORT.md](REPORT.md) for the paper's tables.", ""]
    lines += _targets_section(robust) + _combined_section(losses)
    for name, factor in FACTORS.items():
        lines += _factor_section(name, factor, cells, cfg, policies)
    lines += ["## Times (this run)", "", "| stage | seconds |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in times.items()] + [""]
    path = out / "ROBUSTNESS.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    data = dict(config=dataclasses.asdict(cfg), command=command, times=times, combined=COMBINED,
                factors={n: f["rows"] for n, f in FACTORS.items()}, combined_losses=losses, robust_targets=robust,
                cells=cells)
    atomic_write_text(out / "robustness.json", json.dumps(data, indent=1, default=float))
    return path
