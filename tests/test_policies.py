import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt import ConfigError, make
from packhunt.actions import BIO_ACTIONS, ORIGINAL_ACTIONS
from packhunt.policies import get_policy, policy_names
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
    assert len(policy_names(space)) == len(names) + 1 + (space == "bio")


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
