import jax.numpy as jnp
import numpy as np

from packhunt.sim.observe import global_state, local_observation

POS = jnp.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]])
VEL = jnp.array([[0.1, 0.0], [0.2, 0.0], [0.3, 0.0], [0.4, 0.0]])
ENEMY, ENEMY_VEL, BASE = jnp.array([10.0, 20.0]), jnp.array([1.0, -1.0]), jnp.array([0.0, 0.0])


def test_observation_of_uav_2_by_hand():
    # UAV index 1 at (3, 4) moving (0.2, 0):
    # eq. (36) enemy - p = (7, 16); eq. (37) v_enemy - v = (0.8, -1); eq. (38) base - p = (-3, -4);
    # eq. (39) others in ascending order: (1,2)-(3,4) = (-2,-2), (5,6)-(3,4) = (2,2), (7,8)-(3,4) = (4,4)
    obs = local_observation(POS, VEL, ENEMY, ENEMY_VEL, BASE)
    assert obs.shape == (4, 12)
    np.testing.assert_allclose(obs[1], [7, 16, 0.8, -1, -3, -4, -2, -2, 2, 2, 4, 4], rtol=1e-6)
    # UAV index 0: others are 1, 2, 3
    np.testing.assert_allclose(obs[0, 6:], [2, 2, 4, 4, 6, 6], rtol=1e-6)
    # UAV index 3: others are 0, 1, 2
    np.testing.assert_allclose(obs[3, 6:], [-6, -6, -4, -4, -2, -2], rtol=1e-6)


def test_observation_uses_only_the_own_group():
    far = POS + 100.0
    obs = local_observation(jnp.concatenate([POS, far]), jnp.concatenate([VEL, VEL]), ENEMY, ENEMY_VEL, BASE)
    assert obs.shape == (8, 12)
    np.testing.assert_allclose(obs[1, 6:], [-2, -2, 2, 2, 4, 4], rtol=1e-6)
    np.testing.assert_allclose(obs[5, 6:], [-2, -2, 2, 2, 4, 4], rtol=1e-6)


def test_global_state_layout():
    g = global_state(POS, VEL, ENEMY, ENEMY_VEL, BASE, 0.25)
    assert g.shape == (1, 23)
    np.testing.assert_allclose(g[0, :8], POS.reshape(-1))
    np.testing.assert_allclose(g[0, 8:16], VEL.reshape(-1))
    np.testing.assert_allclose(g[0, 16:], [10, 20, 1, -1, 0, 0, 0.25])
