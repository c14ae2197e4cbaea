"""The core's wrappers (packhunt.core.env): the base every wrapper shares (equality and hashing, so equal wrappers
share one compiled program; the forwarding of static facts; the one positive-integer check) and AutoResetWrapper.
``stack`` and ``hold`` have their own files, test_stack.py and test_hold.py."""

from __future__ import annotations

import copy
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt import AutoResetWrapper, ConfigError, Outcome, hold, stack
from packhunt.core.scripted import get_policy
from packhunt.params import check_positive_int

from env_helpers import assert_trees_close, env_and_params, jitted_reset, jitted_step, take


# -- AutoResetWrapper ----------------------------------------------------------------------------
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


# -- the wrapper base -------------------------------------------------------------------------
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
