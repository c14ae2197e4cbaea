"""What our UAVs sense (sim/sensing.py): the delay ring, lost messages and noise, each checked against values built
by hand; the paper's world unchanged bit for bit when the four fields are 0; bad values refused before compiling."""

import hashlib
import os
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.core.scripted import get_policy, perceived
from packhunt.params import ConfigError
from packhunt.sim.observe import mates_of

from conftest import GROUP_LAYOUT

VOID = 8  # the bio-inspired space's void: no control, so the bodies move as drag and the enemy's field move them


def _bodies(state):
    return tuple(np.asarray(x) for x in (state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel))


def test_a_delay_of_k_steps_senses_the_world_k_steps_before():
    # Delay 0.6 s = 3 steps of 0.2 s. Under void every control is 0, so the world moves the same with and without
    # sensing: at step t each UAV senses the enemy and its mates as they were at step max(t - 3, 0) (the ring starts
    # full of the first world), and its observation is eq. (40) of its own body now and of them then.
    plain, params = packhunt.make("group")
    delayed, delayed_params = packhunt.make("group", sensing_delay=0.6)
    assert delayed.config.max_sensing_delay == 3
    _, world = plain.reset_to(GROUP_LAYOUT, params)
    _, state = delayed.reset_to(GROUP_LAYOUT, delayed_params)
    history = [_bodies(world)]
    void = jnp.full(4, VOID)
    for t in range(1, 7):
        _, world, *_ = plain.step(jax.random.PRNGKey(t), world, void, params)
        obs, state, *_ = delayed.step(jax.random.PRNGKey(t), state, void, delayed_params)
        history.append(_bodies(world))
        uav_pos, uav_vel, _, _ = history[t]
        then_pos, then_vel, then_enemy, then_enemy_vel = history[max(t - 3, 0)]
        for got, want in zip(_bodies(state), history[t]):  # the world itself is not delayed
            np.testing.assert_array_equal(got, want)
        sensed = state.sensing.sensed
        np.testing.assert_array_equal(sensed.enemy_pos, np.broadcast_to(then_enemy, (4, 2)))
        np.testing.assert_array_equal(sensed.enemy_vel, np.broadcast_to(then_enemy_vel, (4, 2)))
        np.testing.assert_array_equal(sensed.mate_pos, np.asarray(mates_of(jnp.asarray(then_pos))))
        # eq. (40) by hand for UAV 1: its mates are UAVs 0, 2, 3
        base = np.asarray(state.base)
        by_hand = np.concatenate([then_enemy - uav_pos[1], then_enemy_vel - uav_vel[1], base - uav_pos[1],
                                  *(then_pos[j] - uav_pos[1] for j in (0, 2, 3))])
        np.testing.assert_allclose(np.asarray(obs[1]), by_hand, rtol=0, atol=1e-5)


def test_noise_is_drawn_from_the_key_with_mean_zero_and_its_sigma():
    # One state, 4000 step keys: the sensed enemy position minus the true one over 4 UAVs x 2 axes x 4000 draws
    # (32,000 values) has mean 0 within 4 sigma / sqrt(n) and standard deviation sigma within 3% (its standard
    # error is about 0.4%); the velocity's likewise; the same key gives the same draw.
    env, params = packhunt.make("group", position_noise=2.0, velocity_noise=0.5)
    _, state = env.reset_to(GROUP_LAYOUT, params)
    step = jax.jit(jax.vmap(lambda k: env.step(k, state, jnp.full(4, VOID), params)[1]))
    keys = jax.random.split(jax.random.PRNGKey(3), 4000)
    after = step(keys)
    again = step(keys)
    np.testing.assert_array_equal(after.sensing.sensed.enemy_pos, again.sensing.sensed.enemy_pos)
    for sensed, true, sigma in ((after.sensing.sensed.enemy_pos, after.enemy_pos, 2.0),
                                (after.sensing.sensed.enemy_vel, after.enemy_vel, 0.5),
                                (after.sensing.sensed.mate_pos, mates_of_batch(after.uav_pos), 2.0)):
        error = np.asarray(sensed) - np.asarray(true)[:, None] if np.ndim(true) == 2 else np.asarray(sensed) - true
        n = error.size
        assert abs(error.mean()) < 4 * sigma / np.sqrt(n)
        assert error.std() == pytest.approx(sigma, rel=0.03)
    other = step(jax.random.split(jax.random.PRNGKey(4), 4000))
    assert not np.array_equal(other.sensing.sensed.enemy_pos, after.sensing.sensed.enemy_pos)


def mates_of_batch(uav_pos):
    return jax.vmap(mates_of)(uav_pos)


def test_a_lost_message_keeps_the_last_one_received():
    # Loss 0.999999: over 5 steps (80 messages to receive) every one is lost (the chance of one arriving is 8e-5),
    # so every UAV still senses its mates where they started, while they have moved; loss 0 senses them now.
    # Loss 0.5 over 2000 keys: about half the messages of one step are kept (within 4 standard errors).
    lossy, params = packhunt.make("group", message_loss=0.999999)
    _, state = lossy.reset_to(GROUP_LAYOUT, params)
    start = np.asarray(mates_of(state.uav_pos))
    for t in range(5):
        _, state, *_ = lossy.step(jax.random.PRNGKey(t), state, jnp.full(4, VOID), params)
    np.testing.assert_array_equal(state.sensing.sensed.mate_pos, start)
    assert not np.allclose(np.asarray(mates_of(state.uav_pos)), start)
    clear, clear_params = packhunt.make("group", sensing=True)
    _, state = clear.reset_to(GROUP_LAYOUT, clear_params)
    for t in range(5):
        _, state, *_ = clear.step(jax.random.PRNGKey(t), state, jnp.full(4, VOID), clear_params)
    np.testing.assert_array_equal(state.sensing.sensed.mate_pos, np.asarray(mates_of(state.uav_pos)))
    half, half_params = packhunt.make("group", message_loss=0.5)
    _, state = half.reset_to(GROUP_LAYOUT, half_params)
    after = jax.jit(jax.vmap(lambda k: half.step(k, state, jnp.full(4, VOID), half_params)[1]))(
        jax.random.split(jax.random.PRNGKey(5), 2000))
    kept = np.all(np.asarray(after.sensing.received_pos) == start, axis=-1)  # [2000, 4, 3]
    assert abs(kept.mean() - 0.5) < 4 * np.sqrt(0.25 / kept.size)


@pytest.mark.slow
def test_zero_sensing_senses_the_world():
    # sensing on with all four 0: every UAV senses the world itself, so a scripted policy's perceived world is the
    # world and the formation acts as without sensing, step after step
    plain, params = packhunt.make("swarm")
    sensing, sensing_params = packhunt.make("swarm", sensing=True)
    _, a = plain.reset(jax.random.PRNGKey(0), params)
    _, b = sensing.reset(jax.random.PRNGKey(0), sensing_params)
    formation, sensed_formation = get_policy("formation", plain), get_policy("formation", sensing)
    for t in range(40):
        key = jax.random.PRNGKey(t)
        acts = formation(key, a, params)
        first = 4 * int(b.enemy_pos[0] >= params.field_length / 3) + 4 * int(b.enemy_pos[0] >= 2 * params.field_length / 3)
        np.testing.assert_array_equal(np.asarray(sensed_formation(key, b, sensing_params))[first:first + 4],
                                      np.asarray(acts)[first:first + 4])
        for u in range(12):
            view = perceived(b, u)
            np.testing.assert_array_equal(view.enemy_pos, b.enemy_pos)
            np.testing.assert_array_equal(view.uav_pos, b.uav_pos)
        _, a, *_ = plain.step(key, a, acts, params)
        _, b, *_ = sensing.step(key, b, acts, sensing_params)
        np.testing.assert_allclose(b.uav_pos, a.uav_pos, rtol=0, atol=1e-4)


# The digest of 300 steps of the formation in the group and the swarm (observations, rewards, bodies, outcomes),
# under FMA off, with the code before sensing existed: `git worktree add /tmp/before 288fab7` and this test's
# _paper_world_digest run there with PYTHONPATH=/tmp/before/src and XLA_FLAGS=--xla_cpu_max_isa=AVX.
PAPER_WORLD_DIGEST = "5a90d3163304752a"


def _paper_world_digest() -> str:
    out = hashlib.sha256()
    for scenario in ("group", "swarm"):
        env, params = packhunt.make(scenario)
        policy = get_policy("formation", env)
        obs, state = env.reset(jax.random.PRNGKey(7), params)
        step = jax.jit(env.step)
        for t in range(300):
            key = jax.random.PRNGKey(t)
            obs, state, rew, term, trunc, info = step(key, state, policy(key, state, params), params)
            for x in (obs, rew, state.uav_pos, state.enemy_pos, state.outcome):
                out.update(np.asarray(x).tobytes())
    return out.hexdigest()[:16]


@pytest.mark.slow
def test_the_paper_world_is_unchanged_bit_for_bit(rerun_without_fma):
    """With the four fields 0 the env is the one before them, bit for bit under FMA off (the inner run)."""
    if os.environ.get("PACKHUNT_SENSING_INNER"):
        assert packhunt.make("group")[0].config.sensing is False
        assert _paper_world_digest() == PAPER_WORLD_DIGEST
        return
    code, output = rerun_without_fma(Path(__file__), "PACKHUNT_SENSING_INNER", "paper_world_is_unchanged")
    assert code == 0, output


@pytest.mark.parametrize("overrides, needle", [
    (dict(position_noise=-1.0), "position_noise = -1.0 is out of range; allowed: >= 0"),
    (dict(velocity_noise=-0.1), "velocity_noise = -0.1 is out of range; allowed: >= 0"),
    (dict(message_loss=1.0), "message_loss = 1.0 is out of range; allowed: >= 0 and < 1"),
    (dict(message_loss=-0.2), "message_loss = -0.2 is out of range; allowed: >= 0 and < 1"),
    (dict(sensing_delay=0.3), "sensing_delay = 0.3 is out of range; allowed: a whole number of steps of dt = 0.2 s"),
    (dict(sensing_delay=-0.2), "sensing_delay = -0.2 is out of range; allowed: >= 0"),
    (dict(sensing_delay=1.0, max_sensing_delay=2), "sensing_delay = 1 is out of range; allowed: <= max_sensing_delay"),
    (dict(max_sensing_delay=2.5), "max_sensing_delay = 2.5 is out of range; allowed: a whole number of steps"),
])
def test_bad_sensing_values_are_refused_before_compiling(overrides, needle):
    with pytest.raises(ConfigError, match=re.escape(needle)):
        packhunt.make("group", **overrides)


def test_an_env_without_sensing_refuses_its_fields():
    env, params = packhunt.make("group")
    with pytest.raises(ConfigError, match="position_noise = 2 needs an env that senses"):
        packhunt.params.check_sensing(params.replace(position_noise=2.0), env.config)
