"""The environment as a program: determinism, jit/vmap equivalence, and ``reset_to``'s checks of a hand-built
layout. The wrappers' tests are in test_wrappers.py, the outcome rules of eqs (1)-(3) on hand-built episodes in
test_outcome.py, the swarm's grouping and attack-group switching of §3.2 in test_swarm.py."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt import ConfigError
from packhunt.core.scripted import get_policy

from env_helpers import ATOL, FAR_UAVS, RTOL, assert_trees_close, env_and_params, f32, jitted_step, take

BATCH = 8
N_STEPS = 100


# Every compiled program is built once per process and shared by the tests (compiling is the slow part on CPU):
# each env and its step (env_helpers.py), and one batched and one single rollout per scenario (below).
@functools.cache
def rollouts(scenario):
    """``(batched, single)`` random-policy rollouts of N_STEPS recording every output of every step.

    ``single(key, state, params)`` gives leaves ``[T, ...]``; ``batched(keys, states, params)`` maps
    over keys, states and params (every leaf ``[BATCH]``) and gives ``[BATCH, T, ...]``. Each is a
    Python loop over one jitted (policy + step): a step compiles faster than a scan of steps.
    """
    env, _ = env_and_params(scenario)
    policy = get_policy("random", env)

    def policy_step(key, state, params):
        k_act, k_step = jax.random.split(key)
        actions = policy(k_act, state, params)
        obs, nxt, rew, terminated, truncated, info = env.step(k_step, state, actions, params)
        record = dict(obs=obs, state=nxt, actions=actions, reward=rew, terminated=terminated, truncated=truncated)
        return nxt, dict(record, info=info)

    one_step, many_steps = jax.jit(policy_step), jax.jit(jax.vmap(policy_step))

    def loop(step_fn, step_keys, state, params, time_axis):
        records = []
        for key in np.asarray(step_keys):
            state, record = step_fn(key, state, params)
            records.append(record)
        return jax.tree_util.tree_map(lambda *xs: np.stack(xs, axis=time_axis), *jax.device_get(records))

    def single(key, state, params):
        return loop(one_step, jax.random.split(key, N_STEPS), state, params, 0)

    def batched(keys, states, params):
        step_keys = np.stack([np.asarray(jax.random.split(k, N_STEPS)) for k in np.asarray(keys)], axis=1)
        return loop(many_steps, step_keys, states, params, 1)

    return batched, single


@functools.cache
def batched_reset(scenario):
    env, _ = env_and_params(scenario)
    return jax.jit(jax.vmap(env.reset, in_axes=(0, None)))


def broadcast(params, n=BATCH):
    return jax.tree_util.tree_map(lambda x: jnp.full(n, x, jnp.float32), params)


def start_states(scenario, seed):
    _, params = env_and_params(scenario)
    keys = jax.random.split(jax.random.PRNGKey(seed), BATCH)
    return batched_reset(scenario)(keys, params)[1]


def leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


# Where a batched and a single run may differ. Positions, rewards and every discrete output agree
# to 1e-5 in both scenarios, and so does everything in the group scenario. In the swarm, the backup
# groups' PD error e (a few cm to metres) is a difference of coordinates of ~100 m, so a different
# float32 evaluation order (vmap vs not) changes it by an ulp of 100 m (~1e-5 m); eq. (20)
# multiplies its change by kd / T_s = 11, so their accelerations carry noise of ~2e-4 m/s^2, the
# velocities (and the observation's relative velocities) ~3e-5 m/s.
LOOSE = {"group": None, "swarm": {"uav_accel": 1e-3, "uav_vel": 1e-4, "['obs']": 1e-4, "pd_prev_error": 1e-4}}


# -- (a) determinism ---------------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["group", "swarm"])
@pytest.mark.slow
def test_same_key_same_trajectory(scenario):
    _, params = env_and_params(scenario)
    batched, _ = rollouts(scenario)
    keys = jax.random.split(jax.random.PRNGKey(7), BATCH)
    first = batched(keys, start_states(scenario, 7), broadcast(params))
    second = batched(keys, start_states(scenario, 7), broadcast(params))
    ref, got = leaves(first), leaves(second)
    assert len(ref) > 10 and len(got) == len(ref)
    for a, b in zip(ref, got):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert np.array_equal(a, b)
    # The trajectories really depend on the key (and differ within the batch).
    other = batched(jax.random.split(jax.random.PRNGKey(8), BATCH), start_states(scenario, 7), broadcast(params))
    assert not np.array_equal(first["actions"], other["actions"])
    assert not np.array_equal(first["state"].uav_pos, other["state"].uav_pos)
    assert not np.array_equal(first["state"].uav_pos[0], first["state"].uav_pos[1])
    # Random actions for 100 steps do move every UAV.
    moved = np.abs(first["state"].uav_pos[:, -1] - first["state"].uav_pos[:, 0]).max(axis=-1)
    assert np.all(moved > 0.05), moved


# -- (b) jit vs disable_jit ------------------------------------------------------------------------
def close_layout():
    """UAVs ~15 m from the enemy, so the heuristic approaches, watches and attacks within 50 steps."""
    return {
        "base": [10.0, 50.0],
        "uav_pos": [[55.0, 40.0], [52.0, 47.0], [53.0, 55.0], [56.0, 61.0]],
        "uav_vel": [[0.5, 0.0], [0.0, 0.5], [0.3, -0.3], [0.0, 0.0]],
        "enemy_pos": [70.0, 52.0],
        "enemy_vel": [-0.5, 0.2],
    }


@pytest.mark.slow
def test_jit_matches_disable_jit():
    env, params = env_and_params("group")
    policy = get_policy("heuristic", env)
    _, state0 = env.reset_to(close_layout(), params)
    key = jax.random.PRNGKey(3)
    n_steps = 50

    jit_step = jitted_step("group")
    jit_policy = jax.jit(policy)
    state, jitted, jit_actions = state0, [], []
    for _ in range(n_steps):
        actions = jit_policy(key, state, params)
        _, state, rew, *_ = jit_step(key, state, actions, params)
        jitted.append(tuple(map(np.asarray, (state.uav_pos, state.uav_vel, state.enemy_pos, rew))))
        jit_actions.append(np.asarray(actions))

    eager, eager_actions = [], []
    with jax.disable_jit():
        state = state0
        for _ in range(n_steps):
            actions = policy(key, state, params)
            _, state, rew, *_ = env.step(key, state, actions, params)
            eager.append(tuple(map(np.asarray, (state.uav_pos, state.uav_vel, state.enemy_pos, rew))))
            eager_actions.append(np.asarray(actions))

    np.testing.assert_array_equal(np.stack(jit_actions), np.stack(eager_actions))
    for t, (a, b) in enumerate(zip(jitted, eager)):
        for name, x, y in zip(("uav_pos", "uav_vel", "enemy_pos", "reward"), a, b):
            np.testing.assert_allclose(x, y, rtol=RTOL, atol=ATOL, err_msg=f"{name} at step {t + 1}")
    # The heuristic used more than one action over the run (approach, watch, ...).
    assert len(np.unique(np.stack(jit_actions))) >= 2


# -- (c) vmap over states ----------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["group", "swarm"])
@pytest.mark.slow
def test_vmap_batch_equals_single_runs(scenario):
    _, params = env_and_params(scenario)
    batched, single = rollouts(scenario)
    keys = jax.random.split(jax.random.PRNGKey(11), BATCH)
    states = start_states(scenario, 11)
    batch = jax.device_get(batched(keys, states, broadcast(params)))
    for i in range(BATCH):
        one = jax.device_get(single(keys[i], take(states, i), params))
        assert_trees_close(take(batch, i), one, loose=LOOSE[scenario])
    assert not np.allclose(batch["state"].uav_pos[0], batch["state"].uav_pos[1])


# -- (d) vmap over params ----------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["group", "swarm"])
@pytest.mark.slow
def test_vmap_over_params_equals_single_runs(scenario):
    """A batch over enemy_max_accel = [0.45, 0.6, 0.75, 0.9] (each value from two start states)."""
    env, params = env_and_params(scenario)
    batched, single = rollouts(scenario)
    values = np.array([0.45, 0.6, 0.75, 0.9] * 2, np.float32)
    keys = jnp.stack([jax.random.PRNGKey(5)] * 4 + [jax.random.PRNGKey(6)] * 4)
    starts = start_states(scenario, 5)
    states = jax.tree_util.tree_map(lambda x: jnp.concatenate([jnp.stack([x[0]] * 4), jnp.stack([x[1]] * 4)]), starts)
    batch = jax.device_get(batched(keys, states, broadcast(params).replace(enemy_max_accel=jnp.asarray(values))))
    for i, value in enumerate(values):
        one = jax.device_get(single(keys[i], take(states, i), f32(params.replace(enemy_max_accel=value))))
        assert_trees_close(take(batch, i), one, loose=LOOSE[scenario])
    # A stronger enemy goes faster: the distance it covers grows with a_max^enemy.
    for half in (slice(0, 4), slice(4, 8)):
        travelled = np.linalg.norm(batch["state"].enemy_pos[half, -1] - batch["state"].enemy_pos[half, 0], axis=-1)
        assert np.all(np.diff(travelled) > 0), travelled
    speeds = np.linalg.norm(batch["state"].enemy_vel, axis=-1).max(axis=1)
    assert np.all(speeds <= values / float(params.drag) * (1 + 1e-5))
    assert np.all(speeds[:4] > values[:4] / float(params.drag) * 0.5)


# -- (e) reset_to's checks ----------------------------------------------------------------------------
GOOD = {"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [60.0, 50.0]}


@pytest.mark.parametrize(
    "change, key",
    [
        ({"uav_pos": FAR_UAVS[:3]}, "uav_pos"),
        ({"uav_pos": FAR_UAVS + [[50.0, 50.0]]}, "uav_pos"),
        ({"uav_vel": [[0.0, 0.0]] * 3}, "uav_vel"),
        ({"uav_pos": FAR_UAVS[:2] + [[101.0, 50.0]] + FAR_UAVS[3:]}, "uav_pos[2]"),
        ({"uav_pos": [[-0.5, 10.0]] + FAR_UAVS[1:]}, "uav_pos[0]"),
        ({"enemy_pos": [60.0, 100.5]}, "enemy_pos"),
        ({"enemy_pos": [60.0, -1e-3]}, "enemy_pos"),
        ({"base": [-1.0, 50.0]}, "base"),
        ({"enemy_pos": [60.0, 50.0, 1.0]}, "enemy_pos"),
    ],
)
def test_reset_to_rejects_bad_layouts(change, key):
    env, params = env_and_params("group")
    with pytest.raises(ConfigError) as err:
        env.reset_to(dict(GOOD, **change), params)
    assert key in str(err.value)
    env.reset_to(GOOD, params)  # the unchanged layout is fine


def test_reset_to_swarm_needs_twelve_uavs():
    env, params = env_and_params("swarm")
    with pytest.raises(ConfigError, match="uav_pos"):
        env.reset_to(GOOD, params)
    with pytest.raises(ConfigError, match=r"uav_pos\[11\]"):
        env.reset_to(dict(GOOD, uav_pos=FAR_UAVS * 2 + [[20.0, 20.0]] * 3 + [[180.0, 20.0]]), params)
    # x = 150 is outside the group field but inside the swarm's 175 m.
    env.reset_to(dict(GOOD, uav_pos=FAR_UAVS * 2 + [[150.0, 20.0]] * 4), params)
