import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt import ConfigError, EnvConfig, EnvParams, make
from packhunt.params import apply_overrides, batch_axes, validate_params


def test_table1_defaults():
    p = EnvParams()
    assert (p.drag, p.max_accel, p.enemy_max_accel, p.attack_range, p.detect_range) == (0.3, 0.3, 0.45, 5.0, 5.0)
    assert p.max_speed == pytest.approx(1.0) and p.enemy_max_speed == pytest.approx(1.5)
    assert (p.weight_suc, p.weight_dis, p.weight_encircle, p.weight_base, p.weight_time) == (10, 2, 3, 3, 1)
    assert (p.pd_kp, p.pd_kd, p.lambda_p) == (2.5, 2.2, 0.4)
    cfg = EnvConfig()
    assert cfg.dt == 0.2 and cfg.t_max == 500.0 and cfg.max_steps == 2500


def test_max_steps_rounds_up():
    # t_max = 1 s at dt = 0.3: 3 steps reach 0.9 s < 1, the 4th reaches 1.2 s >= t_max
    assert EnvConfig(t_max=1.0, dt=0.3).max_steps == 4
    assert EnvConfig(t_max=1.0, dt=0.25).max_steps == 4


@pytest.mark.parametrize(
    "field,value,needle",
    [
        ("enemy_max_accel", 0.0, "enemy_max_accel = 0.0 is out of range; allowed: > 0"),
        ("max_accel", -0.3, "max_accel = -0.3 is out of range; allowed: > 0"),
        ("drag", 0.0, "drag = 0.0"),
        ("attack_range", -1.0, "attack_range"),
        ("detect_range", 0.0, "detect_range"),
        ("lambda_p", -0.1, "lambda_p = -0.1 is out of range; allowed: >= 0"),
        ("weight_suc", float("nan"), "weight_suc = nan is not a finite number"),
        ("base_x", 200.0, "base_x = 200.0 is out of range; allowed: >= 0 and <= 100"),
        ("uav_noise", 40.0, "starting line outside the field"),
    ],
)
def test_bad_params_name_field_value_and_range(field, value, needle):
    with pytest.raises(ConfigError) as err:
        make("group", **{field: value})
    assert needle in str(err.value)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"dt": 0.0}, "dt = 0.0 is out of range; allowed: > 0"),
        ({"t_max": -5.0}, "t_max = -5.0"),
        ({"dt": 2.0, "t_max": 1.0}, "dt = 2 is out of range; allowed: <= t_max"),
        ({"groups": 0, "scenario": "swarm"}, "groups = 0"),
        ({"scenario": "arena"}, "scenario = 'arena'"),
        ({"action_space": "wide"}, "action_space = 'wide'"),
        ({"groups": 2}, "groups = 2 is out of range for the group scenario"),
    ],
)
def test_bad_config(kwargs, needle):
    with pytest.raises(ConfigError) as err:
        make(**kwargs)
    assert needle in str(err.value)


def test_overrides_split_static_and_traced():
    p, cfg = apply_overrides(EnvParams(), EnvConfig(), {"lambda_p": "0.25", "dt": "0.1"})
    assert p.lambda_p == 0.25 and cfg.dt == 0.1 and cfg.max_steps == 5000
    with pytest.raises(ConfigError, match="parameter 'speed' is not known"):
        apply_overrides(EnvParams(), EnvConfig(), {"speed": 1})
    with pytest.raises(ConfigError, match="lambda_p = 'x' is not a number"):
        apply_overrides(EnvParams(), EnvConfig(), {"lambda_p": "x"})


def test_params_are_a_traced_pytree_and_validate_arrays():
    p = EnvParams().replace(enemy_max_accel=jnp.array([0.45, 0.6, 0.9]))
    validate_params(p)
    assert len(jax.tree_util.tree_leaves(EnvParams())) == len(EnvParams.__dataclass_fields__)
    with pytest.raises(ConfigError, match=r"enemy_max_accel = \[0.45, -0.6\]"):
        validate_params(EnvParams().replace(enemy_max_accel=np.array([0.45, -0.6])))
    speeds = jax.vmap(lambda q: q.enemy_max_speed, in_axes=(batch_axes(p, 'enemy_max_accel'),))(p)
    np.testing.assert_allclose(speeds, [1.5, 2.0, 3.0], rtol=1e-6)
