"""Pictures of an episode: the trajectory and state-curve PNGs and the animated GIF are drawn, not blank."""

import jax
import numpy as np
import pytest
from PIL import Image

import packhunt
from packhunt.evaluate import Trajectory, simulate
from packhunt.policies import get_policy
from packhunt.viz.animate import animate_trajectory, frame_indices
from packhunt.viz.plots import plot_state_curves, plot_trajectory

N_STEPS = 60
# matplotlib's tab10 colours of groups 1-3 and the enemy's red.
GROUP_RGB = [(31, 119, 180), (44, 160, 44), (255, 127, 14)]
ENEMY_RGB = (214, 39, 40)


def _episode(scenario):
    env, params = packhunt.make(scenario)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    policy = get_policy("heuristic", env)
    traj = simulate(env, params, policy, jax.random.PRNGKey(1), state, n_steps=N_STEPS)
    return env, params, traj


@pytest.fixture(scope="module")
def swarm():
    return _episode("swarm")


@pytest.fixture(scope="module")
def group():
    return _episode("group")


def _rgb(path):
    with Image.open(path) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def _count_near(img, rgb, tol=12):
    return int(np.sum(np.all(np.abs(img.astype(int) - np.array(rgb)) <= tol, axis=-1)))


def _assert_drawn(img, min_w=300, min_h=200):
    h, w, _ = img.shape
    assert w >= min_w and h >= min_h and w <= 4000 and h <= 4000
    assert img.std() > 15.0
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 2


def _only(tmp_path, name):
    """The target exists and no temporary file of the atomic write is left beside it."""
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    return tmp_path / name


@pytest.mark.parametrize("scenario", ["swarm", "group"])
def test_plot_trajectory_draws_every_body(scenario, swarm, group, tmp_path):
    env, params, traj = swarm if scenario == "swarm" else group
    assert traj.steps == N_STEPS
    plot_trajectory(traj, params, env.n_groups, tmp_path / "traj.png")
    img = _rgb(_only(tmp_path, "traj.png"))
    _assert_drawn(img, min_w=500, min_h=350)
    for g in range(env.n_groups):
        assert _count_near(img, GROUP_RGB[g]) > 50, f"group {g + 1} not drawn"
    assert _count_near(img, ENEMY_RGB) > 30, "enemy not drawn"
    if scenario == "swarm":  # the field is 175 m x 100 m: wider than tall
        assert img.shape[1] > 1.3 * img.shape[0]


def test_plot_trajectory_custom_title_and_dt(swarm, tmp_path):
    env, params, traj = swarm
    plot_trajectory(traj, params, env.n_groups, tmp_path / "a.png", title="my title", dt=0.1)
    _assert_drawn(_rgb(_only(tmp_path, "a.png")))


@pytest.mark.slow
def test_plot_state_curves(swarm, group, tmp_path):
    env, params, traj = swarm
    plot_state_curves(traj, env.n_groups, tmp_path / "curves.png")
    img = _rgb(_only(tmp_path, "curves.png"))
    _assert_drawn(img, min_w=600, min_h=500)
    assert _count_near(img, ENEMY_RGB) > 50  # the enemy's speed curve in every row

    genv, gparams, gtraj = group
    plot_state_curves(gtraj, genv.n_groups, tmp_path / "group.png", dt=0.2, attack_range=5.0)
    one_row = _rgb(tmp_path / "group.png")
    _assert_drawn(one_row, min_w=600, min_h=200)
    assert img.shape[0] > 2 * one_row.shape[0]  # three rows against one


@pytest.mark.parametrize("scenario", ["swarm", "group"])
def test_animate_trajectory(scenario, swarm, group, tmp_path):
    env, params, traj = swarm if scenario == "swarm" else group
    max_frames = 12
    rendered = animate_trajectory(traj, params, env.n_groups, tmp_path / "ep.gif", max_frames=max_frames, fps=10)
    path = _only(tmp_path, "ep.gif")
    assert rendered == max_frames
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert 1 < im.n_frames <= max_frames
        w, h = im.size
        assert w >= 300 and h >= 200
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")).copy())
    first, last = frames[0], frames[-1]
    _assert_drawn(first)
    assert np.mean(np.any(first != last, axis=-1)) > 0.001, "first and last frames are the same"
    assert all(np.any(a != b) for a, b in zip(frames, frames[1:]))
    for g in range(env.n_groups):
        assert _count_near(last, GROUP_RGB[g]) > 10, f"group {g + 1} not drawn"
    assert _count_near(last, ENEMY_RGB) > 10


def test_frame_indices():
    idx = frame_indices(562, 150)
    assert len(idx) <= 150 and idx[0] == 0 and idx[-1] == 561
    assert np.all(np.diff(idx) > 0)
    assert list(frame_indices(5, 150)) == [0, 1, 2, 3, 4]
    assert list(frame_indices(10, 1)) == [9]
    assert list(frame_indices(1, 150)) == [0]


def test_zero_step_trajectory(swarm, tmp_path):
    env, params, traj = swarm
    empty = Trajectory(
        uav_pos=traj.uav_pos[:1], uav_vel=traj.uav_vel[:1], enemy_pos=traj.enemy_pos[:1], enemy_vel=traj.enemy_vel[:1],
        actions=traj.actions[:0], reward=traj.reward[:0], attack_group=traj.attack_group[:0], outcome=0, steps=0,
    )
    plot_trajectory(empty, params, env.n_groups, tmp_path / "t.png")
    plot_state_curves(empty, env.n_groups, tmp_path / "c.png")
    assert animate_trajectory(empty, params, env.n_groups, tmp_path / "e.gif") == 1
    _assert_drawn(_rgb(tmp_path / "t.png"))
    with Image.open(tmp_path / "e.gif") as im:
        assert im.n_frames == 1


def test_base_override_moves_the_base(swarm, tmp_path):
    env, params, traj = swarm
    plot_trajectory(traj, params, env.n_groups, tmp_path / "a.png", title="t")
    plot_trajectory(traj, params, env.n_groups, tmp_path / "b.png", title="t", base=(10.0, 80.0))
    a, b = _rgb(tmp_path / "a.png"), _rgb(tmp_path / "b.png")
    assert a.shape == b.shape and np.any(a != b)
