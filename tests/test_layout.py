import json

import jax
import numpy as np
import pytest

from packhunt import ConfigError, make
from packhunt.sim.layout import load_layout, nominal_uav_positions, random_layout


def test_group_layout_nominal():
    # x = 20, y = 35, 45, 55, 65 (UAV 1 lowest)
    _, params = make("group")
    np.testing.assert_allclose(nominal_uav_positions(params, 1), [[20, 35], [20, 45], [20, 55], [20, 65]])


def test_swarm_layout_nominal():
    # 175 m field, zones of 58.333 m: lines at 20, 78.333, 136.667
    _, params = make("swarm", groups=3)
    assert float(params.field_length) == pytest.approx(175.0)
    x = np.asarray(nominal_uav_positions(params, 3))[:, 0]
    np.testing.assert_allclose(x[::4], [20.0, 78.333333, 136.666667], rtol=1e-6)
    # other G: the same rule, 58.3 m a zone
    _, params6 = make("swarm", groups=6)
    assert float(params6.field_length) == pytest.approx(350.0)


@pytest.mark.parametrize("scenario,groups,enemy_x", [("group", 1, 90.0), ("swarm", 3, 165.0)])
def test_random_layout_within_noise(scenario, groups, enemy_x):
    _, params = make(scenario, groups=groups)
    keys = jax.random.split(jax.random.PRNGKey(3), 256)
    states = jax.vmap(random_layout, in_axes=(0, None, None))(keys, params, groups)
    nominal = np.asarray(nominal_uav_positions(params, groups))
    dev = np.asarray(states.uav_pos) - nominal
    assert np.abs(dev).max() <= 2.0 and np.abs(dev).max() > 1.8  # uniform +-2 m, and it is used
    ex, ey = np.asarray(states.enemy_pos).T
    assert np.all(np.abs(ex - enemy_x) <= 5.0) and np.all(np.abs(ey - 50.0) <= 20.0)
    assert np.abs(ey - 50).max() > 18
    np.testing.assert_array_equal(states.uav_vel, 0.0)
    np.testing.assert_array_equal(states.enemy_vel, 0.0)
    np.testing.assert_allclose(states.base[0], [10.0, 50.0])


def test_layout_is_seeded():
    _, params = make("group")
    a = random_layout(jax.random.PRNGKey(7), params, 1)
    b = random_layout(jax.random.PRNGKey(7), params, 1)
    c = random_layout(jax.random.PRNGKey(8), params, 1)
    np.testing.assert_array_equal(a.uav_pos, b.uav_pos)
    assert not np.array_equal(a.uav_pos, c.uav_pos)


def write(tmp_path, obj, text=None):
    path = tmp_path / "init.json"
    path.write_text(text if text is not None else json.dumps(obj))
    return path


GOOD = {"base": [10, 50], "uav_pos": [[20, 35], [20, 45], [20, 55], [20, 65]], "enemy_pos": [90, 50]}


def test_load_layout(tmp_path):
    _, params = make("group")
    out = load_layout(write(tmp_path, GOOD), 4, params)
    np.testing.assert_allclose(out["uav_pos"][1], [20, 45])
    np.testing.assert_array_equal(out["uav_vel"], 0.0)


@pytest.mark.parametrize(
    "obj,text,needle",
    [
        (None, "{not json", "malformed JSON"),
        ({**GOOD, "uav_pos": GOOD["uav_pos"][:3]}, None, "uav_pos has shape [3, 2], expected [4, 2]"),
        ({**GOOD, "enemy_pos": [190, 50]}, None, "enemy_pos = [190.0, 50.0] is outside the field"),
        ({**GOOD, "uav_pos": [[20, 35], [20, 45], [20, -1], [20, 65]]}, None, "uav_pos[2]"),
        ({k: v for k, v in GOOD.items() if k != "base"}, None, "missing key 'base'"),
        ({**GOOD, "speed": 1}, None, "unknown keys"),
        ({**GOOD, "uav_vel": [[3, 0]] * 4}, None, "uav_vel exceeds v_max"),
        ({**GOOD, "base": ["a", 1]}, None, "base is not an array of numbers"),
    ],
)
def test_load_layout_errors(tmp_path, obj, text, needle):
    _, params = make("group")
    with pytest.raises(ConfigError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        load_layout(write(tmp_path, obj, text), 4, params)


@pytest.mark.slow
def test_pursuit_layout_covers_the_swarm_states():
    # pursuit_prob 1 in the 175 m swarm field: the enemy between base_x + 20 = 30 m and L - 5 = 170 m, moving at
    # most v_max^enemy = 0.45 / 0.3 = 1.5 m/s; the group within 60 m + 15 m (half its line) + 2 m noise of the enemy,
    # moving at most v_max = 1 m/s; everything inside the field.
    env, params = make("group", field_length=175.0, pursuit_prob=1.0)
    _, s = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.PRNGKey(0), 512), params)
    ex = np.asarray(s.enemy_pos)[:, 0]
    assert ex.min() >= 30.0 and ex.max() <= 170.0 and ex.max() > 150.0
    assert np.linalg.norm(np.asarray(s.enemy_pos) - [10.0, 50.0], axis=1).max() > 140.0  # the base 140+ m away
    assert np.linalg.norm(np.asarray(s.enemy_vel), axis=1).max() <= 1.5 + 1e-5
    assert np.linalg.norm(np.asarray(s.uav_vel), axis=2).max() <= 1.0 + 1e-5
    assert np.linalg.norm(np.asarray(s.uav_vel), axis=2).mean() > 0.3  # already moving
    pos = np.asarray(s.uav_pos)
    assert pos.min() >= 0.0 and pos[..., 0].max() <= 175.0 and pos[..., 1].max() <= 100.0
    dist = np.linalg.norm(pos.mean(axis=1) - np.asarray(s.enemy_pos), axis=1)
    assert dist.max() <= 60.0 + 17.0 and dist.min() < 15.0  # some start within 15 m of the enemy


@pytest.mark.slow
def test_pursuit_prob_zero_keeps_the_papers_episodes():
    # The paper's layout draws from the reset key itself: pursuit_prob 0 gives random_layout's episode exactly,
    # and pursuit_prob 0.5 mixes both.
    env, params = make("group")
    key = jax.random.PRNGKey(11)
    _, state = env.reset(key, params)
    np.testing.assert_array_equal(state.uav_pos, random_layout(key, params, 1).uav_pos)
    _, mixed = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, 200), params.replace(pursuit_prob=0.5))
    moving = np.linalg.norm(np.asarray(mixed.enemy_vel), axis=1) > 0
    assert 60 < moving.sum() < 140


def test_pursuit_layout_is_for_one_group():
    with pytest.raises(ConfigError, match="pursuit_prob"):
        make("swarm", groups=3, pursuit_prob=0.5)
    with pytest.raises(ConfigError, match="pursuit_prob"):
        make("group", pursuit_prob=1.5)
