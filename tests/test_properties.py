"""Property tests of one ``env.step`` over arbitrary and degenerate states.

Every state is built by hand (``EnvState(...)``), including the degenerate geometry the
simulator has to survive: coincident UAVs, a UAV exactly on the enemy, the enemy exactly at the
base's x or on the base itself, bodies at rest or at exactly v_max (ours and the enemy's), bodies
at the field's corners and edges moving outward, the enemy on a zone edge; both scenarios
(``group`` and ``swarm`` with 3 groups), both action spaces, arbitrary action ids (out-of-range
ones included) and arbitrary PD memory (``pd_prev_error``, ``was_backup``).

After one step nothing may be NaN/inf, the applied accelerations and the speeds respect their
limits, every body is inside the field and the reward respects the bound of eq. (48).

The jitted step of each (scenario, action space) is built once at module level; every input has
a fixed shape and dtype (params are float32 scalars), so nothing recompiles inside a property.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import packhunt
from packhunt.params import EnvParams, validate_params
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState

COMBOS = [("group", "bio"), ("group", "original"), ("swarm", "bio"), ("swarm", "original")]
COMBO_IDS = [f"{s}-{a}" for s, a in COMBOS]
KEY = jax.random.PRNGKey(0)
TOL = 1e-5
TERM_RANGES = {"suc": (-1.0, 1.0), "dis": (0.0, 1.0), "encircle": (-1.0, 1.0), "base": (-1.0, 0.0), "time": (0.0, 1.0)}
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def f32_params(params: EnvParams) -> EnvParams:
    """Every leaf as a float32 scalar, so default and random params share one compilation."""
    return jax.tree_util.tree_map(lambda x: np.float32(x), params)


def _build():
    envs = {}
    for scenario, space in COMBOS:
        env, params = packhunt.make(scenario, groups=3 if scenario == "swarm" else None, action_space=space)
        envs[(scenario, space)] = (env, f32_params(params), jax.jit(env.step))
    return envs


ENVS = _build()  # jax.jit compiles on the first call, once per (scenario, action space) and process.


def env_of(combo):
    return ENVS[combo][0]


def params_of(combo):
    return ENVS[combo][1]


# -- the invariants -------------------------------------------------------------------------------
def make_env_state(uav_pos, uav_vel, enemy_pos, enemy_vel, base, step=0, pd_prev_error=None, was_backup=None):
    uav_pos = np.asarray(uav_pos, np.float32)
    n_groups = uav_pos.shape[0] // 4
    pd_prev_error = np.zeros(n_groups) if pd_prev_error is None else pd_prev_error
    was_backup = np.zeros(n_groups, bool) if was_backup is None else was_backup
    return EnvState(
        uav_pos=uav_pos,
        uav_vel=np.asarray(uav_vel, np.float32),
        enemy_pos=np.asarray(enemy_pos, np.float32),
        enemy_vel=np.asarray(enemy_vel, np.float32),
        base=np.asarray(base, np.float32),
        step=np.int32(step),
        pd_prev_error=np.asarray(pd_prev_error, np.float32),
        was_backup=np.asarray(was_backup, bool),
        outcome=np.int32(Outcome.RUNNING),
    )


def _norms(x):
    return np.linalg.norm(np.asarray(x, np.float64), axis=-1)


def step_and_check(combo, state: EnvState, actions, params: EnvParams | None = None):
    """One jitted step from ``state``; asserts every invariant and returns the step's outputs."""
    env, default, step_fn = ENVS[combo]
    params = default if params is None else params
    actions = np.asarray(actions, np.int32)
    assert actions.shape == (env.n_uavs,)
    out = jax.device_get(step_fn(KEY, state, actions, params))
    obs, nxt, rew, terminated, truncated, info = out

    # No NaN / inf anywhere in the next state, the observation, the reward or the info.
    for path, leaf in jax.tree_util.tree_leaves_with_path((nxt, obs, rew, info)):
        arr = np.asarray(leaf)
        if np.issubdtype(arr.dtype, np.inexact):
            assert np.all(np.isfinite(arr)), f"non-finite value at {jax.tree_util.keystr(path)}: {arr}"

    p = {f.name: float(getattr(params, f.name)) for f in dataclasses.fields(params)}
    k, g = env.n_uavs, env.n_groups
    assert obs.shape == (k, env.obs_size) and rew.shape == (k,)

    # Applied accelerations (eqs 5, 8, 11, 20).
    assert np.all(_norms(info["uav_accel"]) <= p["max_accel"] * (1 + TOL)), _norms(info["uav_accel"])
    assert _norms(info["enemy_accel"]) <= p["enemy_max_accel"] * (1 + TOL), _norms(info["enemy_accel"])

    # Speeds (eqs 6, 9).
    vmax, vmax_e = p["max_accel"] / p["drag"], p["enemy_max_accel"] / p["drag"]
    assert np.all(_norms(nxt.uav_vel) <= vmax * (1 + TOL)), (_norms(nxt.uav_vel), vmax)
    assert _norms(nxt.enemy_vel) <= vmax_e * (1 + TOL), (_norms(nxt.enemy_vel), vmax_e)

    # Every body inside [0, L] x [0, W].
    length, width = np.float32(p["field_length"]), np.float32(p["field_width"])
    for name, pos in (("uav_pos", nxt.uav_pos), ("enemy_pos", nxt.enemy_pos)):
        pos = np.asarray(pos).reshape(-1, 2)
        assert np.all(pos >= 0) and np.all(pos[:, 0] <= length) and np.all(pos[:, 1] <= width), (name, pos)

    # Eq. (48): every term in its range, so |r| <= sum |w| (score_time <= 1 before t_max).
    for name, (lo, hi) in TERM_RANGES.items():
        term = np.asarray(info["reward_terms"][name])
        assert np.all(term >= lo - TOL) and np.all(term <= hi + TOL), (name, term)
    bound = sum(abs(p[w]) for w in ("weight_suc", "weight_dis", "weight_encircle", "weight_base", "weight_time"))
    assert np.all(np.abs(rew) <= bound * (1 + TOL)), (rew, bound)
    terms = info["reward_terms"]
    weighted = sum(p[f"weight_{n}"] * np.asarray(terms[n], np.float64) for n in TERM_RANGES)
    np.testing.assert_allclose(rew, weighted, rtol=1e-5, atol=1e-4)

    # Bookkeeping that must hold on every step.
    assert int(nxt.step) == int(state.step) + 1
    np.testing.assert_array_equal(nxt.base, state.base)
    result = int(nxt.outcome)
    assert result in {o.value for o in Outcome}
    assert int(info["outcome"]) == result
    assert bool(terminated) == (result in (Outcome.SUCCESS, Outcome.EXPOSED))
    assert bool(truncated) == (result == Outcome.TIMEOUT)
    attacker = int(info["attack_group"])
    assert 0 <= attacker < g
    expected_backup = np.arange(g) != attacker
    np.testing.assert_array_equal(nxt.was_backup, expected_backup)
    np.testing.assert_array_equal(info["is_backup"], np.repeat(expected_backup, 4))
    assert np.all(np.asarray(nxt.pd_prev_error) >= 0)
    assert 0 <= int(info["uavs_in_range"]) <= k
    return out


# -- strategies -------------------------------------------------------------------------------------
def _f32(x: float) -> float:
    return float(np.float32(x))


# Fractions of the field: the walls (0, 1), the middle, and a hair inside a wall are all common.
UNIT = st.one_of(st.sampled_from([0.0, 1.0, 0.5, 1.0 - 2.0**-20, 2.0**-20]), st.floats(0.0, 1.0))
# Fractions of v_max: at rest and exactly at the limit are common.
SPEED = st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1.0))
AXES = [0.0, math.pi / 2, math.pi, 3 * math.pi / 2]
ANGLE = st.one_of(st.sampled_from(AXES + [math.pi / 4, 5 * math.pi / 4]), st.floats(0.0, 2 * math.pi))


def _points(draw, n, length, width):
    """``[n, 2]`` float32 points of the field ``[0, L] x [0, W]``: corners and edges mixed in."""
    unit = draw(hnp.arrays(np.float64, (n, 2), elements=UNIT))
    size = np.array([length, width], np.float32)
    return np.minimum((unit * size).astype(np.float32), size)


def _velocities(draw, n, vmax):
    """``[n, 2]`` velocities of norm in [0, vmax]: exactly 0 and exactly vmax (along an axis) mixed in."""
    speed = draw(hnp.arrays(np.float64, (n,), elements=SPEED)) * vmax
    angle = draw(hnp.arrays(np.float64, (n,), elements=ANGLE))
    vel = np.stack([speed * np.cos(angle), speed * np.sin(angle)], axis=-1)
    for i, axis in enumerate(AXES):  # exact axis vectors: |v| = vmax to the bit
        on = angle == axis
        vel[on] = speed[on, None] * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]][i])
    return vel.astype(np.float32)


@st.composite
def states(draw, combo, params: EnvParams | None = None):
    """``(state, actions)`` for ``combo``: arbitrary values with the degenerate cases mixed in."""
    env = env_of(combo)
    params = params_of(combo) if params is None else params
    k, g, n_actions = env.n_uavs, env.n_groups, env.n_actions
    length, width = _f32(params.field_length), _f32(params.field_width)
    vmax = float(np.float32(params.max_accel) / np.float32(params.drag))
    vmax_e = float(np.float32(params.enemy_max_accel) / np.float32(params.drag))

    if draw(st.booleans()):
        base = np.array([params.base_x, params.base_y], np.float32)
    else:
        base = _points(draw, 1, length, width)[0]
    enemy = _points(draw, 1, length, width)[0]
    enemy_mode = draw(st.sampled_from(["free", "base_x", "base", "zone_edge"]))
    if enemy_mode == "base_x":
        enemy[0] = base[0]
    elif enemy_mode == "base":
        enemy = base.copy()
    elif enemy_mode == "zone_edge":
        edge = np.float32(draw(st.integers(0, g))) * (np.float32(length) / np.float32(g))
        edge = draw(st.sampled_from([edge, np.nextafter(edge, np.float32(0))]))
        enemy[0] = min(edge, np.float32(length))

    uav = _points(draw, k, length, width)
    coincide = draw(st.sampled_from(["none", "pair", "group", "all"]))
    if coincide == "pair":
        i, j = draw(st.integers(0, k - 1)), draw(st.integers(0, k - 1))
        uav[j] = uav[i]
    elif coincide == "group":
        gi = draw(st.integers(0, g - 1))
        uav[4 * gi : 4 * gi + 4] = uav[4 * gi]
    elif coincide == "all":
        uav[:] = uav[0]
    on_enemy = draw(st.sampled_from(["none", "one", "group"]))
    if on_enemy == "one":
        uav[draw(st.integers(0, k - 1))] = enemy
    elif on_enemy == "group":
        gi = draw(st.integers(0, g - 1))
        uav[4 * gi : 4 * gi + 4] = enemy

    uav_vel = _velocities(draw, k, vmax)
    if draw(st.booleans()):  # coincident UAVs with the same velocity too
        uav_vel[:] = uav_vel[0]
    enemy_vel = _velocities(draw, 1, vmax_e)[0]

    diag = _f32(math.hypot(length, width))
    pd_error = st.one_of(st.sampled_from([0.0, diag, 1e6]), st.floats(0.0, 1e6))
    pd_prev = draw(hnp.arrays(np.float64, (g,), elements=pd_error))
    was_backup = draw(hnp.arrays(np.bool_, (g,)))
    step = draw(st.one_of(st.sampled_from([0, env.max_steps - 1]), st.integers(0, env.max_steps - 1)))

    action = st.one_of(
        st.integers(0, n_actions - 1),
        st.sampled_from([-1, n_actions, INT32_MIN, INT32_MAX]),
        st.integers(INT32_MIN, INT32_MAX),
    )
    if draw(st.booleans()):
        actions = np.full(k, draw(action), np.int32)
    else:
        actions = draw(hnp.arrays(np.int32, (k,), elements=action))
    state = make_env_state(uav, uav_vel, enemy, enemy_vel, base, step, pd_prev, was_backup)
    return state, actions


@st.composite
def random_params(draw):
    """EnvParams with enemy_max_accel in [0.05, 2], drag in [0.05, 1], max_accel in [0.05, 1]."""

    def in_range(lo, hi):
        return st.one_of(st.sampled_from([lo, hi]), st.floats(lo, hi))

    params = EnvParams(
        enemy_max_accel=draw(in_range(0.05, 2.0)), drag=draw(in_range(0.05, 1.0)), max_accel=draw(in_range(0.05, 1.0))
    )
    return validate_params(params)


SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# -- properties ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("combo", COMBOS, ids=COMBO_IDS)
@settings(max_examples=80, **SETTINGS)
@given(data=st.data())
def test_step_invariants(combo, data):
    state, actions = data.draw(states(combo), label="state, actions")
    step_and_check(combo, state, actions)


@settings(max_examples=100, **SETTINGS)
@given(combo=st.sampled_from(COMBOS), params=random_params(), data=st.data())
def test_step_invariants_random_params(combo, params, data):
    # The field and everything else come from the scenario's defaults.
    params = f32_params(params.replace(field_length=float(params_of(combo).field_length)))
    state, actions = data.draw(states(combo, params), label="state, actions")
    step_and_check(combo, state, actions, params)


# -- the degenerate states, explicitly --------------------------------------------------------------
def _geometry(combo, params):
    env = env_of(combo)
    length, width = _f32(params.field_length), _f32(params.field_width)
    vmax = float(np.float32(params.max_accel) / np.float32(params.drag))
    vmax_e = float(np.float32(params.enemy_max_accel) / np.float32(params.drag))
    base = np.array([params.base_x, params.base_y], np.float64)
    # A generic spread of the UAVs: 4 per group on a vertical line inside each zone.
    zone = length / env.n_groups
    xs = np.repeat(np.arange(env.n_groups) * zone + 0.4 * zone, 4)
    ys = np.tile([20.0, 40.0, 60.0, 80.0], env.n_groups) * width / 100.0
    spread = np.stack([xs, ys], axis=-1)
    return env, length, width, vmax, vmax_e, base, spread


def _zeros(k):
    return np.zeros((k, 2))


def coincident_uavs(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    uav = np.tile([[length / 2, width / 2]], (env.n_uavs, 1))
    return make_env_state(uav, _zeros(env.n_uavs), [0.8 * length, 0.5 * width], [0, 0], base)


def coincident_pairs_at_vmax(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    uav = spread.copy()
    uav[1::2] = uav[0::2]  # UAV 2i+1 on UAV 2i
    vel = np.tile([[0.0, vmax]], (env.n_uavs, 1))
    return make_env_state(uav, vel, [0.8 * length, 0.3 * width], [-vmax_e, 0.0], base)


def uav_on_enemy(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    enemy = spread[1].copy()
    uav = spread.copy()
    uav[1] = enemy
    return make_env_state(uav, _zeros(env.n_uavs), enemy, [0, 0], base)


def group_on_enemy_at_vmax(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    enemy = np.array([0.7 * length, 0.5 * width])
    uav = spread.copy()
    uav[:4] = enemy
    vel = np.tile([[vmax, 0.0]], (env.n_uavs, 1))
    return make_env_state(uav, vel, enemy, [vmax_e, 0.0], base)


def enemy_at_base_x(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    return make_env_state(spread, _zeros(env.n_uavs), [base[0], 0.8 * width], [0.0, -vmax_e], base)


def enemy_at_base(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    return make_env_state(spread, _zeros(env.n_uavs), base, [0, 0], base)


def everything_at_base(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    uav = np.tile(base, (env.n_uavs, 1))
    return make_env_state(uav, _zeros(env.n_uavs), base, [0, 0], base)


def zero_speed(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    return make_env_state(spread, _zeros(env.n_uavs), [0.9 * length, 0.5 * width], [0, 0], base)


def max_speed(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    vel = vmax * np.tile(dirs, (env.n_groups, 1))
    return make_env_state(spread, vel, [0.9 * length, 0.5 * width], [0.0, vmax_e], base)


def corners_outward(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    corners = np.array([[0.0, 0.0], [length, 0.0], [0.0, width], [length, width]])
    outward = np.array([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]]) / math.sqrt(2.0)
    uav = np.tile(corners, (env.n_groups, 1))
    vel = vmax * np.tile(outward, (env.n_groups, 1))
    return make_env_state(uav, vel, [length, width], vmax_e * outward[3], [0.0, 0.0])


def edges_outward(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    mids = np.array([[0.0, width / 2], [length, width / 2], [length / 2, 0.0], [length / 2, width]])
    outward = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    uav = np.tile(mids, (env.n_groups, 1))
    vel = vmax * np.tile(outward, (env.n_groups, 1))
    return make_env_state(uav, vel, [length, width / 2], [vmax_e, 0.0], [0.0, width / 2])


def enemy_on_far_corner_with_all(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    corner = np.array([length, width])
    uav = np.tile(corner, (env.n_uavs, 1))
    vel = np.tile([[vmax, 0.0]], (env.n_uavs, 1))
    return make_env_state(uav, vel, corner, [0.0, vmax_e], corner)


def enemy_on_zone_edge(combo, params):
    env, length, width, vmax, vmax_e, base, spread = _geometry(combo, params)
    zone = np.float32(length) / np.float32(env.n_groups)
    x = float(np.float32(min(env.n_groups - 1, 1)) * zone)  # x = L/G for the swarm, 0 for a group
    return make_env_state(spread, _zeros(env.n_uavs), [x, 0.5 * width], [vmax_e, 0.0], base)


DEGENERATE = {
    f.__name__: f
    for f in (
        coincident_uavs,
        coincident_pairs_at_vmax,
        uav_on_enemy,
        group_on_enemy_at_vmax,
        enemy_at_base_x,
        enemy_at_base,
        everything_at_base,
        zero_speed,
        max_speed,
        corners_outward,
        edges_outward,
        enemy_on_far_corner_with_all,
        enemy_on_zone_edge,
    )
}


def action_variants(env):
    """Every action for all UAVs, out-of-range ids, and a mixture."""
    k, n = env.n_uavs, env.n_actions
    out = [np.full(k, a, np.int32) for a in range(n)]
    out += [np.full(k, a, np.int32) for a in (-1, n, INT32_MIN, INT32_MAX)]
    out.append(np.arange(k, dtype=np.int32) % n)
    return out


@pytest.mark.parametrize("name", sorted(DEGENERATE))
@pytest.mark.parametrize("combo", COMBOS, ids=COMBO_IDS)
def test_degenerate_states(combo, name):
    env = env_of(combo)
    g = env.n_groups
    for pd_prev, was_backup in ((0.0, False), (250.0, True), (1e6, True)):
        state = DEGENERATE[name](combo, params_of(combo)).replace(
            pd_prev_error=np.full(g, pd_prev, np.float32), was_backup=np.full(g, was_backup)
        )
        for actions in action_variants(env):
            step_and_check(combo, state, actions)


@pytest.mark.parametrize("combo", COMBOS, ids=COMBO_IDS)
def test_degenerate_outcomes(combo):
    """The degenerate states end the way the geometry says they must."""
    env = env_of(combo)
    void = np.full(env.n_uavs, env.n_actions - 1, np.int32)
    params = params_of(combo)
    # The enemy on the base, our UAVs far: exposed (eq 2).
    out = step_and_check(combo, enemy_at_base(combo, params), void)
    assert int(out[1].outcome) == Outcome.EXPOSED
    # A whole group on the enemy: success (eq 1).
    out = step_and_check(combo, group_on_enemy_at_vmax(combo, params), void)
    assert int(out[1].outcome) == Outcome.SUCCESS
    # Everything on the base: both at once, success wins.
    out = step_and_check(combo, everything_at_base(combo, params), void)
    assert int(out[1].outcome) == Outcome.SUCCESS
    # Bodies at the walls moving outward stay on the wall with no outward velocity.
    for build in (corners_outward, edges_outward):
        state = build(combo, params)
        out = step_and_check(combo, state, void)
        np.testing.assert_array_equal(out[1].uav_pos, state.uav_pos)
        np.testing.assert_array_equal(out[1].enemy_pos, state.enemy_pos)
        far_walls = np.array([params.field_length, params.field_width], np.float32)
        on_wall = (state.uav_pos == 0) | (state.uav_pos == far_walls)
        assert np.all(out[1].uav_vel[on_wall] == 0)


def _accel_by_action(combo, ids):
    env = env_of(combo)
    state = max_speed(combo, params_of(combo))
    accel = {a: step_and_check(combo, state, np.full(env.n_uavs, a, np.int32))[5]["uav_accel"] for a in ids}
    n = env.n_actions
    assert not np.array_equal(accel[0], accel[n - 1])  # the first and the last action differ here
    return accel


# actions.controls: "Ids outside the space are clamped to it".
@pytest.mark.parametrize("combo", COMBOS, ids=COMBO_IDS)
def test_action_ids_above_the_space_act_as_the_last(combo):
    n = env_of(combo).n_actions
    accel = _accel_by_action(combo, (0, n - 1, n, n + 7, INT32_MAX))
    for big in (n, n + 7, INT32_MAX):
        np.testing.assert_array_equal(accel[big], accel[n - 1], err_msg=f"action id {big}")


@pytest.mark.parametrize("combo", COMBOS, ids=COMBO_IDS)
def test_negative_action_ids_act_as_the_first(combo):
    n = env_of(combo).n_actions
    accel = _accel_by_action(combo, (0, n - 1, -1, -2, -n, -n - 1, INT32_MIN))
    for small in (INT32_MIN, -n - 1, -n, -2, -1):
        np.testing.assert_array_equal(accel[small], accel[0], err_msg=f"action id {small}")


EXTREME_PARAMS = [
    dict(enemy_max_accel=2.0, drag=0.05, max_accel=0.05),
    dict(enemy_max_accel=0.05, drag=1.0, max_accel=1.0),
    dict(enemy_max_accel=2.0, drag=0.05, max_accel=1.0),
    dict(enemy_max_accel=0.05, drag=0.05, max_accel=0.05),
]


@pytest.mark.parametrize("extreme", range(len(EXTREME_PARAMS)))
@pytest.mark.parametrize("combo", COMBOS, ids=COMBO_IDS)
def test_degenerate_states_extreme_params(combo, extreme):
    """Every degenerate layout at the corners of the random-params box (v_max up to 20, 40 m/s)."""
    env = env_of(combo)
    params = f32_params(params_of(combo).replace(**EXTREME_PARAMS[extreme]))
    for name in sorted(DEGENERATE):
        state = DEGENERATE[name](combo, params).replace(
            pd_prev_error=np.full(env.n_groups, 1e3, np.float32), was_backup=np.ones(env.n_groups, bool)
        )
        for actions in action_variants(env):
            step_and_check(combo, state, actions, params)
