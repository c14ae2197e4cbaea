import jax.numpy as jnp
import numpy as np

from packhunt.sim.dynamics import clamp_to_field, integrate


def test_one_step_by_hand():
    # a = (0.3, 0.4) has norm 0.5 > a_max = 0.3: clipped to (0.18, 0.24)           eq. (5)
    # v = (0.5, 0) + ((0.18, 0.24) - 0.3 * (0.5, 0)) * 0.2 = (0.506, 0.048)         eq. (4)
    # |v| = 0.5083 < v_max = 1: kept                                                eq. (6)
    # p = (10, 10) + 0.2 * (0.506, 0.048) = (10.1012, 10.0096)
    pos, vel, acc = integrate(jnp.array([10.0, 10.0]), jnp.array([0.5, 0.0]), jnp.array([0.3, 0.4]), 0.3, 0.3, 0.2)
    np.testing.assert_allclose(acc, [0.18, 0.24], rtol=1e-6)
    np.testing.assert_allclose(vel, [0.506, 0.048], rtol=1e-6)
    np.testing.assert_allclose(pos, [10.1012, 10.0096], rtol=1e-6)


def test_speed_clipped_to_max_accel_over_drag():
    # v = 2 - 0.3 * 2 * 0.2 = 1.88 > v_max = 0.3 / 0.3 = 1: clipped to 1; p = 5 + 0.2 * 1
    pos, vel, _ = integrate(jnp.array([5.0, 5.0]), jnp.array([2.0, 0.0]), jnp.zeros(2), 0.3, 0.3, 0.2)
    np.testing.assert_allclose(vel, [1.0, 0.0], rtol=1e-6)
    np.testing.assert_allclose(pos, [5.2, 5.0], rtol=1e-6)


def test_terminal_speed_is_a_fixed_point():
    # at v = v_max along a = a_max: dv = (0.3 - 0.3 * 1) dt = 0
    _, vel, _ = integrate(jnp.zeros(2), jnp.array([0.6, 0.8]), jnp.array([0.18, 0.24]), 0.3, 0.3, 0.2)
    np.testing.assert_allclose(vel, [0.6, 0.8], rtol=1e-6)


def test_enemy_limits_use_its_own_max_accel():
    # enemy a_max 0.45 -> v_max 1.5: from rest with a = (0.45, 0): v = 0.09, still below 1.5
    _, vel, acc = integrate(jnp.zeros(2), jnp.zeros(2), jnp.array([1.0, 0.0]), 0.45, 0.3, 0.2)
    np.testing.assert_allclose(acc, [0.45, 0.0], rtol=1e-6)
    np.testing.assert_allclose(vel, [0.09, 0.0], rtol=1e-6)


def test_clamp_zeroes_only_the_outward_component():
    pos = jnp.array([[-0.5, 50.0], [101.0, 100.5], [0.0, 50.0], [50.0, 50.0]])
    vel = jnp.array([[-0.3, 0.2], [0.4, 0.1], [0.3, -0.1], [-0.3, 0.2]])
    p, v = clamp_to_field(pos, vel, 100.0, 100.0)
    np.testing.assert_allclose(p, [[0, 50], [100, 100], [0, 50], [50, 50]])
    # first: x outward -> 0, y kept; second: both outward -> 0; third: on the wall moving inward, kept
    np.testing.assert_allclose(v, [[0, 0.2], [0, 0], [0.3, -0.1], [-0.3, 0.2]])
