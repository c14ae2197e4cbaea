"""The episode viewer's Python side (packhunt.viz.html): the data it embeds, the page's size and self-containment,
the CLI's --html flags. No browser here: tests/browser/test_viewer_browser.py (`make test-viewer`) drives the page."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import jax
import numpy as np
import pytest

import packhunt
from packhunt.app import evaluation
from packhunt.sim import swarm
from packhunt.core.env import hold
from packhunt.core.evaluate import Trajectory, replay_episode, run_episodes, simulate
from packhunt.core.scripted import get_policy
from packhunt.sim.reward import TERMS, total_reward
from packhunt.sim.outcome import Outcome
from packhunt.viz.html import (
    BACKUP,
    decode_positions,
    decode_term,
    episode_data,
    episode_html,
    read_episode_data,
    write_episode_html,
)
from conftest import run

ROOT = Path(__file__).resolve().parents[1]
MAX_BYTES = 2 * 1024 * 1024  # issue 23: a 12-UAV episode of 2,500 steps in at most 2 MB
HALF_CM = 0.005 + 1e-4  # positions are stored in integers of 0.01 m


@pytest.fixture(scope="module")
def swarm_episode():
    """A swarm of 12 under the heuristic at a_max 0.75 until its end (exposed after 340 steps, two handovers)."""
    env, params = packhunt.make("swarm", enemy_max_accel=0.75)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    traj = simulate(env, params, get_policy("heuristic", env), jax.random.PRNGKey(1), state)
    return env, params, state, traj


def test_the_embedded_data_decodes_to_the_trajectory(swarm_episode, tmp_path):
    env, params, state, traj = swarm_episode
    path = tmp_path / "episode.html"
    size = write_episode_html(traj, env, params, path, base=state.base, title="a swarm")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.html"]  # the atomic write leaves nothing else
    page = path.read_text()
    assert size == len(page.encode())
    data = read_episode_data(page)
    uav, enemy = decode_positions(data)
    assert uav.shape == traj.uav_pos.shape and enemy.shape == traj.enemy_pos.shape
    np.testing.assert_allclose(uav, traj.uav_pos, atol=HALF_CM, rtol=0)
    np.testing.assert_allclose(enemy, traj.enemy_pos, atol=HALF_CM, rtol=0)
    assert data["steps"] == traj.steps and data["outcome"] == "exposed" and data["ended"]
    assert data["base"] == pytest.approx(np.asarray(state.base).tolist())
    # the attack group at each step is the one the episode recorded; its changes are the handovers
    assert data["attack_group"][:-1] == np.asarray(traj.attack_group).tolist()
    changes = [t for t in range(1, traj.steps + 1) if data["attack_group"][t] != data["attack_group"][t - 1]]
    assert [h["step"] for h in data["handovers"]] == changes and len(changes) == 2
    assert [(h["from"], h["to"]) for h in data["handovers"]] == [(2, 1), (1, 0)]


@pytest.mark.slow
def test_actions_roles_and_the_count_in_range(swarm_episode):
    env, params, state, traj = swarm_episode
    data = episode_data(traj, env, params, base=state.base)
    actions = np.asarray(data["actions"]).T  # [T, k]
    group = np.arange(env.n_uavs) // 4
    acting = group[None, :] == np.asarray(traj.attack_group)[:, None]
    assert np.array_equal(actions[acting], np.asarray(traj.actions)[acting])  # the attack group's actions as taken
    assert np.all(actions[~acting] == BACKUP)  # backups fly the PD controller
    assert data["action_names"] == list(env.action_names)
    uav, enemy = np.asarray(traj.uav_pos), np.asarray(traj.enemy_pos)
    near = np.linalg.norm(uav - enemy[:, None], axis=-1) <= float(params.attack_range)
    assert data["in_range_count"] == near.sum(axis=1).tolist()
    assert data["in_range"] == [np.flatnonzero(row).tolist() for row in near]
    assert data["uavs_to_intercept"] == 4 and data["attack_range"] == pytest.approx(float(params.attack_range))


def test_the_reward_terms_are_eq_48s(swarm_episode):
    env, params, state, traj = swarm_episode
    data = episode_data(traj, env, params, base=state.base)
    terms = {name: decode_term(data, name) for name in TERMS}
    assert all(v.shape == (traj.steps + 1, env.n_uavs) for v in terms.values())
    # the terms of state t+1 weigh up to the reward of step t (each term to 0.0005, at most 19 of them in total)
    np.testing.assert_allclose(np.asarray(total_reward(terms, params))[1:], traj.reward, atol=0.0096, rtol=0)
    # a term shared by a group or by everyone is stored once
    stored = {t["name"]: len(t["columns"]) for t in data["reward_terms"]}
    assert stored["suc"] == stored["base"] == stored["time"] == 1 and stored["encircle"] <= 3 and stored["dis"] == 12
    assert terms["suc"][-1] == pytest.approx(-np.ones(12)) and not terms["suc"][:-1].any()  # exposed at the end


@pytest.mark.slow
def test_an_env_deciding_every_k_steps_keeps_its_clock():
    # one recorded step of a held env is a decision of 5 steps of dt: the page's times and eq. (48)'s time term follow
    core, params = packhunt.make("group", enemy_max_accel=0.6)
    env = hold(core, 5)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    traj = simulate(env, params, get_policy("heuristic", env), jax.random.PRNGKey(1), state, n_steps=12)
    data = episode_data(traj, env, params, base=state.base)
    assert data["env_step"] == list(range(0, 65, 5)) and data["steps"] == 12 and data["dt"] == pytest.approx(0.2)
    np.testing.assert_allclose(decode_term(data, "time")[:, 0], np.arange(0, 65, 5) * 0.2 / 500.0, atol=5e-4, rtol=0)


def _long_trajectory(env, params, steps: int = 2500) -> Trajectory:
    """A random walk of 12 UAVs and the enemy over ``steps`` steps, in the field (a timeout), for the size."""
    rng = np.random.default_rng(0)
    n = env.n_uavs
    bound = np.array([float(params.field_length), float(params.field_width)])
    uav = np.clip(rng.uniform(0, 1, (1, n, 2)) * bound + np.cumsum(rng.normal(0, 0.3, (steps + 1, n, 2)), 0), 0, bound)
    enemy = np.clip(np.array([150.0, 50.0]) + np.cumsum(rng.normal(0, 0.3, (steps + 1, 2)), 0), 0, bound)
    vel = np.diff(uav, axis=0, prepend=uav[:1]) / 0.2
    attack = np.asarray(swarm.attack_group(enemy[:-1, 0], float(params.field_length), env.n_groups))
    return Trajectory(uav_pos=uav.astype(np.float32), uav_vel=vel.astype(np.float32),
                      enemy_pos=enemy.astype(np.float32), enemy_vel=np.zeros((steps + 1, 2), np.float32),
                      actions=rng.integers(0, env.n_actions, (steps, n)).astype(np.int32),
                      reward=np.zeros((steps, n), np.float32), attack_group=attack, outcome=int(Outcome.TIMEOUT),
                      steps=steps)


@pytest.mark.slow
def test_a_12_uav_episode_of_2500_steps_is_at_most_2_mb(tmp_path):
    env, params = packhunt.make("swarm")
    traj = _long_trajectory(env, params)
    size = write_episode_html(traj, env, params, tmp_path / "long.html", title="2,500 steps")
    print(f"12 UAVs x 2,500 steps: {size} bytes ({size / 2**20:.2f} MiB)")
    assert size <= MAX_BYTES
    uav, _ = decode_positions(read_episode_data((tmp_path / "long.html").read_text()))
    np.testing.assert_allclose(uav, traj.uav_pos, atol=HALF_CM, rtol=0)


def test_the_page_is_self_contained(swarm_episode):
    env, params, state, traj = swarm_episode
    page = episode_html(episode_data(traj, env, params, base=state.base, title="x </script><b>y</b> & z"))
    assert "http://" not in page and "https://" not in page and "//cdn" not in page
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", page, re.I)
    assert not re.search(r"<(script|link|img|iframe)\b[^>]*\b(src|href)\s*=", page, re.I)  # nothing loaded at all
    assert "@@" not in page  # every placeholder filled
    assert "<title>x &lt;/script&gt;&lt;b&gt;y&lt;/b&gt; &amp; z</title>" in page
    assert read_episode_data(page)["title"] == "x </script><b>y</b> & z"  # the data's script is not closed early
    assert page.count("</script>") == 2  # the data's and the viewer's


def test_the_viewer_files_ship_as_package_data():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    shipped = config["tool"]["setuptools"]["package-data"]["packhunt.viz"]
    assert {"viewer.html", "viewer.js"} <= set(shipped)
    assert all((ROOT / "src" / "packhunt" / "viz" / name).exists() for name in shipped)


def test_replay_episode_is_the_evaluations_episode():
    # the random policy draws from its key at every step: the same outcome and steps need the evaluation's keys
    env, params = packhunt.make("group", enemy_max_accel=0.6)
    policy = get_policy("random", env)
    key = jax.random.PRNGKey(3)
    results = jax.jit(lambda k: run_episodes(env, params, policy, k, 4, lanes=2))(key)
    for i in (0, 3):
        traj, state = replay_episode(env, params, policy, key, i)
        assert (traj.outcome, traj.steps) == (int(results.outcome[i]), int(results.steps[i]))
        assert np.array_equal(traj.uav_pos[0], np.asarray(state.uav_pos))


@pytest.mark.slow
def test_simulate_html_writes_the_episode(capsys, tmp_path):
    page, npz = tmp_path / "ep.html", tmp_path / "ep.npz"
    rc, out, err = run(capsys, "simulate", "--scenario", "swarm", "--steps", "30", "--html", str(page),
                       "--trajectory", str(npz))
    assert rc == 0, err
    data = read_episode_data(page.read_text())
    uav, enemy = decode_positions(data)
    saved = np.load(npz)
    np.testing.assert_allclose(uav, saved["uav_pos"], atol=HALF_CM, rtol=0)
    np.testing.assert_allclose(enemy, saved["enemy_pos"], atol=HALF_CM, rtol=0)
    assert data["steps"] == 30 and not data["ended"] and "policy heuristic" in data["title"]


def _no_evaluation(*args, **kwargs):
    raise AssertionError("the flags are checked before anything is evaluated")


@pytest.mark.parametrize("argv,needle", [
    (["--enemy-accel", "0.45,0.6"], "--enemy-accel gives 2"),
    (["--groups", "1,3"], "--groups gives 2"),
    (["--html-episode", "5"], "--html-episode 5 is out of range; allowed: 0 to 4"),
    (["--html-episode", "-1"], "--html-episode -1 is out of range"),
])
def test_eval_html_flags_exit_2_naming_the_flag(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.setattr(evaluation, "evaluate_grid", _no_evaluation)
    rc, out, err = run(capsys, "eval", "--policy", "heuristic", "--episodes", "5", "--html", str(tmp_path / "e.html"),
                       *argv)
    assert rc == 2 and needle in err and "Traceback" not in out + err
    assert "--html" in err and not (tmp_path / "e.html").exists()


def test_eval_html_needs_one_mode_and_html_episode_needs_html(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(evaluation, "evaluate_grid", _no_evaluation)
    rc, _, err = run(capsys, "eval", "--policy", "heuristic", "--html-episode", "1")
    assert rc == 2 and "--html-episode needs --html" in err
    # checked before the checkpoint is read: this one does not exist
    rc, _, err = run(capsys, "eval", "--checkpoint", str(tmp_path / "none"), "--html", str(tmp_path / "e.html"))
    assert rc == 2 and "--mode both gives 2" in err and "Traceback" not in err


@pytest.mark.slow
def test_eval_html_plays_the_cells_episode(capsys, tmp_path):
    rc, out, err = run(capsys, "eval", "--policy", "random", "--episodes", "3", "--enemy-accel", "0.6", "--seed", "3",
                       "--html", str(tmp_path / "e.html"), "--html-episode", "2", "--json")
    assert rc == 0, err
    data = read_episode_data((tmp_path / "e.html").read_text())
    env, params = packhunt.make("group", enemy_max_accel=0.6)
    results = run_episodes(env, params, get_policy("random", env), jax.random.PRNGKey(3), 3)
    assert data["steps"] == int(results.steps[2]) and "episode 2 of seed 3" in data["title"]
    assert f"wrote {tmp_path / 'e.html'}" in err


@pytest.mark.slow
def test_the_ghost_of_the_sensed_enemy_is_in_the_page_only_when_sensing_is_on(tmp_path):
    """With any of the four sensing fields on, the page holds where each UAV senses the enemy (ghost.pos, one track
    a UAV, the same length as the enemy's) and the script draws it; with them off, nothing new."""
    from packhunt.app.episode import run_scripted, write_files
    from packhunt.core.sensed_view import SensedView

    on = run_scripted("group", policy="heuristic", seed=2, steps=60, sensing_delay=0.6, position_noise=2.0)
    off = run_scripted("group", policy="heuristic", seed=2, steps=60)
    assert off.ghost is None and on.ghost.shape == (on.traj.steps + 1, 4, 2)
    # the replay through SensedView is the same episode: its bodies are the trajectory's
    replay = simulate(SensedView(on.env), on.params, get_policy("heuristic", on.env),
                      jax.random.split(jax.random.PRNGKey(2))[1], on.start, 60)
    np.testing.assert_array_equal(replay.uav_pos, on.traj.uav_pos)
    gap = np.linalg.norm(on.ghost - on.traj.enemy_pos[:, None], axis=-1)
    assert gap[0].max() > 0 and gap.mean() > 0.5  # noisy and 3 steps late: not where the enemy is
    pages = {}
    for name, episode in (("on", on), ("off", off)):
        write_files(episode, html=tmp_path / f"{name}.html")
        pages[name] = (tmp_path / f"{name}.html").read_text()
    data_on, data_off = read_episode_data(pages["on"]), read_episode_data(pages["off"])
    assert "ghost" not in data_off and "ghost" in data_on and len(data_on["ghost"]["pos"]) == 4
    ghost = np.asarray(data_on["ghost"]["pos"], np.float64).reshape(4, -1, 2) / data_on["scale"]["pos"]
    np.testing.assert_allclose(np.moveaxis(ghost, 0, 1), on.ghost, atol=HALF_CM, rtol=0)
    assert "drawGhosts" in pages["on"]  # the script (inline in every page) draws the ghosts where the data has them
    with pytest.raises(packhunt.params.ConfigError, match="the sensed enemy"):
        episode_data(on.traj, on.env, on.params, ghost=on.ghost[:-1])
