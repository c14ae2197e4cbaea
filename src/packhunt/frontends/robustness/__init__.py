"""The robustness report: what the paper's §5 assumed away (sensing delay, noise, lost messages), each shipped
policy against it.

``packhunt robustness`` (``make robustness``) evaluates the flagship, seed 0 of each space from scratch and the
scripted ``formation`` (no training) in the group and the swarm of 12 at a_max 0.45 and 0.75, one factor at a time
and at the combined setting (decision R13), and writes ``results/ROBUSTNESS.md``, ``robustness.json`` and one
figure per factor (``robustness_<factor>.png``). ``REPORT.md`` links it when it is there.

The package, by responsibility: :mod:`.config` (:class:`RobustnessConfig`, the factors and rows), :mod:`.cells`
(the evaluations through :mod:`packhunt.app.robustness`, the combined losses), :mod:`.markdown` (ROBUSTNESS.md and
robustness.json) and :mod:`.figures`; here :func:`build_robustness` runs them in order.
"""

from __future__ import annotations

import time
from pathlib import Path

from packhunt.frontends.robustness.cells import combined_losses, find, robust_targets, robustness_cells, row_policies
from packhunt.frontends.robustness.config import FACTORS, RobustnessConfig
from packhunt.frontends.robustness.figures import plot_factor
from packhunt.frontends.robustness.markdown import write_robustness

__all__ = ["RobustnessConfig", "build_robustness"]


def factor_series(cells, factor: dict, cfg: RobustnessConfig) -> dict:
    """``{policy: {(scenario, a_max): [cells in the factor's row order]}}`` of one factor, each run at its seed 0
    (the figure's lines; the tables have every seed)."""
    policies = [p for p in row_policies(cells) if ", seed " not in p or p.endswith(", seed 0")]
    return {p: {(s, a): [find(cells, p, s, a, row) for row in factor["rows"]]
                for s in ("group", "swarm") for a in cfg.enemy_max_accels} for p in policies}


def build_robustness(cfg: RobustnessConfig, echo=print, command: str = "packhunt robustness") -> Path:
    """Every cell, the figures, ROBUSTNESS.md and robustness.json in ``cfg.out``; returns the Markdown's path."""
    cfg = cfg.validate()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    cells = robustness_cells(cfg, echo)
    times = {"cells": time.perf_counter() - start}
    panels = [(s, a) for s in ("group", "swarm") for a in cfg.enemy_max_accels]
    for name, factor in FACTORS.items():
        plot_factor(factor, factor_series(cells, factor, cfg), panels, out / f"robustness_{name}.png",
                    f"{factor['title']}: success of each policy ({cfg.episodes} episodes a point)")
    times["figures"] = time.perf_counter() - start - times["cells"]
    path = write_robustness(out, cfg, cells, combined_losses(cells, cfg), robust_targets(cells, cfg), times, command)
    echo(f"wrote {path} ({time.perf_counter() - start:.1f} s)")
    return path
