"""Pictures of an episode: the trajectory and state-curve PNGs and the animated GIF are drawn, not blank; and the
figures a reader uses: legends outside the data, series told apart, titles that name the policy, the seed and the
enemy's a_max, UAV numbers that do not overlap, 0-based numbering, a large GIF with a readable legend (issue 24).

The layout facts are read back from matplotlib's renderer: ``fig.canvas.draw()``, then the window extents of the
legends, the axes and the texts, in display pixels."""

import csv
import itertools

import jax
import numpy as np
import pytest
from PIL import Image

import packhunt
from packhunt.io import cells_text, parse_cells_text
from packhunt.app import episode
from packhunt.frontends import cli
from packhunt.core.evaluate import Trajectory, simulate
from packhunt.core.scripted import get_policy
from packhunt.viz import animate, training
from packhunt.viz.animate import LEGEND_PT, animate_trajectory, animation_scene, frame_indices
from packhunt.viz.plots import UAV_NUMBER_GID, plot_state_curves, plot_trajectory
from packhunt.viz.success import PAPER_STYLE, Curve, plot_scale, plot_success_vs_ratio, series_style

N_STEPS = 60
# matplotlib's tab10 colours of groups 0-2 and the enemy's red.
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
        assert _count_near(img, GROUP_RGB[g]) > 50, f"group {g} not drawn"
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
        assert _count_near(last, GROUP_RGB[g]) > 10, f"group {g} not drawn"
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


# -- figures a reader can use (issue 24 item 8) ----------------------------------------------------------------------
def _extents(fig):
    """Draw ``fig`` and return its renderer."""
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _assert_legends_outside_axes(fig, legends, n_expected=None):
    """Each legend's box meets no axis's box (the data area) and lies inside the figure (not cut off)."""
    renderer = _extents(fig)
    assert legends and (n_expected is None or len(legends) == n_expected)
    figure_box = fig.bbox
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), f"legend {box} over axes {ax.get_title()!r}"
        assert box.x0 >= figure_box.x0 - 1 and box.x1 <= figure_box.x1 + 1, "legend cut off at the sides"
        assert box.y0 >= figure_box.y0 - 1 and box.y1 <= figure_box.y1 + 1, "legend cut off"


def _look(line):
    return (line.get_color(), line.get_marker(), str(line.get_linestyle()))


def test_series_styles_differ():
    """Any two of the first ten series differ in colour and marker, any two of the first twenty in at least two of
    colour, marker and line style, and none looks like the paper's series."""
    looks = [series_style(i) for i in range(20)]
    for i, j in itertools.combinations(range(20), 2):
        differ = [looks[i][k] != looks[j][k] for k in ("color", "marker", "linestyle")]
        assert sum(differ) >= 2, (i, j)
        if j < 10:
            assert differ[0] and differ[1], (i, j)
    assert all(look["color"] != PAPER_STYLE["color"] and look["linestyle"] != PAPER_STYLE["linestyle"] for look in looks)


def _made_up_curves(n, accels):
    rng = np.random.default_rng(0)
    out = {}
    for i in range(n):
        rate = np.clip(1.0 - (accels / accels.max()) ** (2 + i) * rng.uniform(0.2, 1.0), 0, 1)
        label = f"ours: from scratch, a long label of a learned policy, seed index {i} [sampled]" if i < n - 2 \
            else f"scripted policy {i}"
        out[label] = Curve(accels, rate, np.clip(rate - 0.03, 0, 1), np.clip(rate + 0.03, 0, 1))
    return out


def test_figure18_legend_outside_and_series_apart(tmp_path):
    """Figure 18 with the paper and eight series: one legend, outside the axes and whole, naming every series; each
    line has its own colour, marker and line style, the paper's black and dashed."""
    accels = np.linspace(0.45, 0.9, 10)
    curves = _made_up_curves(8, accels)
    fig = plot_success_vs_ratio(curves, accels, np.linspace(0.97, 0.02, 10), tmp_path / "fig18.png", "Figure 18")
    assert (tmp_path / "fig18.png").exists()
    _assert_legends_outside_axes(fig, fig.legends, n_expected=1)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["paper", *curves]
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    looks = [_look(lines[label]) for label in curves]
    for a, b in itertools.combinations(looks, 2):
        assert a[0] != b[0] and a[1] != b[1], (a, b)
    paper = lines["paper"]
    assert paper.get_color() == "black" and paper.get_linestyle() == "--"
    assert _look(paper) not in looks and all(paper.get_linewidth() > lines[label].get_linewidth() for label in curves)


def test_scale_plot_legend_outside(tmp_path):
    sizes = np.array([4, 8, 12, 16])
    curves = {a: Curve(sizes, 1 - a * sizes / 40, 1 - a * sizes / 40 - 0.05, 1 - a * sizes / 40 + 0.05)
              for a in (0.45, 0.75, 0.9)}
    fig = plot_scale(curves, list(sizes), [50, 40, 35, 30], tmp_path / "scale.png")
    _assert_legends_outside_axes(fig, fig.legends, n_expected=1)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [f"a_max^enemy {a:g} m/s²" for a in curves]


def _write_csv(path, rows):
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _metrics_csv(path, offset):
    rows = []
    for seed in (0, 1):
        for chunk in range(12):
            phase = "clone" if chunk < 3 else "ppo"
            rate = min(1.0, 0.08 * chunk + offset)
            rows.append(dict(seed=seed, phase=phase, chunk=chunk, env_steps=100_000 * (chunk + 1), wall_s=30.0 * chunk,
                             success_rate=rate, mean_return=10 * rate, eval_success=rate))
    return _write_csv(path, rows)


def test_training_figures_legends_outside(tmp_path):
    """The training curves, Figure 17 and Figure 17 per 100 episodes: every legend outside every axis."""
    runs = {f"run {k}": _metrics_csv(tmp_path / f"m{k}.csv", 0.1 * k) for k in range(3)}
    for fig in (training.plot_training_curves(runs, tmp_path / "tc.png"), training.plot_figure17(runs, tmp_path / "f17.png")):
        _assert_legends_outside_axes(fig, fig.legends, n_expected=1)
    outcomes = {k: "".join("S" if (i * 7 + k) % 10 < 6 + k else "E" for i in range(2000)) for k in range(3)}
    episodes = {f"run {k}": _write_csv(tmp_path / f"e{k}.csv", [dict(seed=0, chunk=0, env_steps=1, outcomes=outcomes[k])])
                for k in range(3)}
    fig = training.plot_figure17_episodes(episodes, tmp_path / "f17e.png")
    _assert_legends_outside_axes(fig, fig.legends, n_expected=1)
    bold = [line for line in fig.axes[0].get_lines() if not line.get_label().startswith("_")]
    assert len({_look(line) for line in bold}) == 3


def test_heldout_curves_read_the_paper_cell_and_the_level(tmp_path):
    """Figure 17's held-out curve from eval_cells: the group's cell at 0.45 after each evaluated PPO chunk, against
    the training episodes so far (the clone rows and the chunks without an evaluation left out), with the level."""
    rows = [dict(seed=0, phase="ppo", chunk=c, episodes=100 * (c + 1), curriculum_level=0.15 + 0.05 * c,
                 eval_cells="" if c == 1 else cells_text({("group", 0.45): 0.1 * c, ("swarm", 0.45): 0.5,
                                                          ("group", 0.75): 0.9}))
            for c in range(4)]
    path = _write_csv(tmp_path / "m.csv", [dict(seed=0, phase="clone", chunk=-1, episodes=0, curriculum_level="",
                                                eval_cells=cells_text({("group", 0.45): 1.0}))] + rows)
    (curve,) = training.heldout_curves(path).values()
    # episodes so far: 100, 300, 600, 1000; chunk 1 has no evaluation
    assert curve["episodes"].tolist() == [100, 600, 1000]
    assert curve["success"] == pytest.approx([0.0, 0.2, 0.3])
    assert curve["level"] == pytest.approx([0.15, 0.25, 0.30])
    assert training.heldout_curves(path, "swarm")[0]["success"] == pytest.approx([0.5] * 3)
    assert parse_cells_text(cells_text({("group", 0.45): 0.98437})) == {("group", 0.45): 0.9844}
    other = _write_csv(tmp_path / "m2.csv", [dict(r, seed=1, eval_cells=cells_text({("group", 0.45): 0.5})) for r in rows])
    episodes = {k: _write_csv(tmp_path / f"e{k}.csv", [dict(seed=0, chunk=0, env_steps=1, outcomes="SE" * 300)])
                for k in ("bio", "original")}
    fig = training.plot_figure17_heldout({"bio": path, "original": other}, episodes, tmp_path / "f17h.png")
    _assert_legends_outside_axes(fig, fig.legends, n_expected=1)
    assert fig.axes[2].get_ylabel().startswith("curriculum level")  # the second axis of the left panel


@pytest.fixture(scope="module")
def formation_swarm():
    """``packhunt simulate --scenario swarm --groups 3 --policy formation --seed 0``'s episode, to its end."""
    env, params = packhunt.make("swarm", groups=3)
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(0))
    _, state = env.reset(key_layout, params)
    traj = simulate(env, params, get_policy("formation", env), key_run, state, env.max_steps)
    return env, params, state, traj


def _assert_run_named(title: str, policy: str, seed: int, enemy_max_accel: float):
    assert f"policy {policy}" in title and f"seed {seed}" in title
    assert f"a_max {enemy_max_accel:g} m/s²" in title


def _uav_number_boxes(fig):
    renderer = _extents(fig)
    (ax,) = fig.axes
    texts = [t for t in ax.texts if t.get_gid() == UAV_NUMBER_GID]
    return ax, texts, [t.get_window_extent(renderer) for t in texts]


def test_trajectory_title_legend_and_uav_numbers(formation_swarm, tmp_path):
    """The 3-group formation episode: the title names the policy, the seed and a_max; the legend is outside the axes
    and numbers groups from 0; the UAVs' numbers 0-11 lie inside the axes, their boxes pairwise disjoint and off
    every end marker."""
    env, params, state, traj = formation_swarm
    fig = plot_trajectory(traj, params, env.n_groups, tmp_path / "traj.png", dt=env.config.dt,
                          base=np.asarray(state.base), policy="formation", seed=0)
    (ax,) = fig.axes
    _assert_run_named(ax.get_title(), "formation", 0, float(params.enemy_max_accel))
    _assert_legends_outside_axes(fig, [ax.get_legend()])
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[:3] == ["group 0 (UAVs 0-3)", "group 1 (UAVs 4-7)", "group 2 (UAVs 8-11)"]
    assert "from 0" in ax.get_legend().get_title().get_text()
    assert [t.get_text() for t in ax.texts if t.get_text().startswith("zone")] == ["zone 0", "zone 1", "zone 2"]
    ax, texts, boxes = _uav_number_boxes(fig)
    assert [t.get_text() for t in texts] == [str(i) for i in range(env.n_uavs)]
    for (i, a), (j, b) in itertools.combinations(enumerate(boxes), 2):
        assert not a.overlaps(b), f"UAV {i}'s number {a} meets UAV {j}'s {b}"
    axes_box = ax.get_window_extent()
    ends = ax.transData.transform(np.asarray(traj.uav_pos[-1]))
    for i, box in enumerate(boxes):
        assert axes_box.x0 <= box.x0 and box.x1 <= axes_box.x1 and axes_box.y0 <= box.y0 and box.y1 <= axes_box.y1
        assert not any(box.contains(*end) for end in ends), f"UAV {i}'s number covers an end square"


def test_trajectory_numbers_stay_apart_when_crowded(tmp_path):
    """Twelve UAVs ending within a few metres of each other: the numbers' boxes are still pairwise disjoint."""
    env, params = packhunt.make("swarm", groups=3)
    rng = np.random.default_rng(3)
    ends = np.array([140.0, 45.0]) + rng.normal(0, 1.5, (env.n_uavs, 2))
    uav = np.stack([ends + 5.0, ends]).astype(np.float32)
    traj = Trajectory(uav_pos=uav, uav_vel=np.zeros_like(uav), enemy_pos=np.array([[150, 45], [141, 45]], np.float32),
                      enemy_vel=np.zeros((2, 2), np.float32), actions=np.zeros((1, env.n_uavs), np.int32),
                      reward=np.zeros((1, env.n_uavs), np.float32), attack_group=np.array([2]), outcome=1, steps=1)
    fig = plot_trajectory(traj, params, env.n_groups, tmp_path / "crowd.png")
    _, texts, boxes = _uav_number_boxes(fig)
    assert len(boxes) == env.n_uavs
    assert not any(a.overlaps(b) for a, b in itertools.combinations(boxes, 2))


def test_state_curves_title_and_legends(formation_swarm, tmp_path):
    env, params, _, traj = formation_swarm
    fig = plot_state_curves(traj, env.n_groups, tmp_path / "curves.png", dt=env.config.dt, policy="formation", seed=0,
                            enemy_max_accel=float(params.enemy_max_accel))
    title = fig.get_suptitle()
    _assert_run_named(title, "formation", 0, float(params.enemy_max_accel))
    assert "numbered from 0" in title and "count from 1" in title
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    _assert_legends_outside_axes(fig, legends, n_expected=env.n_groups)
    for g, legend in enumerate(legends):
        uavs = [t.get_text() for t in legend.get_texts() if t.get_text().startswith("UAV")]
        assert uavs == [f"UAV {i}" for i in range(4 * g, 4 * g + 4)]
    assert [ax.get_title() for ax in fig.axes[::2]] == [f"({'ace'[g]}) speed of group {g}" for g in range(3)]


def test_gif_is_large_with_a_readable_legend(formation_swarm, tmp_path, monkeypatch):
    """The GIF is at least 1000 px wide; its legend is in 12-point type or more, outside the field, numbering groups
    from 0; its title names the policy, the seed and a_max (read from the scene as animate_trajectory builds it)."""
    env, params, state, traj = formation_swarm
    scenes = []

    def check_scene(*args, **kwargs):
        scene = animation_scene(*args, **kwargs)
        legend = scene.ax.get_legend()
        _assert_legends_outside_axes(scene.fig, [legend])
        scenes.append(dict(title=scene.fig.get_suptitle(), sizes=[t.get_fontsize() for t in legend.get_texts()],
                           labels=[t.get_text() for t in legend.get_texts()]))
        return scene

    monkeypatch.setattr(animate, "animation_scene", check_scene)
    animate_trajectory(traj, params, env.n_groups, tmp_path / "ep.gif", dt=env.config.dt, max_frames=3,
                       base=np.asarray(state.base), policy="formation", seed=0)
    with Image.open(tmp_path / "ep.gif") as im:
        assert im.size[0] >= 1000 and im.size[1] >= 500
    (scene,) = scenes
    _assert_run_named(scene["title"], "formation", 0, float(params.enemy_max_accel))
    assert LEGEND_PT >= 12 and min(scene["sizes"]) >= 12
    assert scene["labels"][:3] == ["group 0 (UAVs 0-3)", "group 1 (UAVs 4-7)", "group 2 (UAVs 8-11)"]


def test_simulate_titles_name_policy_seed_and_a_max(tmp_path, monkeypatch):
    """``packhunt simulate --plot --curves --animate`` gives each figure the policy, the seed and a_max."""
    seen = {}

    def spy(name, real):
        def wrapped(*args, **kwargs):
            seen[name] = kwargs, real(*args, **kwargs)
            return seen[name][1]
        return wrapped

    for name in ("plot_trajectory", "plot_state_curves", "animate_trajectory"):
        monkeypatch.setattr(episode, name, spy(name, getattr(episode, name)))
    argv = ["simulate", "--scenario", "swarm", "--groups", "3", "--policy", "formation", "--seed", "2", "--steps", "5",
            "--enemy-accel", "0.6", "--plot", str(tmp_path / "t.png"), "--curves", str(tmp_path / "c.png"),
            "--animate", str(tmp_path / "e.gif")]
    assert cli.main(argv) == 0
    assert sorted(seen) == ["animate_trajectory", "plot_state_curves", "plot_trajectory"]
    assert all(kwargs["policy"] == "formation" and kwargs["seed"] == 2 for kwargs, _ in seen.values())
    _assert_run_named(seen["plot_trajectory"][1].axes[0].get_title(), "formation", 2, 0.6)
    _assert_run_named(seen["plot_state_curves"][1].get_suptitle(), "formation", 2, 0.6)
