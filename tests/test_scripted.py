import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt import ConfigError, make
from packhunt.sim.actions import BIO_ACTIONS, ORIGINAL_ACTIONS
from packhunt.core.scripted import TUNED_GAINS, formation, get_policy, heuristic, policy_names
from packhunt.sim import swarm
from packhunt.sim.state import make_state


def state_with(uav_pos, enemy=(50.0, 50.0)):
    return make_state(jnp.asarray(uav_pos, jnp.float32), jnp.zeros((4, 2)), jnp.array(enemy), jnp.zeros(2), jnp.array([10.0, 50.0]))


@pytest.mark.parametrize("space,names", [("bio", BIO_ACTIONS), ("original", ORIGINAL_ACTIONS)])
def test_constant_policies_cover_every_action(space, names):
    env, params = make("group", action_space=space)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    for i, name in enumerate(names):
        acts = get_policy(f"constant:{name}", env)(jax.random.PRNGKey(1), state, params)
        assert acts.tolist() == [i] * 4
    # + random, formation, formation-tuned (+ formation-local, heuristic)
    assert len(policy_names(space)) == len(names) + 3 + 2 * (space == "bio")


def test_random_policy_in_range_and_seeded():
    env, params = make("swarm", action_space="original")
    _, state = env.reset(jax.random.PRNGKey(0), params)
    pol = get_policy("random", env)
    draws = jax.vmap(lambda k: pol(k, state, params))(jax.random.split(jax.random.PRNGKey(2), 500))
    assert draws.shape == (500, 12) and int(draws.min()) == 0 and int(draws.max()) == 4
    np.testing.assert_array_equal(pol(jax.random.PRNGKey(5), state, params), pol(jax.random.PRNGKey(5), state, params))


def test_heuristic_decisions():
    env, params = make("group")
    pol = get_policy("heuristic", env)
    a = {n: i for i, n in enumerate(BIO_ACTIONS)}
    # all far (> 2 rho_det = 10 m): approach
    far = state_with([[20, 35], [20, 45], [20, 55], [20, 65]])
    assert pol(None, far, params).tolist() == [a["approach"]] * 4
    # UAVs 0, 1 inside the ring below/above the line to the base (enemy (50,50), base to the left),
    # UAVs 2, 3 far: 0 (below, left of the line seen along it) ccw, 1 (above) cw, others approach
    mixed = state_with([[45, 45], [45, 55], [20, 55], [20, 65]])
    assert pol(None, mixed, params).tolist() == [a["watch_ccw"], a["watch_cw"], a["approach"], a["approach"]]
    # all four inside: attack
    close = state_with([[45, 45], [45, 55], [55, 45], [55, 55]])
    assert pol(None, close, params).tolist() == [a["attack"]] * 4


def test_unknown_policies():
    env, _ = make("group", action_space="original")
    with pytest.raises(ConfigError, match="action 'approach' is not in the original action space"):
        get_policy("constant:approach", env)
    with pytest.raises(ConfigError, match="policy 'heuristic' is not known for the original action space"):
        get_policy("heuristic", env)
    with pytest.raises(ConfigError, match="allowed: constant:up"):
        get_policy("greedy", env)


def test_formation_slots_by_hand():
    from packhunt.core.scripted import STANDOFF_ANGLES, formation_slots

    # Enemy (50, 50), base (10, 50): u = (-1, 0). Signed angles from u (counter-clockwise +), seen
    # from the enemy: UAV 0 rel (-10, -10): cross = (-1)(-10) - 0 = 10, dot = 10 -> +45 deg;
    # UAV 1 rel (-10, 10) -> -45; UAV 2 rel (10, -1): cross 1, dot -10 -> +174.3 (the cut is right behind
    # the enemy, at +-180); UAV 3 rel (0, -20): cross 20, dot 0 -> +90. Order -45 < 45 < 90 < 174.3: UAV 1, 0, 3, 2 take -60, -20, +20, +60 degrees.
    # R(theta) u = (-cos theta, -sin theta); slot = (50, 50) + 10 R(theta) u:
    #   -60: (45, 58.660); -20: (40.603, 53.420); +20: (40.603, 46.580); +60: (45, 41.340)
    uav = jnp.array([[40.0, 40.0], [40.0, 60.0], [60.0, 49.0], [50.0, 30.0]])
    got = formation_slots(uav, jnp.array([50.0, 50.0]), jnp.array([10.0, 50.0]), 10.0, STANDOFF_ANGLES)
    want = [[40.603, 53.420], [45.0, 58.660], [45.0, 41.340], [40.603, 46.580]]
    np.testing.assert_allclose(got, want, atol=1e-3)


def test_nearest_action_by_hand():
    from packhunt.core.scripted import nearest_action

    # desired (0.6, 0.5): distances to (0,0), (1,0), (0,1) are 0.781, 0.640, 0.781 -> row 1
    table = jnp.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    assert nearest_action(table, jnp.array([[0.6, 0.5]])).tolist() == [1]
    # desired (0.05, 0): void (0, 0) is nearest
    assert nearest_action(table, jnp.array([[0.05, 0.0]])).tolist() == [0]


def test_formation_pd_pull_and_capture_switch():
    from packhunt.core.scripted import SHIPPED_GAINS, formation_control

    CAPTURE_TRIGGER = SHIPPED_GAINS.capture_trigger

    # At rest, all four far: the pull is 0.3 (slot - p) toward the 10 m standoff slots.
    far = state_with([[20, 35], [20, 45], [20, 55], [20, 65]])
    pull = formation_control(far)
    assert bool(jnp.all(pull[:, 0] > 0))  # every UAV heads toward the enemy's side (+x)
    # All four within 12.5 m: the capture ring of 3.5 m at +-45, +-135 degrees. UAV at (46, 50)
    # ... a square of side 8 round the enemy: each UAV sits 4 sqrt(2) = 5.657 m out at an odd multiple of
    # 45 degrees, its slot 3.5 m out on the same ray, so the pull points straight at the enemy.
    square = state_with([[46, 46], [46, 54], [54, 46], [54, 54]])
    assert float(jnp.max(jnp.linalg.norm(square.uav_pos - square.enemy_pos, axis=-1))) < CAPTURE_TRIGGER
    pull = formation_control(square)
    toward = (square.enemy_pos - square.uav_pos) / jnp.linalg.norm(square.enemy_pos - square.uav_pos, axis=-1, keepdims=True)
    # 0.3 (5.657 - 3.5) = 0.647 m/s^2 along the ray
    np.testing.assert_allclose(jnp.sum(pull * toward, axis=-1), [0.647] * 4, atol=1e-3)
    np.testing.assert_allclose(jnp.abs(pull[:, 0] * toward[:, 1] - pull[:, 1] * toward[:, 0]), 0.0, atol=1e-5)


def test_tuned_formation_gains_close_later_and_pull_softer():
    from packhunt.core.scripted import STANDOFF_ANGLES, STANDOFF_RADIUS, TUNED_GAINS, formation_control, formation_slots

    # The same square (5.657 m out): inside the tuned trigger of 10 m too, so the ring; at rest the pull along
    # the ray is k_p (5.657 - 3.5) = 0.25 * 2.157 = 0.539 m/s^2.
    square = state_with([[46, 46], [46, 54], [54, 46], [54, 54]])
    toward = (square.enemy_pos - square.uav_pos) / jnp.linalg.norm(square.enemy_pos - square.uav_pos, axis=-1, keepdims=True)
    np.testing.assert_allclose(jnp.sum(formation_control(square, TUNED_GAINS) * toward, axis=-1), [0.539] * 4, atol=1e-3)
    # A square of side 16 (11.31 m out) is inside 12.5 m but not 10 m: the shipped gains close the ring (slot 3.5 m
    # out, pull 0.3 * (11.314 - 3.5) = 2.344 toward the enemy), the tuned ones pull toward the 10 m standoff arc.
    wide = state_with([[42, 42], [42, 58], [58, 42], [58, 58]])
    toward = (wide.enemy_pos - wide.uav_pos) / jnp.linalg.norm(wide.enemy_pos - wide.uav_pos, axis=-1, keepdims=True)
    np.testing.assert_allclose(jnp.sum(formation_control(wide) * toward, axis=-1), [2.344] * 4, atol=1e-3)
    arc = formation_slots(wide.uav_pos, wide.enemy_pos, wide.base, STANDOFF_RADIUS, STANDOFF_ANGLES)
    np.testing.assert_allclose(formation_control(wide, TUNED_GAINS), 0.25 * (arc - wide.uav_pos), atol=1e-5)
    # The damping term: a UAV moving 1 m/s faster than the enemy is pulled back by k_d = 1.5 m/s^2 (1.0 shipped).
    moving = square.replace(uav_vel=square.uav_vel.at[0].set(jnp.array([1.0, 0.0])))
    diff = formation_control(moving, TUNED_GAINS) - formation_control(square, TUNED_GAINS)
    np.testing.assert_allclose(diff[0], [-1.5, 0.0], atol=1e-5)


@pytest.mark.parametrize("space", ["bio", "original"])
@pytest.mark.slow
def test_formation_beats_the_heuristic_and_approach(space):
    from packhunt.core.evaluate import run_episodes

    env, params = make("group", action_space=space)
    key = jax.random.PRNGKey(3)

    def success(name):
        res = jax.jit(lambda k: run_episodes(env, params, get_policy(name, env), k, 200))(key)
        return float(jnp.mean(res.outcome == 1))

    rate = success("formation")
    assert rate >= 0.95, rate  # 100.0% of 1000 in both spaces (docs/baselines)
    assert rate > success("constant:" + ("approach" if space == "bio" else "left"))


def test_formation_local_keeps_to_the_observable_actions():
    # formation-local is formation restricted to the actions whose control follows from eq. (40) alone: never
    # attack or retreat (they aim at the enemy's absolute velocity, eq. 29) nor alignment (the mates' velocities,
    # eq. 32); where formation's choice is observable anyway, the two agree.
    env, params = make("group")
    rng = np.random.default_rng(3)
    states = [make_state(jnp.asarray(rng.uniform(20, 80, (4, 2)), jnp.float32),
                         jnp.asarray(rng.uniform(-0.7, 0.7, (4, 2)), jnp.float32), jnp.asarray(rng.uniform(30, 70, 2)),
                         jnp.asarray(rng.uniform(-1, 1, 2)), jnp.array([10.0, 50.0])) for _ in range(16)]

    def run(name):
        policy = jax.jit(get_policy(name, env))
        return np.concatenate([policy(None, s, params) for s in states])

    full, local = run("formation"), run("formation-local")
    hidden = [BIO_ACTIONS.index(n) for n in ("attack", "retreat", "alignment")]
    assert not np.isin(local, hidden).any() and np.isin(full, hidden).any()
    observable = ~np.isin(full, hidden)
    np.testing.assert_array_equal(local[observable], full[observable])
    with pytest.raises(ConfigError, match="formation-local"):
        get_policy("formation-local", make("group", action_space="original")[0])


WHOLE_SWARM = {"formation": formation("bio"), "formation-tuned": formation("bio", gains=TUNED_GAINS),
               "formation-local": formation("bio", local=True), "heuristic": heuristic}


@pytest.mark.parametrize("name", sorted(WHOLE_SWARM))
def test_a_swarm_decides_for_its_attack_group_alone(name):
    """In a swarm that does not sense, a body-reading scripted policy runs on the attack group's four UAVs: their
    actions are the ones the policy picks for them among all twelve, the backups' are 0 (the env ignores them), and
    the env's step is the same (its backups fly the PD of eqs. 17-20 whatever their actions)."""
    env, params = make("swarm", groups=3)
    policy, whole = get_policy(name, env), WHOLE_SWARM[name]
    key = jax.random.PRNGKey(0)
    firsts = set()
    for zone in range(3):
        _, state = env.reset(jax.random.PRNGKey(zone), params)
        x = (zone + 0.5) * float(params.field_length) / 3  # the enemy in the middle of zone 0, 1, 2
        state = state.replace(enemy_pos=jnp.array([x, float(params.field_width) / 2]))
        first = int(swarm.attack_first(state.enemy_pos[0], params.field_length, 3))
        firsts.add(first)
        got, every = np.asarray(policy(key, state, params)), np.asarray(whole(key, state, params))
        np.testing.assert_array_equal(got[first:first + 4], every[first:first + 4])
        assert np.all(np.delete(got, np.arange(first, first + 4)) == 0)
        stepped = env.step(key, state, jnp.asarray(got), params)[1]
        want = env.step(key, state, jnp.asarray(every), params)[1]
        for a, b in zip(jax.tree_util.tree_leaves(stepped), jax.tree_util.tree_leaves(want)):
            np.testing.assert_array_equal(a, b)
    assert firsts == {0, 4, 8}
