"""The environment as a program: determinism, jit/vmap equivalence, auto-reset, the wrapper base (equality,
forwarding, the one positive-integer check), hand-built episodes through ``reset_to``, the outcome rules of eqs
(1)-(3), and the swarm's attack-group switching of §3.2."""

from __future__ import annotations

import copy
import functools
import re
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt import AutoResetWrapper, ConfigError, Outcome, hold, stack
from packhunt.params import check_positive_int
from packhunt.sim import swarm
from packhunt.core.scripted import get_policy

RTOL = ATOL = 1e-5
BATCH = 8
N_STEPS = 100


def f32(params):
    """Every leaf a float32 scalar: one compilation serves default and modified params alike."""
    return jax.tree_util.tree_map(np.float32, params)


# Every compiled program is built once per process and shared by the tests (compiling is the
# slow part on CPU): the step of each env, and one batched and one single rollout per scenario.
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


# Where a batched and a single run may differ. Positions, rewards and every discrete output agree
# to 1e-5 in both scenarios, and so does everything in the group scenario. In the swarm, the backup
# groups' PD error e (a few cm to metres) is a difference of coordinates of ~100 m, so a different
# float32 evaluation order (vmap vs not) changes it by an ulp of 100 m (~1e-5 m); eq. (20)
# multiplies its change by kd / T_s = 11, so their accelerations carry noise of ~2e-4 m/s^2, the
# velocities (and the observation's relative velocities) ~3e-5 m/s.
LOOSE = {"group": None, "swarm": {"uav_accel": 1e-3, "uav_vel": 1e-4, "['obs']": 1e-4, "pd_prev_error": 1e-4}}


def step1(env, params, state, actions):
    key = (env.config.scenario, env.config.t_max, env.config.groups)
    return jax.device_get(jitted_step(*key)(jax.random.PRNGKey(0), state, jnp.asarray(actions, jnp.int32), params))


def void(env):
    return np.full(env.n_uavs, env.action_names.index("void"), np.int32)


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


# -- (e) AutoResetWrapper ----------------------------------------------------------------------------
@pytest.mark.slow
def test_auto_reset_wrapper():
    env, params = env_and_params("group", 2.0)
    assert env.max_steps == 10
    wrapped = AutoResetWrapper(env)
    n = 6
    policy = get_policy("random", env)
    wrapped_step = jax.jit(jax.vmap(wrapped.step, in_axes=(0, 0, 0, None)))
    plain_step, reset = jitted_step("group", 2.0), jitted_reset("group", 2.0)
    starts = [reset(k, params)[1] for k in jax.random.split(jax.random.PRNGKey(0), n)]
    state = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *starts)
    # Stagger the episodes so they end on different steps.
    state = state.replace(step=jnp.arange(n, dtype=jnp.int32))
    key = jax.random.PRNGKey(1)
    ended_at = {i: [] for i in range(n)}
    for it in range(14):
        key, sub = jax.random.split(key)
        keys = jax.random.split(sub, n)
        actions = jax.vmap(policy, in_axes=(0, 0, None))(keys, state, params)
        w_obs, w_state, w_rew, w_term, w_trunc, w_info = jax.device_get(wrapped_step(keys, state, actions, params))
        done = np.asarray(w_info["done"])
        np.testing.assert_array_equal(done, np.asarray(state.step) + 1 >= env.max_steps)
        for i in range(n):
            # What the plain env gives for this step, and what the wrapper resets to (env.reset
            # with the second half of its key split).
            plain = plain_step(keys[i], take(state, i), actions[i], params)
            p_obs, p_state, p_rew, p_term, p_trunc, _ = jax.device_get(plain)
            r_obs, r_state = jax.device_get(reset(jax.random.split(keys[i])[1], params))
            assert done[i] == (bool(p_term) or bool(p_trunc))
            np.testing.assert_allclose(w_info["final_obs"][i], p_obs, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(w_rew[i], p_rew, rtol=1e-6, atol=1e-6)
            assert w_term[i] == p_term and w_trunc[i] == p_trunc
            assert w_info["final_outcome"][i] == p_state.outcome == (Outcome.TIMEOUT if done[i] else Outcome.RUNNING)
            assert w_info["final_steps"][i] == p_state.step
            # At the timeout: truncated, not terminated.
            assert bool(w_trunc[i]) == done[i] and not bool(w_term[i])
            # The returned state: a fresh episode where done, the plain next state elsewhere.
            want_obs, want_state = (r_obs, r_state) if done[i] else (p_obs, p_state)
            assert int(w_state.step[i]) == (0 if done[i] else int(p_state.step))
            assert int(w_state.outcome[i]) == int(want_state.outcome)
            np.testing.assert_allclose(w_obs[i], want_obs, rtol=1e-6, atol=1e-6)
            assert_trees_close(take(w_state, i), want_state, rtol=1e-6, atol=1e-6)
            if done[i]:
                ended_at[i].append(it)
                assert np.all(w_state.uav_vel[i] == 0) and w_state.uav_pos[i][:, 0].max() < 30
        state = jax.tree_util.tree_map(jnp.asarray, w_state)
    # Episode i started at step i: it ends after 10 - i steps, then every 10 steps.
    for i in range(n):
        assert ended_at[i] == [it for it in range(14) if (it + 1 + i) % 10 == 0], (i, ended_at[i])


# -- (e2) the wrapper base -------------------------------------------------------------------------
def _wrappers(env):
    """Each wrapper type over ``env``, by name: ``{name: (make(setting), setting, another setting)}``."""
    return {"stack": (lambda n: stack(env, n), 2, 3), "hold": (lambda n: hold(env, n), 3, 2),
            "auto_reset": (lambda n: AutoResetWrapper(hold(env, n)), 3, 2)}


@pytest.mark.parametrize("name", ["stack", "hold", "auto_reset"])
def test_equal_wrappers_are_equal_and_share_one_compiled_program(name):
    """Wrappers of equal envs and settings are equal and hash alike (jit's static-argument cache keys on both);
    another setting, another type or another world is another wrapper."""
    make, setting, other = _wrappers(packhunt.make("group")[0])[name]
    twin = _wrappers(packhunt.make("group")[0])[name][0]  # a second core of an equal config
    assert make(setting) is not twin(setting) and make(setting) == twin(setting)
    assert hash(make(setting)) == hash(twin(setting))
    assert make(setting) != make(other) and make(setting) != _wrappers(packhunt.make("swarm")[0])[name][0](setting)
    assert len({make(setting), twin(setting), make(other)}) == 2
    traces = []
    f = jax.jit(lambda env, x: traces.append(env) or x + env.n_uavs, static_argnums=0)
    assert float(f(make(setting), 1.0)) == 5.0 and float(f(twin(setting), 1.0)) == 5.0 and len(traces) == 1
    f(make(other), 1.0)
    assert len(traces) == 2


def test_wrappers_of_one_fields_but_other_types_differ():
    env = packhunt.make("group")[0]
    assert AutoResetWrapper(env) != hold(env, 1) and AutoResetWrapper(env) != env
    assert AutoResetWrapper(hold(env, 2)) != hold(env, 2) and hold(stack(env, 2), 3) != hold(env, 3)


def test_the_base_forwards_static_facts_through_every_layer():
    """hold(stack(env, 2), 3) reads the core's static facts through two wrappers; each wrapper's own fields and
    properties are its own; private and unknown names are not forwarded."""
    for scenario, n_uavs in (("group", 4), ("swarm", 12)):
        env = packhunt.make(scenario)[0]
        held = hold(stack(env, 2), 3)
        wrapped = AutoResetWrapper(held)
        for w in (held, wrapped):
            assert (w.n_uavs, w.max_steps, w.n_groups, w.n_actions) == (n_uavs, env.max_steps, env.n_groups, env.n_actions)
            assert w.config is env.config and w.obs_size == 24 and w.obs_stack == 2 and w.decision_period == 3
        assert held.env == stack(env, 2) and held.env.env is env and wrapped.env is held
        assert not hasattr(held, "_frames") and not hasattr(held, "no_such_fact")
    assert repr(hold(stack(env, 2), 3)).startswith("HeldEnv(env=StackedEnv(env=")
    assert {type(w).fields[0] for w in (stack(env, 2), held, wrapped)} == {"env"}  # one name for the inner env
    assert copy.deepcopy(wrapped) == wrapped  # a copy starts without its fields: nothing recurses


@pytest.mark.parametrize("field", ["obs_stack", "decision_period"])
def test_one_positive_integer_check_names_its_field(field):
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match=re.escape(f"{field} = {bad!r} is out of range; allowed: an integer >= 1")):
            check_positive_int(field, bad)
    with pytest.raises(ConfigError, match=f"^{field} = 0 "):  # the wrappers name their own field
        (stack if field == "obs_stack" else hold)(packhunt.make("group")[0], 0)
    assert check_positive_int(field, 1) == 1 and type(check_positive_int(field, np.int64(3))) is int


# -- (f) hand-built episodes --------------------------------------------------------------------------
def around(center, radius, n=4):
    angles = np.arange(n) * 2 * np.pi / n
    return (np.asarray(center, float) + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)).tolist()


FAR_UAVS = [[80.0, 10.0], [85.0, 10.0], [90.0, 10.0], [95.0, 10.0]]


def test_four_uavs_in_range_succeed_after_the_step():
    env, params = env_and_params("group")
    enemy = [60.0, 50.0]
    obs, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": around(enemy, 1.0), "enemy_pos": enemy}, params)
    # At t = 0 nothing has been checked yet.
    assert int(state.outcome) == Outcome.RUNNING and int(state.step) == 0
    _, nxt, rew, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.SUCCESS == int(info["outcome"])
    assert bool(terminated) and not bool(truncated)
    assert int(info["uavs_in_range"]) == 4
    np.testing.assert_array_equal(info["reward_terms"]["suc"], 1.0)


def test_three_uavs_in_range_do_not_succeed():
    env, params = env_and_params("group")
    enemy = [60.0, 50.0]
    uavs = around(enemy, 1.0)
    uavs[3] = [60.0, 56.5]  # the fourth just outside 5 m (it can move 0.2 m in a step at most)
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": uavs, "enemy_pos": enemy}, params)
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.RUNNING
    assert not bool(terminated) and not bool(truncated)
    assert int(info["uavs_in_range"]) == 3


def test_outcome_is_checked_on_the_state_after_the_step():
    env, params = env_and_params("group")
    enemy = np.array([60.0, 50.0])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    vmax = float(params.max_speed)
    approach, retreat = env.action_names.index("approach"), env.action_names.index("retreat")
    # 5.1 m away, closing at v_max: in range only after the step.
    inbound = {
        "base": [10.0, 50.0],
        "uav_pos": (enemy + 5.1 * dirs).tolist(),
        "uav_vel": (-vmax * dirs).tolist(),
        "enemy_pos": enemy.tolist(),
    }
    _, state = env.reset_to(inbound, params)
    _, nxt, _, terminated, _, info = step1(env, params, state, np.full(4, approach))
    assert int(nxt.outcome) == Outcome.SUCCESS and bool(terminated)
    # 4.9 m away, leaving at v_max: in range only before the step.
    outbound = dict(inbound, uav_pos=(enemy + 4.9 * dirs).tolist(), uav_vel=(vmax * dirs).tolist())
    _, state = env.reset_to(outbound, params)
    _, nxt, _, terminated, _, info = step1(env, params, state, np.full(4, retreat))
    assert int(nxt.outcome) == Outcome.RUNNING and not bool(terminated)
    assert int(info["uavs_in_range"]) == 0


def test_enemy_near_base_is_exposed():
    env, params = env_and_params("group")
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [12.0, 50.0]}, params)
    assert int(state.outcome) == Outcome.RUNNING
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.EXPOSED
    assert bool(terminated) and not bool(truncated)
    np.testing.assert_array_equal(info["reward_terms"]["suc"], -1.0)
    # Just outside the detection range and held there (enemy at rest, 0.02 m of motion): still running.
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [15.5, 50.0]}, params)
    _, nxt, _, terminated, _, _ = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.RUNNING and not bool(terminated)


def test_success_wins_over_exposure_on_the_same_step():
    env, params = env_and_params("group")
    enemy = [12.0, 50.0]
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": around(enemy, 1.0), "enemy_pos": enemy}, params)
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.SUCCESS
    assert bool(terminated) and not bool(truncated)
    assert float(np.linalg.norm(np.asarray(nxt.enemy_pos) - np.asarray(nxt.base))) < float(params.detect_range)


def test_timeout_truncates():
    env, params = env_and_params("group", 2.0)
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [60.0, 90.0]}, params)
    step = jitted_step("group", 2.0)
    key = jax.random.PRNGKey(0)
    for t in range(1, env.max_steps + 1):
        _, state, _, terminated, truncated, info = step(key, state, jnp.asarray(void(env)), params)
        assert not bool(terminated)
        if t < env.max_steps:
            assert int(state.outcome) == Outcome.RUNNING and not bool(truncated), t
    assert int(state.step) == 10
    np.testing.assert_allclose(float(info["time"]), 2.0, rtol=1e-6)
    assert int(state.outcome) == Outcome.TIMEOUT
    assert bool(truncated) and not bool(terminated)
    np.testing.assert_array_equal(info["reward_terms"]["suc"], float(params.timeout_score))


def test_success_and_exposure_beat_the_timeout():
    env, params = env_and_params("group", 2.0)
    enemy = [60.0, 50.0]
    for layout, expected in (
        ({"base": [10.0, 50.0], "uav_pos": around(enemy, 1.0), "enemy_pos": enemy}, Outcome.SUCCESS),
        ({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [12.0, 50.0]}, Outcome.EXPOSED),
    ):
        _, state = env.reset_to(layout, params)
        state = state.replace(step=jnp.int32(env.max_steps - 1))
        _, nxt, _, terminated, truncated, _ = step1(env, params, state, void(env))
        assert int(nxt.outcome) == expected
        assert bool(terminated) and not bool(truncated)


# -- (g) reset_to's checks ----------------------------------------------------------------------------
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


# -- (h) swarm success across groups ------------------------------------------------------------------
def swarm_layout(enemy, in_range_ids, n_groups=3, zone=58.0):
    """4 UAVs a group: those in ``in_range_ids`` 1 m round the enemy, the rest on a line 20 m into
    their zone, far from it."""
    uav = np.array([[20.0, 20.0], [20.0, 40.0], [20.0, 60.0], [20.0, 80.0]] * n_groups)
    uav[:, 0] += np.repeat(np.arange(n_groups) * zone, 4)
    ring = around(enemy, 1.0, n=len(in_range_ids))
    for slot, i in enumerate(in_range_ids):
        uav[i] = ring[slot]
    return {"base": [10.0, 50.0], "uav_pos": uav.tolist(), "enemy_pos": list(enemy)}


def test_swarm_success_counts_uavs_of_two_groups():
    env, params = env_and_params("swarm")
    enemy = (100.0, 50.0)
    _, state = env.reset_to(swarm_layout(enemy, [0, 1, 4, 5]), params)
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(info["uavs_in_range"]) == 4
    assert int(nxt.outcome) == Outcome.SUCCESS and bool(terminated) and not bool(truncated)
    # Three, from two groups, are not enough.
    _, state = env.reset_to(swarm_layout(enemy, [0, 1, 4]), params)
    _, nxt, _, terminated, _, info = step1(env, params, state, void(env))
    assert int(info["uavs_in_range"]) == 3
    assert int(nxt.outcome) == Outcome.RUNNING and not bool(terminated)


def test_without_grouping_every_uav_acts_on_its_policy():
    # grouping=False (the ablation of §3.2): no backups. With the enemy at x = 100 m (zone 1 of the 175 m field),
    # group 0 (UAVs 0-3) is a backup under grouping, so UAV 0's action changes nothing; without grouping,
    # 'approach' instead of 'void' moves it: from rest, one step of a_max = 0.3 m/s^2 toward the enemy
    # (dt = 0.2 s) gives it the velocity 0.06 m/s along the unit vector to the enemy.
    layout = swarm_layout((100.0, 50.0), [])
    grouped, params = packhunt.make("swarm")
    direct, _ = packhunt.make("swarm", grouping=False)
    approach = void(grouped)
    approach[0] = grouped.action_names.index("approach")
    to_enemy = np.array([80.0, 30.0]) / np.hypot(80.0, 30.0)  # from UAV 0 at (20, 20) to the enemy
    for env in (grouped, direct):
        _, state = env.reset_to(layout, params)
        step = jax.jit(env.step)
        (_, a, _, _, _, info), (_, b, *_) = jax.device_get(
            [step(jax.random.PRNGKey(0), state, jnp.asarray(acts), params) for acts in (approach, void(env))])
        if env is grouped:
            assert bool(info["is_backup"][0])
            np.testing.assert_array_equal(a.uav_pos, b.uav_pos)
        else:
            assert not np.any(info["is_backup"])
            np.testing.assert_allclose(a.uav_vel[0], 0.06 * to_enemy, rtol=1e-5)
            np.testing.assert_allclose(b.uav_vel[0], 0.0, atol=1e-7)
    with pytest.raises(ConfigError, match="grouping"):
        packhunt.make("swarm", grouping="no")


# -- (i) swarm attack-group switching -----------------------------------------------------------------
def zone_edges(params, n_groups):
    """Zone edges as swarm.attack_group defines them: the float32 products L * (g / G)."""
    frac = [np.float32(g) / np.float32(n_groups) for g in range(n_groups)]
    return [np.float32(np.float32(params.field_length) * f) for f in frac]


def exact_zone(x, length, n_groups):
    """§3.2 / swarm.attack_group: zone g is [edge_g, edge_{g+1}) with the float32 edges, clamped."""
    edges = zone_edges(SimpleNamespace(field_length=length), n_groups)[1:]
    return int(sum(np.float32(x) >= e for e in edges))


def ulps(x, n):
    """The float32 n ulps above (n > 0) or below (n < 0) x."""
    x = np.float32(x)
    for _ in range(abs(n)):
        x = np.nextafter(x, np.float32(np.inf if n > 0 else -np.inf))
    return x


def edge_cases(length, n_groups):
    """x on, and 1-2 float32 ulps either side of, every zone edge; and the field's ends."""
    length = np.float32(length)
    xs = [np.float32(0.0), ulps(0.0, 1), length, ulps(length, -1)]
    for edge in zone_edges(SimpleNamespace(field_length=length), n_groups)[1:]:
        xs += [ulps(edge, n) for n in (-2, -1, 0, 1, 2)]
    return xs


@pytest.mark.parametrize(
    "groups, length",
    [
        (3, None),  # the paper's swarm: L = 175 m, edges 58.33.. and 116.66.. (not representable)
        (3, 150.0),  # edges 50 and 100, exactly representable
        (2, 120.0),  # the edge 60, exactly representable
    ],
)
def test_swarm_attack_group_at_zone_edges(groups, length):
    env, params = env_and_params("swarm", groups=groups)
    if length is not None:
        params = f32(params.replace(field_length=length))
    length = float(params.field_length)
    zone = length / groups
    for x in edge_cases(length, groups):
        expected = exact_zone(x, length, groups)
        layout = swarm_layout((float(x), 30.0), [], n_groups=groups, zone=zone - 1.0)
        _, state = env.reset_to(layout, params)
        assert np.float32(state.enemy_pos[0]) == x
        _, _, _, _, _, info = step1(env, params, state, void(env))
        got = int(info["attack_group"])
        assert got == expected, f"L = {length}, G = {groups}, enemy x = {float(x)!r}: attack group {got}, expected {expected}"
        np.testing.assert_array_equal(info["is_backup"], np.repeat(np.arange(groups) != expected, 4))


@pytest.mark.parametrize("groups, length", [(3, 175.0), (3, 150.0), (2, 120.0)])
def test_swarm_attack_group_does_not_depend_on_compilation(groups, length):
    """swarm.attack_group at and around every edge: op by op, jitted, and jitted over a batch
    (as in a vmapped rollout) all give the zone of the float32 edges."""
    xs = edge_cases(length, groups)
    expected = [exact_zone(x, length, groups) for x in xs]
    scalar = jax.jit(swarm.attack_group, static_argnums=2)
    batched = jax.jit(jax.vmap(swarm.attack_group, in_axes=(0, None, None)), static_argnums=2)
    got = {
        "jit": [int(scalar(jnp.float32(x), np.float32(length), groups)) for x in xs],
        "jit(vmap)": np.asarray(batched(jnp.asarray(np.array(xs)), np.float32(length), groups)).tolist(),
    }
    with jax.disable_jit():
        got["no jit"] = [int(swarm.attack_group(jnp.float32(x), np.float32(length), groups)) for x in xs]
    bad = [
        f"{how}: enemy x = {float(x)!r} -> zone {z}, expected {e}"
        for how, zones in got.items()
        for x, z, e in zip(xs, zones, expected)
        if z != e
    ]
    assert not bad, f"L = {length}, G = {groups}: " + "; ".join(bad)


def test_swarm_attack_group_uses_the_state_before_the_step():
    env, params = env_and_params("swarm")
    edge = zone_edges(params, env.n_groups)[1]
    assert exact_zone(np.nextafter(edge, np.float32(0)), params.field_length, env.n_groups) == 0
    layout = swarm_layout((float(np.nextafter(edge, np.float32(0))), 30.0), [])
    layout["enemy_vel"] = [float(params.enemy_max_speed), 0.0]
    _, state = env.reset_to(layout, params)
    _, nxt, _, _, _, info = step1(env, params, state, void(env))
    assert int(info["attack_group"]) == 0
    assert float(nxt.enemy_pos[0]) > edge  # it crossed into zone 1 during the step
    _, _, _, _, _, info = step1(env, params, nxt, void(env))
    assert int(info["attack_group"]) == 1


def expected_pd(state, group, params, dt):
    """Eqs (17)-(20) by hand for one backup group: its acceleration [2] and error e."""
    pos = np.asarray(state.uav_pos, np.float64)[4 * group : 4 * group + 4]
    center = pos.mean(axis=0)
    base, enemy = np.asarray(state.base, np.float64), np.asarray(state.enemy_pos, np.float64)
    target_y = base[1] + (enemy[1] - base[1]) / (enemy[0] - base[0]) * (center[0] - base[0])
    target_y = np.clip(target_y, 0.0, float(params.field_width))
    error = abs(target_y - center[1])
    rate = (error - float(state.pd_prev_error[group])) / dt if bool(state.was_backup[group]) else 0.0
    gain = float(params.pd_kp) * error + float(params.pd_kd) * rate
    gain = np.clip(gain, -float(params.max_accel), float(params.max_accel))
    return np.array([0.0, gain * np.sign(target_y - center[1])]), error


def test_swarm_group_leaving_the_attack_role_is_pd_driven_and_returns():
    env, params = env_and_params("swarm")
    dt = env.config.dt
    edges = zone_edges(params, env.n_groups)
    approach = env.action_names.index("approach")
    actions = np.full(env.n_uavs, approach)
    step = jitted_step("swarm")
    key = jax.random.PRNGKey(0)

    def go(state):
        out = jax.device_get(step(key, state, jnp.asarray(actions, jnp.int32), params))
        return out[1], out[5]

    def assert_attacks(state, info, group):
        sl = slice(4 * group, 4 * group + 4)
        assert not np.any(info["is_backup"][sl])
        pos = np.asarray(state.uav_pos, np.float64)[sl]
        rel = np.asarray(state.enemy_pos, np.float64) - pos
        want = float(params.max_accel) * rel / np.linalg.norm(rel, axis=-1, keepdims=True)
        np.testing.assert_allclose(info["uav_accel"][sl], want, rtol=1e-4, atol=1e-6)

    def assert_backup(state, info, group):
        sl = slice(4 * group, 4 * group + 4)
        assert np.all(info["is_backup"][sl])
        want, _ = expected_pd(state, group, params, dt)
        np.testing.assert_allclose(info["uav_accel"][sl], np.tile(want, (4, 1)), rtol=1e-4, atol=1e-4)

    # Group 1's zone holds the enemy; group 2's centre sits 0.05 m below the base-enemy line so
    # its PD command is not saturated (kp e = 0.125 < a_max = 0.3).
    enemy = np.array([90.0, 70.0])
    layout = swarm_layout(tuple(enemy), [])
    uav = np.asarray(layout["uav_pos"])
    line_y = 50.0 + (enemy[1] - 50.0) / (enemy[0] - 10.0) * (uav[8:12, 0].mean() - 10.0)
    uav[8:12, 1] = line_y - 0.05 + np.array([-15.0, -5.0, 5.0, 15.0])
    _, state = env.reset_to(dict(layout, uav_pos=uav.tolist()), params)

    s0 = state
    state, info = go(s0)
    assert int(info["attack_group"]) == 1
    assert_attacks(s0, info, 1)
    assert_backup(s0, info, 0)
    assert_backup(s0, info, 2)
    _, e2 = expected_pd(s0, 2, params, dt)
    assert 0.01 < float(params.pd_kp) * e2 < float(params.max_accel)  # group 2 unsaturated indeed
    np.testing.assert_array_equal(state.was_backup, [True, False, True])

    # The enemy moves into zone 2: group 1 stops attacking and is PD-driven (first backup step:
    # no D term), group 2 attacks.
    s1 = state.replace(enemy_pos=jnp.asarray([float(edges[2]) + 20.0, 60.0], jnp.float32))
    state, info = go(s1)
    assert int(info["attack_group"]) == 2
    assert_backup(s1, info, 1)
    assert not bool(s1.was_backup[1])
    assert_attacks(s1, info, 2)
    np.testing.assert_array_equal(state.was_backup, [True, True, False])

    # Still in zone 2: group 1's PD now has its D term (e_prev from the last step).
    s2 = state
    state, info = go(s2)
    assert int(info["attack_group"]) == 2
    assert bool(s2.was_backup[1])
    assert_backup(s2, info, 1)

    # The enemy comes back to zone 1: group 1 attacks again, group 2 is a backup again.
    s3 = state.replace(enemy_pos=jnp.asarray([90.0, 70.0], jnp.float32))
    state, info = go(s3)
    assert int(info["attack_group"]) == 1
    assert_attacks(s3, info, 1)
    assert_backup(s3, info, 2)
    assert_backup(s3, info, 0)
    np.testing.assert_array_equal(state.was_backup, [True, False, True])
