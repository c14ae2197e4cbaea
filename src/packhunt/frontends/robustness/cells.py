"""The robustness report's evaluations: every policy's cells at every row (:func:`robustness_cells`), and what each
loses at the combined setting against the paper's world (:func:`combined_losses`)."""

from __future__ import annotations

import math
import time
from pathlib import Path

from packhunt.app import targets, trained
from packhunt.app.robustness import learned_player, player_cells, scripted_player, sensing_rows
from packhunt.frontends.robustness.config import (COMBINED, COMPARED_MODE, RECIPE_NAMES, RobustnessConfig, all_rows,
                                                  seed_label)
from packhunt.params import SENSING_FIELDS

LOSS_TARGET = 0.05
"""the robust policies' IQM may lose at most this much at the combined setting against the paper's world."""
GAP_TARGET = 0.03
"""in the paper's world, the robust policies' IQM may be at most this much below the same space's runs from scratch."""


def seed_count(folder) -> int:
    """How many seeds the run folder (or checkpoint) ``folder`` holds; 0 where it is not there."""
    return trained.load(folder).config.run.num_seeds if Path(folder).exists() else 0


def players(cfg: RobustnessConfig) -> list[tuple]:
    """``[(player, rows)]``: at every row of :func:`all_rows`, the learned policies of ``cfg.learned()`` (seed 0) and
    every seed of the robust runs that are there, then the scripted ones; in the paper's world only, the other seeds
    of the runs from scratch of a space with robust runs (what their IQM is set against). Learned ones play
    :data:`COMPARED_MODE`."""
    every, paper = all_rows(), [{}]
    out = [(learned_player(folder, COMPARED_MODE, 0, label), every) for label, folder in cfg.learned().items()]
    robust = {space: seed_count(folder) for space, folder in cfg.runs("robust").items()}
    for space, folder in cfg.runs("robust").items():
        out += [(learned_player(folder, COMPARED_MODE, i, seed_label(space, "robust", i)), every)
                for i in range(robust[space])]
    for space, folder in cfg.runs("scratch").items():
        later = range(1, seed_count(folder)) if robust[space] else ()
        out += [(learned_player(folder, COMPARED_MODE, i, seed_label(space, "scratch", i)), paper) for i in later]
    return out + [(scripted_player(name), every) for name in cfg.scripted]


def robustness_cells(cfg: RobustnessConfig, echo=print) -> list[dict]:
    """Every player's cells in the group and the swarm at every a_max and row it plays (each player's rows at one
    a_max one program run; the learned ones of one architecture share its compile). Each a_max's line says the
    seconds since the last one (the first of a program with its compile)."""
    out, clock = [], [time.perf_counter()]

    def progress(cells, label, scenario):
        now = time.perf_counter()
        spent, clock[0] = now - clock[0], now
        echo(f"robustness: {label}, {scenario}, a_max {cells[0]['enemy_max_accel']:g}: {len(cells)} rows, paper's "
             f"world {100 * cells[0]['success_rate']:.1f}% ({spent:.1f} s)")

    for player, rows in players(cfg):
        rows = sensing_rows(rows)
        for scenario, groups in (("group", 1), ("swarm", cfg.swarm_groups)):
            out += player_cells(player, scenario, cfg.enemy_max_accels, rows, cfg.seed, cfg.episodes, groups,
                                on_cell=lambda c, p=player, s=scenario: progress(c, p.label, s))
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


def row_policies(cells) -> list[str]:
    """The policies that played every row (not only the paper's world), in order."""
    return list(dict.fromkeys(c["policy"] for c in cells if row_of(c)))


def combined_losses(cells, cfg: RobustnessConfig) -> list[dict]:
    """Per policy that played every row, scenario and a_max: success in the paper's world, at the combined setting,
    and the loss (paper's minus combined, in [0, 1]) with its interval."""
    out = []
    for policy in row_policies(cells):
        for scenario in ("group", "swarm"):
            for accel in cfg.enemy_max_accels:
                paper, combined = find(cells, policy, scenario, accel, {}), find(cells, policy, scenario, accel, COMBINED)
                out.append(dict(policy=policy, scenario=scenario, enemy_max_accel=accel,
                                paper_world=paper["success_rate"], paper_world_ci95=paper["ci95"],
                                combined=combined["success_rate"], combined_ci95=combined["ci95"],
                                loss=paper["success_rate"] - combined["success_rate"],
                                loss_ci95=difference_interval(paper, combined)))
    return out


def seed_policies(cells, space: str, recipe: str) -> list[str]:
    """The labels of ``space``'s ``recipe`` seeds among ``cells`` (:func:`seed_label`), in order."""
    prefix = f"{space} {RECIPE_NAMES[recipe]}, seed "
    return [p for p in dict.fromkeys(c["policy"] for c in cells) if p.startswith(prefix)]


def seeds_iqm(cells, policies, scenario: str, accel: float, row: dict) -> dict:
    """:func:`packhunt.app.targets.iqm` of ``policies``' success in ``scenario`` at ``accel`` and ``row``."""
    return targets.iqm([find(cells, p, scenario, accel, row)["success_rate"] for p in policies])


def robust_targets(cells, cfg: RobustnessConfig) -> list[dict]:
    """Per robust space, scenario and a_max: the IQM over its seeds (:func:`packhunt.app.targets.iqm`) in the
    paper's world and at the combined setting, the loss between them (met at most :data:`LOSS_TARGET`), and the
    IQM of the same space's seeds from scratch in the paper's world (met if the robust IQM is at most
    :data:`GAP_TARGET` below it)."""
    out = []
    for space in cfg.runs("robust"):
        robust, scratch = seed_policies(cells, space, "robust"), seed_policies(cells, space, "scratch")
        if not robust:
            continue
        for scenario in ("group", "swarm"):
            for accel in cfg.enemy_max_accels:
                paper, combined, base = (seeds_iqm(cells, policies, scenario, accel, row)
                                         for policies, row in ((robust, {}), (robust, COMBINED), (scratch, {})))
                loss, gap = paper["iqm"] - combined["iqm"], base["iqm"] - paper["iqm"]
                out.append(dict(space=space, scenario=scenario, enemy_max_accel=accel, paper_world=paper,
                                combined=combined, scratch_paper_world=base, loss=loss,
                                loss_met=round(loss, 9) <= LOSS_TARGET, below_scratch=gap,
                                below_scratch_met=round(gap, 9) <= GAP_TARGET))
    return out

