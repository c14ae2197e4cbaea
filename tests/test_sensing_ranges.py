"""Per-episode ranges of the sensing fields (``--param NAME=LOW:HIGH``, ``EnvConfig.sensing_ranges``): each episode
draws its values at reset from the reset key, jitted and vmapped; an episode plays as the plain env at its drawn
values; without a range the env is the one before ranges, bit for bit under FMA off; bad ranges refused before
compiling, naming the field; a range is stored in a training config's world and reused by the env a policy plays."""

import hashlib
import os
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.core.scripted import get_policy
from packhunt.params import ConfigError
from packhunt.train.config import config_table, from_dict, make_config, training_overrides
from packhunt.train.play import play_env

RANGES = dict(sensing_delay="0:0.6", position_noise="0.5:3", velocity_noise="0:0.4", message_loss="0.1:0.5")


def test_a_range_goes_to_the_config_and_low_equal_high_is_the_plain_value():
    env, params = packhunt.make("group", **RANGES)
    assert env.config.sensing and env.config.max_sensing_delay == 3  # the ring fits the top of the delay's range
    assert env.config.sensing_ranges == (("message_loss", 0.1, 0.5), ("position_noise", 0.5, 3.0),
                                         ("sensing_delay", 0.0, 0.6), ("velocity_noise", 0.0, 0.4))
    same, same_params = packhunt.make("group", position_noise="2:2", sensing_delay=(0.4, 0.4))
    plain, plain_params = packhunt.make("group", position_noise=2.0, sensing_delay=0.4)
    assert same == plain and same.config.sensing_ranges == ()
    assert float(same_params.position_noise) == 2.0 and float(same_params.sensing_delay) == 0.4


def test_each_episode_draws_its_values_at_reset_from_the_key():
    env, params = packhunt.make("group", **RANGES)
    keys = jax.random.split(jax.random.PRNGKey(3), 4000)
    reset = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))
    drawn = {name: np.asarray(v) for name, v in reset(keys, params)[1].sensing.drawn.items()}
    again = {name: np.asarray(v) for name, v in reset(keys, params)[1].sensing.drawn.items()}
    for name, (low, high) in (("position_noise", (0.5, 3.0)), ("velocity_noise", (0.0, 0.4)),
                              ("message_loss", (0.1, 0.5))):
        values = drawn[name]
        np.testing.assert_array_equal(values, again[name])  # reproducible from the key
        assert values.min() >= low and values.max() <= high
        # uniform: the mean within 5 standard errors of the middle (sigma = width / sqrt(12), 4000 draws)
        assert abs(values.mean() - (low + high) / 2) < 5 * (high - low) / np.sqrt(12 * len(values))
    steps = drawn["sensing_delay"] / 0.2
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-5)  # whole steps of dt
    counts = np.bincount(np.round(steps).astype(int), minlength=4)
    assert len(counts) == 4 and counts.min() > 900  # 0, 1, 2 and 3 steps, each about 1000 times; never past the ring


def _episode(env, params, key, steps=40):
    policy = get_policy("formation", env)
    obs, state = env.reset(key, params)
    step = jax.jit(env.step)
    out = [np.asarray(obs)]
    for t in range(steps):
        k = jax.random.fold_in(key, t)
        obs, state, *_ = step(k, state, policy(k, state, params), params)
        out.append(np.asarray(obs))
    return np.stack(out)


@pytest.mark.slow
def test_an_episode_plays_as_the_plain_env_at_its_drawn_values():
    env, params = packhunt.make("group", **RANGES)
    key = jax.random.PRNGKey(11)
    drawn = {name: float(v) for name, v in env.reset(key, params)[1].sensing.drawn.items()}
    plain, plain_params = packhunt.make("group", max_sensing_delay=3, **drawn)
    np.testing.assert_array_equal(_episode(env, params, key), _episode(plain, plain_params, key))


# The digest of 200 steps of the formation in the group and the swarm with the four fields on as plain values
# (delay 0.4 s, noise 1.5 m and 0.2 m/s, loss 0.3), under FMA off, with the code before ranges existed (b95e010:
# `git archive b95e010 src | tar -x -C /tmp/before` and _plain_sensing_digest run with PYTHONPATH=/tmp/before/src
# and XLA_FLAGS=--xla_cpu_max_isa=AVX).
PLAIN_SENSING_DIGEST = "8807d75141b8a7ee"


def _plain_sensing_digest() -> str:
    out = hashlib.sha256()
    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(200))
    for scenario in ("group", "swarm"):
        env, params = packhunt.make(scenario, sensing_delay=0.4, position_noise=1.5, velocity_noise=0.2,
                                    message_loss=0.3)
        policy = get_policy("formation", env)

        def body(state, key, env=env, params=params, policy=policy):
            obs, state, rew, *_ = env.step(key, state, policy(key, state, params), params)
            return state, (obs, rew, state.uav_pos, state.enemy_pos, state.outcome, state.sensing.sensed.enemy_pos)

        start = env.reset(jax.random.PRNGKey(7), params)[1]
        _, record = jax.jit(lambda s, body=body: jax.lax.scan(body, s, keys))(start)
        for x in record:
            out.update(np.asarray(x).tobytes())
    return out.hexdigest()[:16]


@pytest.mark.slow
def test_without_a_range_the_env_is_unchanged_bit_for_bit(rerun_without_fma):
    """The four fields on as plain values: the state holds no draw and every output is the one before ranges."""
    if os.environ.get("PACKHUNT_RANGES_INNER"):
        env, params = packhunt.make("group", position_noise=1.0)
        assert env.config.sensing_ranges == () and env.reset(jax.random.PRNGKey(0), params)[1].sensing.drawn is None
        assert _plain_sensing_digest() == PLAIN_SENSING_DIGEST
        return
    code, output = rerun_without_fma(Path(__file__), "PACKHUNT_RANGES_INNER", "unchanged_bit_for_bit")
    assert code == 0, output


@pytest.mark.parametrize("overrides, needle", [
    (dict(sensing_delay="0.6:0.2"), "sensing_delay = '0.6:0.2' is out of range; allowed: LOW:HIGH, finite numbers "
                                    "with LOW <= HIGH"),
    (dict(message_loss="0:1"), "message_loss = 0:1 is out of range; allowed: LOW and HIGH >= 0 and < 1"),
    (dict(position_noise="-1:2"), "position_noise = -1:2 is out of range; allowed: LOW and HIGH >= 0"),
    (dict(velocity_noise="0:x"), "velocity_noise = '0:x' is malformed; expected LOW:HIGH"),
    (dict(sensing_delay="0.05:0.1"), "sensing_delay = 0.05:0.1 is out of range; allowed: a range holding a whole "
                                     "number of steps of dt = 0.2 s"),
    (dict(sensing_delay="0:2", max_sensing_delay=5), "sensing_delay = 0:2 is out of range; allowed: HIGH <= "
                                                     "max_sensing_delay x dt = 5 x 0.2 s"),
    (dict(attack_range="4:6"), "attack_range = '4:6' is a range; allowed: a number (a range LOW:HIGH only for "
                               "sensing_delay, position_noise, velocity_noise, message_loss)"),
    (dict(position_noise="1:2", sensing=False), "position_noise = 1:2 (a range) needs sensing = True"),
])
def test_bad_ranges_are_refused_before_compiling(overrides, needle):
    with pytest.raises(ConfigError, match=re.escape(needle)):
        packhunt.make("group", **overrides)


def test_a_training_config_stores_the_range_and_the_policy_plays_in_it():
    config = make_config("fast", **training_overrides({"sensing_delay": "0:0.6", "message_loss": "0.3:0.3"}))
    assert config.env == (("message_loss", 0.3), ("sensing_delay", (0.0, 0.6)))
    table = config_table(config)
    assert table["env"] == {"message_loss": 0.3, "sensing_delay": [0.0, 0.6]}  # as a checkpoint's header holds it
    stored = from_dict(table)
    assert stored.env == config.env
    env, params = play_env(stored, "swarm")
    assert env.config.sensing_ranges == (("sensing_delay", 0.0, 0.6),) and float(params.message_loss) == 0.3
    paper, _ = play_env(stored, "group", world="paper")
    assert not paper.config.sensing
    with pytest.raises(ConfigError, match=re.escape("env.message_loss = 0:1 is out of range")):
        make_config("fast", **training_overrides({"message_loss": "0:1"}))
    with pytest.raises(ConfigError, match=re.escape("env.attack_range = '4:6' is a range")):
        training_overrides({"attack_range": "4:6"})


@pytest.mark.slow
def test_the_ranged_fields_draw_inside_a_vmapped_autoreset_rollout():
    env, params = packhunt.make("group", position_noise="0:2", sensing_delay="0.2:0.4")
    auto = packhunt.core.env.AutoResetWrapper(env)
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    step = jax.jit(jax.vmap(auto.step, in_axes=(0, 0, 0, None)))
    for t in range(5):
        _, state, *_ = step(jax.random.split(jax.random.PRNGKey(t), 8), state, jnp.zeros((8, 4), jnp.int32), params)
    assert state.sensing.drawn["position_noise"].shape == (8,)
