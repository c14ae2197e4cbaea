"""The robustness report's evaluations: every policy's cells at every row (:func:`robustness_cells`), and what each
loses at the combined setting against the paper's world (:func:`combined_losses`)."""

from __future__ import annotations

import math

from packhunt.app.robustness import learned_player, player_cells, scripted_player, sensing_rows
from packhunt.frontends.robustness.config import COMBINED, COMPARED_MODE, RobustnessConfig, all_rows
from packhunt.params import SENSING_FIELDS


def players(cfg: RobustnessConfig) -> list:
    """The learned policies (seed 0, :data:`COMPARED_MODE`), then the scripted ones."""
    learned = [learned_player(folder, COMPARED_MODE, 0, label) for label, folder in cfg.learned().items()]
    return learned + [scripted_player(name) for name in cfg.scripted]


def robustness_cells(cfg: RobustnessConfig, echo=print) -> list[dict]:
    """Every player's cells in the group and the swarm at every a_max and row of :func:`all_rows` (each player's
    rows at one a_max one program run)."""
    rows, out = sensing_rows(all_rows()), []
    for player in players(cfg):
        for scenario, groups in (("group", 1), ("swarm", cfg.swarm_groups)):
            cells = player_cells(player, scenario, cfg.enemy_max_accels, rows, cfg.seed, cfg.episodes, groups,
                                 on_cell=lambda c, p=player, s=scenario: echo(
                                     f"robustness: {p.label}, {s}, a_max {c[0]['enemy_max_accel']:g}: "
                                     f"{len(c)} rows, paper's world {100 * c[0]['success_rate']:.1f}%"))
            out += cells
    return out


def row_of(cell: dict) -> dict:
    """The sensing fields of a cell that are not 0."""
    return {name: cell[name] for name in SENSING_FIELDS if cell[name]}


def find(cells, policy: str, scenario: str, accel: float, row: dict) -> dict:
    """The cell of ``policy`` in ``scenario`` at ``accel`` and ``row``."""
    for cell in cells:
        if (cell["policy"], cell["scenario"]) == (policy, scenario) and math.isclose(cell["enemy_max_accel"], accel) \
                and row_of(cell) == {k: v for k, v in row.items() if v}:
            return cell
    raise KeyError((policy, scenario, accel, row))


def difference_interval(a: dict, b: dict) -> list[float]:
    """Newcombe's 95% interval of ``a``'s success minus ``b``'s, from their Wilson intervals (independent samples:
    conservative for the same episodes)."""
    p1, (l1, u1), p2, (l2, u2) = a["success_rate"], a["ci95"], b["success_rate"], b["ci95"]
    d = p1 - p2
    return [d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)]


def combined_losses(cells, cfg: RobustnessConfig) -> list[dict]:
    """Per policy, scenario and a_max: success in the paper's world, at the combined setting, and the loss (paper's
    minus combined, in [0, 1]) with its interval."""
    out = []
    for policy in dict.fromkeys(c["policy"] for c in cells):
        for scenario in ("group", "swarm"):
            for accel in cfg.enemy_max_accels:
                paper, combined = find(cells, policy, scenario, accel, {}), find(cells, policy, scenario, accel, COMBINED)
                out.append(dict(policy=policy, scenario=scenario, enemy_max_accel=accel,
                                paper_world=paper["success_rate"], paper_world_ci95=paper["ci95"],
                                combined=combined["success_rate"], combined_ci95=combined["ci95"],
                                loss=paper["success_rate"] - combined["success_rate"],
                                loss_ci95=difference_interval(paper, combined)))
    return out
