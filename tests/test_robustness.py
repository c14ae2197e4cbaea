"""The robustness report (make robustness): the rows of sensing settings as one program (core/sweep_eval), a
player's labelled cells (app/robustness), ROBUSTNESS.md, robustness.json and the figures from cells, REPORT.md's
link; the whole command end to end is slow."""

from __future__ import annotations

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.app.robustness import learned_player, player_cells, player_env, scripted_player, sensing_rows
from packhunt.core.evaluate import run_episodes, run_episodes_grid
from packhunt.core.scripted import get_policy
from packhunt.core.sweep_eval import run_episodes_cells
from packhunt.frontends.robustness import build_robustness, factor_series
from packhunt.frontends.robustness.cells import (combined_losses, difference_interval, robust_targets, row_policies,
                                               seed_count)
from packhunt.frontends.robustness.config import COMBINED, FACTORS, RobustnessConfig, all_rows
from packhunt.frontends.robustness.figures import plot_factor
from packhunt.frontends.robustness.markdown import write_robustness
from packhunt.params import ConfigError, SENSING_FIELDS

N = 6  # episodes a cell: a smoke test


@pytest.fixture(scope="module")
def sensing_group():
    env, params = packhunt.make("group", sensing=True, max_sensing_delay=5, enemy_max_accel=0.75)
    return env, params, get_policy("formation", env)


@pytest.mark.slow
def test_rows_of_one_field_are_the_a_max_grids_machinery(sensing_group):
    env, params, policy = sensing_group
    key = jax.random.PRNGKey(0)
    rows = jax.jit(lambda p, k: run_episodes_cells(env, p, policy, k, N, {"sensing_delay": jnp.asarray([0.0, 0.6])}))
    grid = jax.jit(lambda p, k: run_episodes_grid(env, p, policy, k, N, "sensing_delay", [0.0, 0.6]))
    a, b = rows(params, key), grid(params, key)
    np.testing.assert_array_equal(a.outcome, b.outcome)
    np.testing.assert_array_equal(a.steps, b.steps)


@pytest.mark.slow
def test_a_row_of_two_fields_plays_as_the_env_at_those_values(sensing_group):
    env, params, policy = sensing_group
    key = jax.random.PRNGKey(1)
    table = {"position_noise": jnp.asarray([0.0, 2.0]), "velocity_noise": jnp.asarray([0.0, 0.2])}
    rows = jax.jit(lambda p, k, t: run_episodes_cells(env, p, policy, k, N, t))(params, key, table)
    alone = jax.jit(lambda p, k: run_episodes(env, p, policy, k, N))(
        params.replace(position_noise=jnp.float32(2.0), velocity_noise=jnp.float32(0.2)), key)
    np.testing.assert_array_equal(rows.outcome[1], alone.outcome)
    np.testing.assert_array_equal(rows.steps[1], alone.steps)
    with pytest.raises(ConfigError, match="not one length each"):
        run_episodes_cells(env, params, policy, key, N, {"position_noise": [0.0, 1.0], "velocity_noise": [0.0]})
    with pytest.raises(ConfigError, match="'noise' is not an EnvParams field"):
        run_episodes_cells(env, params, policy, key, N, {"noise": [0.0]})


@pytest.mark.slow
def test_a_players_cells_are_labelled_with_their_row():
    rows = sensing_rows([{}, {"position_noise": 5.0, "velocity_noise": 0.5}])
    cells = player_cells(scripted_player("formation"), "group", (0.45,), rows, seed=0, episodes=N)
    assert [(c["position_noise"], c["velocity_noise"], c["sensing_delay"]) for c in cells] == [(0, 0, 0), (5, 0.5, 0)]
    assert all(c["episodes"] == N and c["policy"] == "formation" and len(c["ci95"]) == 2 for c in cells)


def test_a_learned_players_world_adds_to_its_own_but_not_the_sensing_fields():
    # checkpoints/bio-scratch decides on what it senses, unfiltered (position_filter 0): `world` adds the estimator's
    # field to its own world, and a sensing field it names is left to the rows (0 here, the paper's world).
    plain = learned_player("checkpoints/bio-scratch", "sampled")
    filtered = learned_player("checkpoints/bio-scratch", "sampled",
                              world={"position_filter": 8.0, "sensing_delay": 0.6})
    (_, before), (env, after) = player_env(plain, "group", 1), player_env(filtered, "group", 1)
    assert env.config.sensing and env.config.max_sensing_delay == 5
    assert float(before.position_filter) == 0.0 and float(after.position_filter) == 8.0
    assert float(before.sensing_delay) == float(after.sensing_delay) == 0.0
    assert float(after.enemy_max_accel) == float(before.enemy_max_accel)


def _fake_cells(cfg):
    """A cell for every policy, scenario, a_max and row, success falling with the row's index."""
    out = []
    for policy in ("a", "b"):
        for scenario in ("group", "swarm"):
            for accel in cfg.enemy_max_accels:
                for i, row in enumerate(all_rows()):
                    rate = 1.0 - 0.05 * i
                    out.append(dict(policy=policy, scenario=scenario, enemy_max_accel=accel, success_rate=rate,
                                    ci95=[rate - 0.02, min(1.0, rate + 0.02)], episodes=100,
                                    **{name: float(row.get(name, 0.0)) for name in SENSING_FIELDS}))
    return out


def test_the_markdown_json_and_figures_from_cells(tmp_path):
    cfg = RobustnessConfig(out=str(tmp_path), episodes=100)
    cells = _fake_cells(cfg)
    losses = combined_losses(cells, cfg)
    assert len(losses) == 2 * 2 * 2 and losses[0]["loss"] == pytest.approx(0.05 * (len(all_rows()) - 1))
    for name, factor in FACTORS.items():
        plot_factor(factor, factor_series(cells, factor, cfg), [("group", 0.45), ("swarm", 0.75)],
                    tmp_path / f"robustness_{name}.png", name)
    path = write_robustness(tmp_path, cfg, cells, losses, [], {"cells": 1.0}, "packhunt robustness")
    text = path.read_text()
    assert "loss at the combined setting" in text and "<details>" in text and "100.0% [98.0, 100.0]" in text
    assert "No robust policies here" in text
    data = json.loads((tmp_path / "robustness.json").read_text())
    assert data["combined"] == COMBINED and len(data["cells"]) == len(cells) and "loss_ci95" in data["combined_losses"][0]
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["robustness_delay.png", "robustness_loss.png",
                                                              "robustness_noise.png"]
    low, high = difference_interval(dict(success_rate=0.9, ci95=[0.88, 0.92]), dict(success_rate=0.6, ci95=[0.57, 0.63]))
    assert low < 0.3 < high and high - low == pytest.approx(2 * np.hypot(0.02, 0.03))


def test_the_report_links_robustness_md_when_it_is_there():
    from packhunt.frontends.report import markdown

    source = open(markdown.__file__).read()
    assert '(out / "ROBUSTNESS.md").exists()' in source and "[ROBUSTNESS.md](ROBUSTNESS.md)" in source


def test_the_command_refuses_bad_flags_without_a_traceback():
    run = subprocess.run([sys.executable, "-m", "packhunt", "robustness", "--episodes", "0"], capture_output=True,
                         text=True)
    assert run.returncode == 2 and "--episodes" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.slow
def test_make_robustness_end_to_end(tmp_path):
    """Every policy, both scenarios, both a_max, every row: 2 episodes a cell (minutes: 8 compilations)."""
    cfg = RobustnessConfig(out=str(tmp_path), episodes=2)
    path = build_robustness(cfg, echo=lambda *_: None)
    # 4 policies at every row (11); the robust runs where they are shipped, at every row, and then the same space's
    # runs from scratch at their other seeds in the paper's world (1 row); both scenarios, both a_max
    robust = sum(seed_count(f) for f in cfg.runs("robust").values())
    later = sum(seed_count(f) - 1 for space, f in cfg.runs("scratch").items() if seed_count(cfg.runs("robust")[space]))
    data = json.loads((tmp_path / "robustness.json").read_text())
    assert path.exists() and len(data["cells"]) == ((4 + robust) * 11 + later) * 2 * 2
    assert len(data["robust_targets"]) == 4 * sum(1 for f in cfg.runs("robust").values() if seed_count(f))


def _seed_cell(policy, scenario, accel, rate, row=None):
    return dict(policy=policy, scenario=scenario, enemy_max_accel=accel, success_rate=rate, episodes=1000,
                ci95=[rate - 0.01, min(1.0, rate + 0.01)], **{n: float((row or {}).get(n, 0.0)) for n in SENSING_FIELDS})


def test_the_robust_policies_iqm_against_their_targets(tmp_path):
    cfg = RobustnessConfig(out=str(tmp_path), enemy_max_accels=(0.45,))
    cells = []
    for scenario, combined in (("group", (0.92, 0.93, 0.90)), ("swarm", (0.85, 0.86, 0.84))):
        for i, (paper, comb) in enumerate(zip((0.95, 0.96, 0.97), combined)):
            cells += [_seed_cell(f"bio robust, seed {i}", scenario, 0.45, paper),
                      _seed_cell(f"bio robust, seed {i}", scenario, 0.45, comb, COMBINED)]
        for i, paper in enumerate((0.97, 0.98, 0.96, 0.99, 0.97)):  # seed 0 every row, the others the paper's world
            cells.append(_seed_cell(f"bio from scratch, seed {i}", scenario, 0.45, paper))
        cells.append(_seed_cell("bio from scratch, seed 0", scenario, 0.45, 0.5, COMBINED))
    group, swarm = robust_targets(cells, cfg)  # no original-robust cells: that space is left out
    # The IQM of 3 seeds trims int(0.25 * 3) = 0 a side: the mean. Paper's world (0.95 + 0.96 + 0.97) / 3 = 0.96;
    # combined, the group (0.92 + 0.93 + 0.90) / 3 = 0.91667, a loss of 4.33 points (met, <= 5); the swarm
    # (0.85 + 0.86 + 0.84) / 3 = 0.85, a loss of 11 points (missed). From scratch, 5 seeds trim 1 a side: the mean
    # of 0.97, 0.97, 0.98 = 0.97333, so the robust IQM is 1.33 points below it (met, <= 3).
    assert (group["space"], group["scenario"], group["paper_world"]["seeds"]) == ("bio", "group", 3)
    assert group["paper_world"]["iqm"] == pytest.approx(0.96) and group["loss"] == pytest.approx(0.13 / 3)
    assert group["loss_met"] and not swarm["loss_met"] and swarm["loss"] == pytest.approx(0.11)
    assert group["scratch_paper_world"]["seeds"] == 5 and group["scratch_paper_world"]["iqm"] == pytest.approx(2.92 / 3)
    assert group["below_scratch"] == pytest.approx(0.04 / 3) and group["below_scratch_met"]
    # the factor tables and the combined losses hold the policies that played every row
    assert row_policies(cells) == ["bio robust, seed 0", "bio robust, seed 1", "bio robust, seed 2",
                                   "bio from scratch, seed 0"]
    path = write_robustness(tmp_path, cfg, [], [], [group, swarm], {}, "packhunt robustness")
    text = path.read_text()
    assert "| bio | group | 0.45 | 96.0% [" in text and "+4.3 (met)" in text and "+11.0 (missed)" in text
