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
