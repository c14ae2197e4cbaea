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
from packhunt.app.robustness import player_cells, scripted_player, sensing_rows
from packhunt.core.evaluate import run_episodes, run_episodes_grid
from packhunt.core.scripted import get_policy
from packhunt.core.sweep_eval import run_episodes_cells
from packhunt.frontends.robustness import build_robustness, factor_series
from packhunt.frontends.robustness.cells import combined_losses, difference_interval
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
    path = write_robustness(tmp_path, cfg, cells, losses, {"cells": 1.0}, "packhunt robustness")
    text = path.read_text()
    assert "loss at the combined setting" in text and "<details>" in text and "100.0% [98.0, 100.0]" in text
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
    path = build_robustness(RobustnessConfig(out=str(tmp_path), episodes=2), echo=lambda *_: None)
    assert path.exists() and len(json.loads((tmp_path / "robustness.json").read_text())["cells"]) == 4 * 2 * 2 * 11
