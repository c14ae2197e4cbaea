"""Our UAVs' estimator of what they sense (sim/sensing.py::estimate, decision W14): one step worked out by hand, a tau
of 0 giving the reading bit for bit, a noisy reading's error shrunk in the env, and its fields' checks."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.params import ConfigError
from packhunt.sim.sensing import Sensed, estimate

from conftest import GROUP_LAYOUT

VOID = 8


def _sensed(pos, vel, k=1):
    pos, vel = jnp.asarray(pos, jnp.float32), jnp.asarray(vel, jnp.float32)
    return Sensed(enemy_pos=jnp.tile(pos, (k, 1)), enemy_vel=jnp.tile(vel, (k, 1)),
                  mate_pos=jnp.tile(pos, (k, 3, 1)), mate_vel=jnp.tile(vel, (k, 3, 1)))


def test_one_step_of_the_estimate_by_hand():
    # dt 0.2 s; tau_p 0.2 s -> alpha_p = 0.2 / 0.4 = 0.5; tau_v 0.6 s -> alpha_v = 0.2 / 0.8 = 0.25.
    # The estimate was at (0, 0) moving at (1, 0): its prediction is (0.2, 0). The reading is (1.0, 0.5) at (2, 0).
    # position: 0.5 (0.2, 0) + 0.5 (1.0, 0.5) = (0.6, 0.25); velocity: 0.75 (1, 0) + 0.25 (2, 0) = (1.25, 0).
    _, params = packhunt.make("group", position_filter=0.2, velocity_filter=0.6)
    got = estimate(_sensed([0.0, 0.0], [1.0, 0.0]), _sensed([1.0, 0.5], [2.0, 0.0]), params, 0.2)
    for pos, vel in ((got.enemy_pos[0], got.enemy_vel[0]), (got.mate_pos[0, 2], got.mate_vel[0, 2])):
        np.testing.assert_allclose(pos, [0.6, 0.25], rtol=0, atol=1e-6)
        np.testing.assert_allclose(vel, [1.25, 0.0], rtol=0, atol=1e-6)


def test_a_tau_of_zero_is_the_reading_bit_for_bit():
    keys = jax.random.split(jax.random.PRNGKey(3), 4)
    before = Sensed(*(jax.random.normal(k, s) * 50 for k, s in zip(keys, ((4, 2), (4, 2), (4, 3, 2), (4, 3, 2)))))
    reading = jax.tree_util.tree_map(lambda x: x * 0.7 + 1.3, before)
    _, params = packhunt.make("group", position_noise=1.0)
    for a, b in zip(jax.tree_util.tree_leaves(estimate(before, reading, params, 0.2)),
                    jax.tree_util.tree_leaves(reading)):
        np.testing.assert_array_equal(a, b)


def _enemy_errors(**fields):
    """The sensed enemy's position error of every UAV after 30 void steps, over 1000 keys: ``[1000, 4, 2]``."""
    env, params = packhunt.make("group", **fields)
    _, start = env.reset_to(GROUP_LAYOUT, params)

    def run(key):
        def body(state, k):
            return env.step(k, state, jnp.full(4, VOID), params)[1], None
        state, _ = jax.lax.scan(body, start, jax.random.split(key, 30))
        return state.sensing.sensed.enemy_pos - state.enemy_pos
    return np.asarray(jax.jit(jax.vmap(run))(jax.random.split(jax.random.PRNGKey(0), 1000)))


@pytest.mark.slow
def test_the_estimate_shrinks_the_noise_of_a_reading():
    # sigma 2 m on each coordinate, read raw: the error's std is 2 m. tau_p 1.8 s (alpha_p = 0.1) and tau_v 1 s:
    # an exponential filter of white noise keeps sqrt(alpha / (2 - alpha)) = 0.23 of its std, plus what the
    # velocity's own noise (0.2 m/s, alpha_v = 1/6) carries into the prediction and the lag behind the enemy's
    # acceleration (measured: 0.47 m against 1.98 m raw); the bound, half the raw std, leaves room for both.
    raw = _enemy_errors(position_noise=2.0, velocity_noise=0.2)
    filtered = _enemy_errors(position_noise=2.0, velocity_noise=0.2, position_filter=1.8, velocity_filter=1.0)
    assert abs(raw.std() - 2.0) < 0.1
    assert filtered.std() < 0.5 * raw.std()


def test_the_filter_turns_sensing_on_and_its_fields_are_checked():
    env, params = packhunt.make("group", position_filter=2.0)
    assert env.config.sensing
    plain, plain_params = packhunt.make("group")
    with pytest.raises(ConfigError, match="velocity_filter = 1 needs an env that senses"):
        packhunt.params.check_sensing(plain_params.replace(velocity_filter=1.0), plain.config)
    with pytest.raises(ConfigError, match=re.escape("position_filter = -1.0 is out of range; allowed: >= 0")):
        packhunt.make("group", position_filter=-1.0)
