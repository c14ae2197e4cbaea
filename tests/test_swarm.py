"""The swarm of §3.2: the zones, the backups' target on the base-enemy line, the PD controller of eqs (17)-(20) and the
group centres; then through the env: without grouping every UAV acts, the attack group at and around every zone
edge (whatever the compilation), and a group leaving the attack role flies under its PD controller."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt import ConfigError
from packhunt.sim import swarm

from env_helpers import env_and_params, f32, jitted_step, step1, swarm_layout, void


def test_zone_assignment_at_edges():
    # L = 150, G = 3: zones [0, 50), [50, 100), [100, 150]
    xs = jnp.array([0.0, 49.999, 50.0, 99.99, 100.0, 150.0, -1.0, 151.0])
    assert swarm.attack_group(xs, 150.0, 3).tolist() == [0, 0, 1, 1, 2, 2, 0, 2]
    # one group: always zone 0
    assert swarm.attack_group(jnp.array([0.0, 99.0, 100.0]), 100.0, 1).tolist() == [0, 0, 0]


def test_backup_target_on_the_base_enemy_line():
    # base (10, 50), enemy (110, 70), group centre (60, 40): eq. (18) y = 50 + 20/100 * 50 = 60
    t = swarm.backup_target(jnp.array([[60.0, 40.0]]), jnp.array([10.0, 50.0]), jnp.array([110.0, 70.0]), 100.0)
    np.testing.assert_allclose(t, [[60.0, 60.0]], rtol=1e-6)


def test_backup_target_degenerate_and_clamped():
    base = jnp.array([10.0, 50.0])
    # enemy at the base's x: keep y
    t = swarm.backup_target(jnp.array([[60.0, 40.0]]), base, jnp.array([10.0, 90.0]), 100.0)
    np.testing.assert_allclose(t, [[60.0, 40.0]])
    # steep line: y = 50 + 50/10 * 90 = 500, clamped to the field's 100
    t = swarm.backup_target(jnp.array([[100.0, 30.0]]), base, jnp.array([20.0, 100.0]), 100.0)
    np.testing.assert_allclose(t, [[100.0, 100.0]])


def pd(center_y, target_y, prev_error, was_backup):
    return swarm.pd_control(
        jnp.array([[60.0, center_y]]), jnp.array([[60.0, target_y]]), jnp.array([prev_error]), jnp.array([was_backup]),
        2.5, 2.2, 0.3, 0.2,
    )


def test_pd_first_and_second_step():
    # first backup step, e = 0.1: D = 0, s = 2.5 * 0.1 = 0.25 < a_max -> (0, 0.25)
    a, e = pd(40.0, 40.1, 123.0, False)
    np.testing.assert_allclose(a, [[0.0, 0.25]], rtol=1e-4)
    np.testing.assert_allclose(e, [0.1], rtol=1e-4)
    # second step, e = 0.09 after 0.1: s = 2.5 * 0.09 + 2.2 * (0.09 - 0.1) / 0.2 = 0.225 - 0.11 = 0.115
    a, _ = pd(40.0, 40.09, 0.1, True)
    np.testing.assert_allclose(a, [[0.0, 0.115]], rtol=1e-3)


def test_pd_clips_and_keeps_the_sign():
    # e = 20: s = 50, clipped to a_max = 0.3 toward the target
    a, _ = pd(40.0, 60.0, 0.0, False)
    np.testing.assert_allclose(a, [[0.0, 0.3]], rtol=1e-6)
    # closing fast: e = 0.05 after 0.1: s = 0.125 - 2.2 * 0.25 = -0.425 -> brakes, clipped to (0, -0.3)
    a, _ = pd(40.0, 40.05, 0.1, True)
    np.testing.assert_allclose(a, [[0.0, -0.3]], rtol=1e-4)
    # on target: no push, no NaN
    a, e = pd(40.0, 40.0, 0.0, True)
    np.testing.assert_allclose(a, [[0.0, 0.0]])


def test_group_centers():
    pos = jnp.arange(16.0).reshape(8, 2)
    np.testing.assert_allclose(swarm.group_centers(pos), [[3.0, 4.0], [11.0, 12.0]])


# -- without grouping (§3.2's ablation) -----------------------------------------------------------------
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


# -- swarm attack-group switching -----------------------------------------------------------------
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
