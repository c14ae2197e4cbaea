import math

import jax.numpy as jnp
import numpy as np

from packhunt.sim.enemy import attraction, enemy_control, repulsion


def test_attraction_has_constant_magnitude():
    # eq. (12): 0.45 * unit((10, 50) - (90, 50)) = (-0.45, 0), whatever the distance
    np.testing.assert_allclose(attraction(jnp.array([10.0, 50.0]), jnp.array([90.0, 50.0]), 0.45), [-0.45, 0.0], rtol=1e-6)
    np.testing.assert_allclose(attraction(jnp.array([10.0, 50.0]), jnp.array([13.0, 54.0]), 0.45), [-0.27, -0.36], rtol=1e-6)


def test_repulsion_at_sqrt2_rho_is_exp_minus_one():
    # eq. (13): UAV sqrt(2) * 5 m to the left of the enemy: weight exp(-1) = 0.367879,
    # magnitude 0.45 * 0.367879 = 0.165546, pointing away from the UAV (+x)
    d = math.sqrt(2) * 5.0
    g = repulsion(jnp.array([[90.0 - d, 50.0]]), jnp.array([90.0, 50.0]), 0.45, 5.0)
    np.testing.assert_allclose(g, [[0.165546, 0.0]], rtol=1e-5)


def test_repulsion_vanishes_far_away_and_at_the_enemy():
    # 50 m: exp(-(50 / 7.07)^4) = exp(-2500) = 0; on the enemy the direction is the zero vector
    g = repulsion(jnp.array([[40.0, 50.0], [90.0, 50.0]]), jnp.array([90.0, 50.0]), 0.45, 5.0)
    np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_control_at_a_hand_placed_point():
    # enemy (50, 50), base (10, 50): f = (-0.45, 0).
    # UAV at (50, 45), 5 m below: (5 / 7.0711)^4 = 0.25, weight exp(-0.25) = 0.778801,
    # g = 0.45 * 0.778801 * (0, 1) = (0, 0.350460).                                     eq. (13)
    # f + g = (-0.45, 0.350460), norm 0.570370 > 0.45: scaled by 0.788961            eq. (11)
    # -> (-0.355032, 0.276500)
    a = enemy_control(jnp.array([10.0, 50.0]), jnp.array([50.0, 50.0]), jnp.array([[50.0, 45.0]]), 0.45, 5.0)
    np.testing.assert_allclose(a, [-0.355032, 0.276500], rtol=1e-5)


def test_control_sums_every_uav_and_is_not_clipped_when_small():
    # UAV 5 m ahead on the line: g = (+0.350460, 0); sum with f = (-0.099540, 0), below 0.45.
    # A second UAV 60 m away adds nothing.
    a = enemy_control(
        jnp.array([10.0, 50.0]), jnp.array([50.0, 50.0]), jnp.array([[45.0, 50.0], [50.0, 110.0]]), 0.45, 5.0
    )
    np.testing.assert_allclose(a, [-0.099540, 0.0], rtol=1e-4, atol=1e-7)
