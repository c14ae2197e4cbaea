"""Helpers shared by the env-level test modules (test_env.py, test_wrappers.py, test_outcome.py, test_swarm.py):
each env and its jitted step built once per process (compiling is the slow part on CPU), one step of an env,
leaf-by-leaf comparison of trees, and hand-built layouts."""

from __future__ import annotations

import functools
import json
import struct

import jax
import jax.numpy as jnp
import numpy as np

import packhunt
from packhunt.train import checkpoint

RTOL = ATOL = 1e-5


def f32(params):
    """Every leaf a float32 scalar: one compilation serves default and modified params alike."""
    return jax.tree_util.tree_map(np.float32, params)


# Every compiled program is built once per process and shared by the tests (compiling is the
# slow part on CPU): each env and its step.
def env_and_params(scenario, t_max=500.0, groups=None):
    groups = (3 if scenario == "swarm" else 1) if groups is None else groups
    return _env_and_params(scenario, float(t_max), groups)


@functools.cache
def _env_and_params(scenario, t_max, groups):
    env, params = packhunt.make(scenario, groups=groups, t_max=t_max)
    return env, f32(params)


def jitted_step(scenario, t_max=500.0, groups=None):
    groups = (3 if scenario == "swarm" else 1) if groups is None else groups
    return _jitted_step(scenario, float(t_max), groups)


@functools.cache
def _jitted_step(scenario, t_max, groups):
    return jax.jit(env_and_params(scenario, t_max, groups)[0].step)


@functools.cache
def jitted_reset(scenario, t_max):
    return jax.jit(env_and_params(scenario, t_max)[0].reset)


def take(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def assert_trees_close(got, want, rtol=RTOL, atol=ATOL, loose=None):
    """Leaf by leaf: floats within ``rtol``/``atol`` (``loose`` maps a path fragment to a wider
    atol), everything else bit-equal."""
    got_leaves = jax.tree_util.tree_leaves(got)
    want_leaves = jax.tree_util.tree_leaves_with_path(want)
    assert len(got_leaves) == len(want_leaves)
    for a, (path, b) in zip(got_leaves, want_leaves):
        a, b, name = np.asarray(a), np.asarray(b), jax.tree_util.keystr(path)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        if np.issubdtype(b.dtype, np.inexact):
            tol = max([atol] + [t for frag, t in (loose or {}).items() if frag in name])
            np.testing.assert_allclose(a, b, rtol=rtol, atol=tol, err_msg=name)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)


def step1(env, params, state, actions):
    key = (env.config.scenario, env.config.t_max, env.config.groups)
    return jax.device_get(jitted_step(*key)(jax.random.PRNGKey(0), state, jnp.asarray(actions, jnp.int32), params))


def void(env):
    return np.full(env.n_uavs, env.action_names.index("void"), np.int32)


def around(center, radius, n=4):
    angles = np.arange(n) * 2 * np.pi / n
    return (np.asarray(center, float) + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)).tolist()


FAR_UAVS = [[80.0, 10.0], [85.0, 10.0], [90.0, 10.0], [95.0, 10.0]]


def swarm_layout(enemy, in_range_ids, n_groups=3, zone=58.0):
    """4 UAVs a group: those in ``in_range_ids`` 1 m round the enemy, the rest on a line 20 m into
    their zone, far from it."""
    uav = np.array([[20.0, 20.0], [20.0, 40.0], [20.0, 60.0], [20.0, 80.0]] * n_groups)
    uav[:, 0] += np.repeat(np.arange(n_groups) * zone, 4)
    ring = around(enemy, 1.0, n=len(in_range_ids))
    for slot, i in enumerate(in_range_ids):
        uav[i] = ring[slot]
    return {"base": [10.0, 50.0], "uav_pos": uav.tolist(), "enemy_pos": list(enemy)}


def with_world(source, out, world: dict):
    """A copy of checkpoint ``source`` whose header says it trained in ``world`` (EnvParams overrides)."""
    meta, payload = checkpoint.read_header(source)
    meta["config"]["env"] = world
    head = json.dumps(meta, sort_keys=True).encode()
    out.write_bytes(checkpoint.MAGIC + struct.pack(">Q", len(head)) + head + payload)
    return out
