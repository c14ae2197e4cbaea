"""The sensing fields of issue 35 (and their per-episode ranges) reach the PettingZoo, batched and JaxMARL envs, as
``packhunt.make`` takes them, and a checkpoint's stored range reaches them too (decision W11). Off, nothing changes."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest

from env_helpers import with_world

from packhunt import ConfigError
from packhunt.wrappers.pettingzoo import parallel_env
from packhunt.wrappers.vector import PackHuntVectorEnv

ROOT = Path(__file__).resolve().parents[1]
OFF = dict(sensing_delay=0.0, position_noise=0.0, velocity_noise=0.0, message_loss=0.0)
NOISE = dict(position_noise=5.0)
RANGED = dict(position_noise="0:5", sensing_delay="0:0.6")


def _pettingzoo_obs(**params):
    env = parallel_env("group", t_max=4.0, **params)
    first, _ = env.reset(seed=3)
    second, *_ = env.step({agent: 1 for agent in env.agents})
    return np.stack([first["uav_0"], second["uav_0"]]), env


def _vector_obs(**params):
    env = PackHuntVectorEnv("group", 2, t_max=4.0, **params)
    first, _ = env.reset(seed=3)
    second, *_ = env.step(np.ones(env.num_envs, np.int64))
    return np.stack([first, second]), env


@pytest.mark.slow
@pytest.mark.parametrize("play", [_pettingzoo_obs, _vector_obs], ids=["pettingzoo", "vector"])
def test_a_wrapper_senses_with_noise_and_is_unchanged_off(play):
    paper, env = play()
    off, off_env = play(**OFF)
    np.testing.assert_array_equal(off, paper)  # all four at 0: the paper's world, bit for bit, the same program
    assert not env.core.config.sensing and not off_env.core.config.sensing
    noisy, noisy_env = play(**NOISE)
    assert noisy_env.core.config.sensing and noisy.shape == paper.shape
    assert not np.array_equal(noisy, paper)  # what the UAVs observe of the enemy and their mates is off by noise
    np.testing.assert_array_equal(play(**NOISE)[0], noisy)  # and reproducible from the seed
    ranged, ranged_env = play(**RANGED)
    assert ranged_env.core.config.sensing_ranges == (("position_noise", 0.0, 5.0), ("sensing_delay", 0.0, 0.6))
    assert ranged.shape == paper.shape and np.all(np.isfinite(ranged))


def test_jaxmarl_takes_the_sensing_fields():
    pytest.importorskip("jaxmarl")  # an optional extra: make test runs without it
    from packhunt.wrappers.jaxmarl import jaxmarl_env  # pylint: disable=import-outside-toplevel

    paper, _ = jaxmarl_env("group").reset(jax.random.PRNGKey(3))
    noisy, _ = jaxmarl_env("group", **NOISE).reset(jax.random.PRNGKey(3))
    assert not np.array_equal(np.asarray(noisy["uav_0"]), np.asarray(paper["uav_0"]))
    assert jaxmarl_env("group", **RANGED).env.config.sensing_ranges[0][0] == "position_noise"


def test_a_checkpoints_stored_range_reaches_the_wrappers(tmp_path):
    robust = with_world(ROOT / "checkpoints" / "bio-scratch" / "best.ckpt", tmp_path / "robust.ckpt",
                        {"position_noise": [0.0, 2.0]})
    want = (("position_noise", 0.0, 2.0),)
    assert parallel_env("group", checkpoint=robust).core.config.sensing_ranges == want
    assert PackHuntVectorEnv("group", 1, checkpoint=robust).core.config.sensing_ranges == want
    # a value given here goes on top of the stored range
    assert parallel_env("group", checkpoint=robust, position_noise=1.0).core.config.sensing_ranges == ()


@pytest.mark.parametrize("make_env", [lambda **p: parallel_env("group", **p),
                                      lambda **p: PackHuntVectorEnv("group", 1, **p)], ids=["pettingzoo", "vector"])
@pytest.mark.parametrize("params, needle", [
    ({"message_loss": "0:1"}, "message_loss = 0:1 is out of range"),
    ({"position_noise": "2:1"}, "position_noise = '2:1' is out of range"),
    ({"attack_range": "1:2"}, "attack_range = '1:2' is a range"),
])
def test_bad_sensing_values_are_refused_naming_the_field(make_env, params, needle):
    with pytest.raises(ConfigError, match=needle):
        make_env(**params)
