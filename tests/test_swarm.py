import jax.numpy as jnp
import numpy as np

from packhunt.sim import swarm


def test_zone_assignment_at_edges():
    # L = 150, G = 3: zones [0, 50), [50, 100), [100, 150]
    xs = jnp.array([0.0, 49.999, 50.0, 99.99, 100.0, 150.0, -1.0, 151.0])
    assert swarm.attack_group(xs, 150.0, 3).tolist() == [0, 0, 1, 1, 2, 2, 0, 2]
    # one group: always zone 0
    assert swarm.attack_group(jnp.array([0.0, 99.0, 100.0]), 100.0, 1).tolist() == [0, 0, 0]


def test_backup_target_on_the_base_enemy_line():
    # base (10, 50), enemy (110, 70), group centre (60, 40): eq. (18) y = 50 + 20/100 * 50 = 60
    t = swarm.backup_target(jnp.array([[60.0, 40.0]]), jnp.array([10.0, 50.0]), jnp.array([110.0, 70.0]), 100.0)
    np.testing.assert_allclose(t, [[60.0, 60.0]], rtol=1e-6)


def test_backup_target_degenerate_and_clamped():
    base = jnp.array([10.0, 50.0])
    # enemy at the base's x: keep y
    t = swarm.backup_target(jnp.array([[60.0, 40.0]]), base, jnp.array([10.0, 90.0]), 100.0)
    np.testing.assert_allclose(t, [[60.0, 40.0]])
    # steep line: y = 50 + 50/10 * 90 = 500, clamped to the field's 100
    t = swarm.backup_target(jnp.array([[100.0, 30.0]]), base, jnp.array([20.0, 100.0]), 100.0)
    np.testing.assert_allclose(t, [[100.0, 100.0]])


def pd(center_y, target_y, prev_error, was_backup):
    return swarm.pd_control(
        jnp.array([[60.0, center_y]]), jnp.array([[60.0, target_y]]), jnp.array([prev_error]), jnp.array([was_backup]),
        2.5, 2.2, 0.3, 0.2,
    )


def test_pd_first_and_second_step():
    # first backup step, e = 0.1: D = 0, s = 2.5 * 0.1 = 0.25 < a_max -> (0, 0.25)
    a, e = pd(40.0, 40.1, 123.0, False)
    np.testing.assert_allclose(a, [[0.0, 0.25]], rtol=1e-4)
    np.testing.assert_allclose(e, [0.1], rtol=1e-4)
    # second step, e = 0.09 after 0.1: s = 2.5 * 0.09 + 2.2 * (0.09 - 0.1) / 0.2 = 0.225 - 0.11 = 0.115
    a, _ = pd(40.0, 40.09, 0.1, True)
    np.testing.assert_allclose(a, [[0.0, 0.115]], rtol=1e-3)


def test_pd_clips_and_keeps_the_sign():
    # e = 20: s = 50, clipped to a_max = 0.3 toward the target
    a, _ = pd(40.0, 60.0, 0.0, False)
    np.testing.assert_allclose(a, [[0.0, 0.3]], rtol=1e-6)
    # closing fast: e = 0.05 after 0.1: s = 0.125 - 2.2 * 0.25 = -0.425 -> brakes, clipped to (0, -0.3)
    a, _ = pd(40.0, 40.05, 0.1, True)
    np.testing.assert_allclose(a, [[0.0, -0.3]], rtol=1e-4)
    # on target: no push, no NaN
    a, e = pd(40.0, 40.0, 0.0, True)
    np.testing.assert_allclose(a, [[0.0, 0.0]])


def test_group_centers():
    pos = jnp.arange(16.0).reshape(8, 2)
    np.testing.assert_allclose(swarm.group_centers(pos), [[3.0, 4.0], [11.0, 12.0]])
