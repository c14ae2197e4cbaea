import math

import jax.numpy as jnp
import numpy as np

from packhunt.sim import actions
from packhunt.params import EnvParams

A = 0.3  # a_max


def test_approach():
    # eq. (21): UAV (0, 0), enemy (3, 4): 0.3 * (0.6, 0.8)
    np.testing.assert_allclose(actions.approach(jnp.zeros((1, 2)), jnp.array([3.0, 4.0]), A), [[0.18, 0.24]], rtol=1e-6)


def test_watch_from_rest_is_purely_tangential_and_clockwise():
    # UAV (0, 0), enemy (10, 0), all at rest: v_t = 0, a_r = 0, theta = acos(0) = pi/2.
    # Clockwise: R(pi/2) * 0.3 * (1, 0) = (0, 0.3). Seen from the enemy the UAV is at bearing pi;
    # moving +y takes it to bearing pi - eps: clockwise. Counter-clockwise: R(-pi/2) -> (0, -0.3).
    cw = actions.watch(jnp.zeros((1, 2)), jnp.zeros((1, 2)), jnp.array([10.0, 0.0]), jnp.zeros(2), A, clockwise=True)
    ccw = actions.watch(jnp.zeros((1, 2)), jnp.zeros((1, 2)), jnp.array([10.0, 0.0]), jnp.zeros(2), A, clockwise=False)
    np.testing.assert_allclose(cw, [[0.0, 0.3]], atol=1e-7)
    np.testing.assert_allclose(ccw, [[0.0, -0.3]], atol=1e-7)


def test_watch_tilts_inward_to_hold_the_turn():
    # UAV (0, 0) moving (0, 1), enemy (10, 0) at rest. Clockwise e_t = (0, 1): v_t = 1,
    # a_r = 1^2 / 10 = 0.1 < 0.3, theta = acos(1/3) = 1.230959; a = 0.3 (cos, sin) = (0.1, 0.282843).
    # Counter-clockwise e_t = (0, -1): v_t = -1, the same a_r (only v_t^2 counts), a = (0.1, -0.282843).
    vel = jnp.array([[0.0, 1.0]])
    cw = actions.watch(jnp.zeros((1, 2)), vel, jnp.array([10.0, 0.0]), jnp.zeros(2), A, clockwise=True)
    ccw = actions.watch(jnp.zeros((1, 2)), vel, jnp.array([10.0, 0.0]), jnp.zeros(2), A, clockwise=False)
    np.testing.assert_allclose(cw, [[0.1, 0.282843]], rtol=1e-5)
    np.testing.assert_allclose(ccw, [[0.1, -0.282843]], rtol=1e-5)


def test_watch_uses_relative_velocity_and_falls_back_to_radial():
    # enemy moving (0, -1), UAV at rest: v_i - v_enemy = (0, 1), as above but at 2 m:
    # a_r = 1 / 2 = 0.5 >= 0.3 -> pure radial push a_max e_r = (0.3, 0)           eq. (25)
    a = actions.watch(jnp.zeros((1, 2)), jnp.zeros((1, 2)), jnp.array([2.0, 0.0]), jnp.array([0.0, -1.0]), A, True)
    np.testing.assert_allclose(a, [[0.3, 0.0]], rtol=1e-6)


def test_attack_and_retreat_lead_the_enemy():
    # eq. (29): UAV (0, 0), enemy (10, 0) moving (0, 1), lambda_p = 0.4:
    # p' = (10, 0) + 0.4 * 10 * (0, 1) = (10, 4); eq. (27): 0.3 * (10, 4) / sqrt(116) = (0.278543, 0.111417)
    pos, enemy, vel = jnp.zeros((1, 2)), jnp.array([10.0, 0.0]), jnp.array([0.0, 1.0])
    np.testing.assert_allclose(actions.predicted_enemy(pos, enemy, vel, 0.4), [[10.0, 4.0]], rtol=1e-6)
    np.testing.assert_allclose(actions.attack(pos, enemy, vel, A, 0.4), [[0.278543, 0.111417]], rtol=1e-5)
    np.testing.assert_allclose(actions.retreat(pos, enemy, vel, A, 0.4), [[-0.278543, -0.111417]], rtol=1e-5)


def test_separation_by_hand():
    # UAV 0 at (0, 0); the others at (1, 0), (0, 2), (3, 0): distances 1, 2, 3.
    # eq. (31): 1/d = 1, 1/2, 1/3 (sum 11/6) -> w = 0.3 * (6/11, 3/11, 2/11) = (0.163636, 0.081818, 0.054545)
    # eq. (30): w1 (-1, 0) + w2 (0, -1) + w3 (-1, 0) = (-0.218182, -0.081818)
    pos = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 0.0]])
    a = actions.separation(pos, A)
    np.testing.assert_allclose(a[0], [-0.218182, -0.081818], rtol=1e-5)
    # UAV 1 at (1, 0): others at distances 1, sqrt(5), 2 -> its push is never stronger than a_max
    assert float(jnp.linalg.norm(a[1])) <= A + 1e-7


def test_separation_is_finite_for_coincident_uavs():
    # UAVs 0 and 1 coincide: that pair's weight ~ a_max but its direction is 0; the others' weights ~1e-10.
    pos = jnp.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    a = actions.separation(pos, A)
    assert np.all(np.isfinite(np.asarray(a)))
    np.testing.assert_allclose(a[0], [0.0, 0.0], atol=1e-8)


def test_separation_stays_within_each_group():
    # two groups far apart: group 1's presence must not change group 0's push
    g0 = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 0.0]])
    g1 = g0 + 0.5
    both = actions.separation(jnp.concatenate([g0, g1]), A)
    np.testing.assert_allclose(both[:4], actions.separation(g0, A), rtol=1e-6)


def test_alignment_and_cohesion_by_hand():
    # alignment, eq. (33): the others' velocities (0, 0.3), (0, 0.3), (0.3, 0) average (0.1, 0.2);
    # eq. (32): 0.3 * (0.1, 0.2) / 0.223607 = (0.134164, 0.268328)
    vel = jnp.array([[1.0, 0.0], [0.0, 0.3], [0.0, 0.3], [0.3, 0.0]])
    np.testing.assert_allclose(actions.alignment(vel, A)[0], [0.134164, 0.268328], rtol=1e-5)
    # cohesion, eq. (35): the others at (3, 0), (0, 3), (3, 3) average (2, 2); eq. (34): 0.3 * (1, 1)/sqrt(2)
    pos = jnp.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [3.0, 3.0]])
    np.testing.assert_allclose(actions.cohesion(pos, A)[0], [0.212132, 0.212132], rtol=1e-5)


def test_table_order_and_selection():
    params = EnvParams()
    pos = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 0.0]])
    vel = jnp.zeros((4, 2))
    enemy, enemy_vel = jnp.array([10.0, 0.0]), jnp.zeros(2)
    table = actions.bio_controls(pos, vel, enemy, enemy_vel, params)
    assert table.shape == (4, 9, 2)
    assert actions.BIO_ACTIONS.index("void") == 8
    np.testing.assert_allclose(table[:, 8], 0.0)
    np.testing.assert_allclose(table[0, 0], [0.3, 0.0], rtol=1e-6)  # approach toward (10, 0)
    chosen = actions.controls("bio", jnp.array([0, 1, 5, 8]), pos, vel, enemy, enemy_vel, params)
    np.testing.assert_allclose(chosen, jnp.stack([table[0, 0], table[1, 1], table[2, 5], table[3, 8]]))


def test_original_actions():
    # up, down, left, right at a_max, void
    a = actions.controls("original", jnp.arange(4).at[0].set(4), jnp.zeros((4, 2)), jnp.zeros((4, 2)), jnp.zeros(2), jnp.zeros(2), EnvParams())
    np.testing.assert_allclose(a, [[0, 0], [0, -0.3], [-0.3, 0], [0.3, 0]], atol=1e-7)
    table = actions.original_controls(1, EnvParams())[0]
    np.testing.assert_allclose(table, [[0, 0.3], [0, -0.3], [-0.3, 0], [0.3, 0], [0, 0]], atol=1e-7)
    assert math.isclose(float(jnp.linalg.norm(table[2])), 0.3, rel_tol=1e-6)
