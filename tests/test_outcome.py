import jax.numpy as jnp

from packhunt.sim.outcome import Outcome, outcome, uavs_in_range

ENEMY = jnp.array([50.0, 50.0])
BASE = jnp.array([10.0, 50.0])


def ring(radius, n=4):
    # n UAVs on a circle of the given radius round the enemy
    ang = jnp.arange(n) * 2 * jnp.pi / n
    return ENEMY + radius * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)


def test_attack_range_is_inclusive():
    # eq. (1) uses <=: four UAVs at 4.999 m count; one pushed to 5.5 m leaves three
    assert int(uavs_in_range(ring(4.999), ENEMY, 5.0)) == 4
    pos = ring(4.999).at[0].set(ENEMY + jnp.array([5.5, 0.0]))
    assert int(uavs_in_range(pos, ENEMY, 5.0)) == 3
    assert int(outcome(pos, ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING


def test_success_needs_four():
    assert int(outcome(ring(3.0), ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.SUCCESS
    assert int(outcome(ring(3.0, 3), ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING


def test_exposure_is_strict_and_loses_to_success():
    far = ring(30.0)
    # enemy exactly 5 m from the base: eq. (2) holds (>=), not exposed
    assert int(outcome(far, BASE + jnp.array([5.0, 0.0]), BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING
    assert int(outcome(far, BASE + jnp.array([4.9, 0.0]), BASE, 1, 100, 5.0, 5.0)) == Outcome.EXPOSED
    # both on the same step: success wins
    enemy = BASE + jnp.array([4.9, 0.0])
    around = enemy + ring(2.0) - ENEMY
    assert int(outcome(around, enemy, BASE, 1, 100, 5.0, 5.0)) == Outcome.SUCCESS


def test_timeout_at_max_steps():
    far = ring(30.0)
    assert int(outcome(far, ENEMY, BASE, 99, 100, 5.0, 5.0)) == Outcome.RUNNING
    assert int(outcome(far, ENEMY, BASE, 100, 100, 5.0, 5.0)) == Outcome.TIMEOUT
    # success on the last step is success, not timeout
    assert int(outcome(ring(3.0), ENEMY, BASE, 100, 100, 5.0, 5.0)) == Outcome.SUCCESS
