import math

import jax.numpy as jnp
import numpy as np

from packhunt.sim import reward
from packhunt.params import PRINTED_LJ_CONSTANT, SQRT2_MINUS_1, EnvParams
from packhunt.sim.outcome import Outcome

C = SQRT2_MINUS_1


def test_lj_is_continuous_and_flat_at_rho():
    # u(rho) = 1 / (1 + sqrt(2) - 1) = 1/sqrt(2): 4 (1/2 - 1/4) = 1, and d/du 4(u^2 - u^4) = 8u(1 - 2u^2) = 0
    assert float(reward.lennard_jones(5.0, 5.0, C)) == 1.0
    np.testing.assert_allclose(reward.lennard_jones(5.0 + 1e-3, 5.0, C), 1.0, atol=1e-6)
    slope = (float(reward.lennard_jones(5.01, 5.0, C)) - 1.0) / 0.01
    assert abs(slope) < 1e-3


def test_lj_at_twice_rho():
    # u = 1 / (1 + 2c) = 1 / (2 sqrt 2 - 1) = 0.546918; u^2 = 0.299120, u^4 = 0.089473;
    # 4 (0.299120 - 0.089473) = 0.838588
    np.testing.assert_allclose(reward.lennard_jones(10.0, 5.0, C), 0.838588, rtol=1e-5)


def test_printed_constant_jumps():
    # c = 2 sqrt 2 - 1: u(rho) = 1 / (2 sqrt 2), u^2 = 1/8, u^4 = 1/64 -> 4 * 7/64 = 0.4375
    np.testing.assert_allclose(reward.lennard_jones(5.0 + 1e-6, 5.0, PRINTED_LJ_CONSTANT), 0.4375, rtol=1e-4)
    assert float(reward.lennard_jones(5.0, 5.0, PRINTED_LJ_CONSTANT)) == 1.0


def test_score_dis_and_base():
    uav = jnp.array([[0.0, 0.0], [8.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    enemy = jnp.array([10.0, 0.0])
    # distances 10, 2, 10, 20; LJ(2) = 1, LJ(10) = 0.838588
    d = reward.score_dis(uav, enemy, 5.0, C)
    np.testing.assert_allclose(d[:3], [0.838588, 1.0, 0.838588], rtol=1e-5)
    # 20 m: u = 1 / (1 + 4c) = 0.376385, u^2 = 0.141666, u^4 = 0.020069 -> 0.486386
    np.testing.assert_allclose(d[3], 0.486386, rtol=1e-5)
    # eq. (45): minus LJ of the enemy's distance to the base, here 10 m
    np.testing.assert_allclose(reward.score_base(enemy, jnp.zeros(2), 5.0, C), -0.838588, rtol=1e-5)


def around(bearings, radius=7.0, center=(50.0, 50.0)):
    b = jnp.asarray(bearings)
    return jnp.asarray(center) + radius * jnp.stack([jnp.cos(b), jnp.sin(b)], -1)


def test_encircle_extremes():
    enemy = jnp.array([50.0, 50.0])
    # an even spread: all gaps pi/2, sigma = 0 -> 1
    np.testing.assert_allclose(reward.score_encircle(around([0.3, 0.3 + math.pi / 2, 0.3 + math.pi, 0.3 - math.pi / 2]), enemy), [1.0], atol=1e-6)
    # all on one ray: gaps 0, 0, 0, 2 pi; sigma^2 = (3 pi^2/4 + 9 pi^2/4) / 4 = 3 pi^2 / 4 -> sigma = sqrt(3) pi / 2 -> -1
    np.testing.assert_allclose(reward.score_encircle(around([1.0, 1.0, 1.0, 1.0], radius=3.0) + jnp.array([[0.0, 0.0]]) * jnp.arange(4)[:, None], enemy), [-1.0], atol=1e-5)


def test_encircle_intermediate():
    # bearings 0, pi/2, pi, 5pi/4: gaps pi/2, pi/2, pi/4, 3pi/4 -> deviations 0, 0, -pi/4, pi/4;
    # sigma = sqrt(2 (pi/4)^2 / 4) = pi / (4 sqrt 2); 4 sigma / (sqrt 3 pi) = 1 / sqrt 6 = 0.408248 -> 0.591752
    enemy = jnp.array([50.0, 50.0])
    np.testing.assert_allclose(reward.score_encircle(around([0.0, math.pi / 2, math.pi, 5 * math.pi / 4]), enemy), [0.591752], rtol=1e-5)
    # UAV order does not matter, and each group gets its own score
    two = jnp.concatenate([around([5 * math.pi / 4, 0.0, math.pi, math.pi / 2]), around([0.0, 0.0, 0.0, 0.0])])
    np.testing.assert_allclose(reward.score_encircle(two, enemy), [0.591752, -1.0], rtol=1e-5)


def test_time_and_success_scores():
    # eq. (47): 250 steps of 0.2 s over 500 s = 0.1
    np.testing.assert_allclose(reward.score_time(250, 0.2, 500.0), 0.1, rtol=1e-6)
    got = [float(reward.score_suc(jnp.int32(o), -0.5)) for o in (Outcome.RUNNING, Outcome.SUCCESS, Outcome.EXPOSED, Outcome.TIMEOUT)]
    assert got == [0.0, 1.0, -1.0, -0.5]


def test_weighted_sum_eq48():
    # one UAV at 10 m from the enemy (dis 0.838588), an even spread (encircle 1), the enemy 10 m from the
    # base (base -0.838588), t/t_max = 0.1, success:
    # r = 10 * 1 + 2 * 0.838588 + 3 * 1 + 3 * (-0.838588) + 1 * 0.1 = 12.261412
    enemy = jnp.array([50.0, 50.0])
    uav = around([0.0, math.pi / 2, math.pi, 3 * math.pi / 2], radius=10.0)
    terms = reward.reward_terms(uav, enemy, jnp.array([40.0, 50.0]), 250, jnp.int32(Outcome.SUCCESS), EnvParams(), 0.2, 500.0)
    assert set(terms) == set(reward.TERMS)
    r = reward.total_reward(terms, EnvParams())
    assert r.shape == (4,)
    np.testing.assert_allclose(r, 12.261412, rtol=1e-5)
    # the weights are parameters
    np.testing.assert_allclose(reward.total_reward(terms, EnvParams(weight_suc=0.0)), 2.261412, rtol=1e-5)


def test_sort4_is_a_sort():
    """The sorting network of eq. (43)'s bearings: [3, -1, 2, 0] -> [-1, 0, 2, 3] by hand, ties kept, and equal to
    jnp.sort bit for bit on every ordering of four distinct values and on random bearings."""
    from itertools import permutations

    from packhunt.geometry import sort4

    np.testing.assert_array_equal(sort4(jnp.array([3.0, -1.0, 2.0, 0.0])), [-1.0, 0.0, 2.0, 3.0])
    np.testing.assert_array_equal(sort4(jnp.array([1.0, 1.0, -2.0, 1.0])), [-2.0, 1.0, 1.0, 1.0])
    orders = jnp.array(list(permutations([0.5, -3.0, 2.25, 1.0])))  # all 24
    np.testing.assert_array_equal(sort4(orders), jnp.sort(orders, axis=-1))
    bearings = jnp.asarray(np.random.default_rng(0).uniform(-math.pi, math.pi, (500, 3, 4)), jnp.float32)
    np.testing.assert_array_equal(sort4(bearings), jnp.sort(bearings, axis=-1))
