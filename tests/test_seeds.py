"""Seeds of one run (train/seeds.py) and the dense layer's written-out gradient (train/networks.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import linen as nn

from packhunt.params import ConfigError
from packhunt.train.config import make_config
from packhunt.train.mappo import Trainer
from packhunt.train.networks import Actor, Dense

# One chunk of the scratch recipe at toy size: no teacher, the held env, the curriculum's level in the state.
TINY_SCRATCH = dict(num_envs=8, rollout_len=8, hidden=16, num_minibatches=2, num_epochs=2, updates_per_chunk=2,
                    curriculum_episodes=8, eval_episodes=8)


@pytest.mark.parametrize("shape", [(7, 12), (3, 4, 12)])
@pytest.mark.parametrize("features", [128, 5])
def test_dense_forward_is_flax_dense_and_its_gradient_matches(shape, features):
    x = jax.random.normal(jax.random.PRNGKey(0), shape)
    ours, flax_dense = Dense(features), nn.Dense(features)
    params = flax_dense.init(jax.random.PRNGKey(1), x)
    assert jax.tree_util.tree_structure(ours.init(jax.random.PRNGKey(1), x)) == jax.tree_util.tree_structure(params)
    np.testing.assert_array_equal(ours.apply(params, x), flax_dense.apply(params, x))  # the same product and add

    def loss(module):
        return lambda p, x: jnp.sum(jnp.sin(module.apply(p, x)))

    got, want = jax.grad(loss(ours), argnums=(0, 1))(params, x), jax.grad(loss(flax_dense), argnums=(0, 1))(params, x)
    for g, w in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
        np.testing.assert_allclose(g, w, rtol=1e-5, atol=1e-5)  # sums over the rows in another order


def test_actor_keeps_its_parameter_names():
    params = Actor(9, 16, 2).init(jax.random.PRNGKey(0), jnp.zeros((1, 12)))
    assert sorted(params["params"]) == ["Dense_0", "Dense_1", "Dense_2"]
    assert sorted(params["params"]["Dense_0"]) == ["bias", "kernel"]


def _one_chunk(seed, num_seeds, seed_axis):
    trainer = Trainer(make_config("scratch", seed=seed, num_seeds=num_seeds, seed_axis=seed_axis, **TINY_SCRATCH))
    runner, _ = trainer.chunk(trainer.init(trainer.seed_keys()))
    return runner


@pytest.mark.slow
def test_a_seed_of_a_mapped_run_is_its_one_seed_run_bit_for_bit():
    # seeds 3 and 4 in one program, one after the other (lax.map), against seed 4 alone
    both, alone = _one_chunk(3, 2, "map"), _one_chunk(4, 1, "map")
    for got, want in zip(jax.tree_util.tree_leaves(both.params), jax.tree_util.tree_leaves(alone.params)):
        np.testing.assert_array_equal(got[1], want[0])
    np.testing.assert_array_equal(both.level[1], alone.level[0])


@pytest.mark.slow
def test_a_seed_of_a_vmapped_run_is_its_one_seed_run_up_to_rounding():
    # vmap batches the seeds' matrix products, which XLA's CPU backend sums in another order: after one chunk
    # (4 Adam steps from the same init and the same episodes) the params agree to float32 rounding, amplified by
    # the steps; the rollout's discrete actions are the same unless a logit lands within that rounding of a tie.
    both, alone = _one_chunk(3, 2, "vmap"), _one_chunk(4, 1, "vmap")
    for got, want in zip(jax.tree_util.tree_leaves(both.params), jax.tree_util.tree_leaves(alone.params)):
        np.testing.assert_allclose(got[1], want[0], rtol=1e-4, atol=1e-5)
    init_both = Trainer(make_config("scratch", seed=3, num_seeds=2, **TINY_SCRATCH))
    init_alone = Trainer(make_config("scratch", seed=4, num_seeds=1, **TINY_SCRATCH))
    start_both, start_alone = init_both.init(init_both.seed_keys()), init_alone.init(init_alone.seed_keys())
    for got, want in zip(jax.tree_util.tree_leaves(start_both), jax.tree_util.tree_leaves(start_alone)):
        np.testing.assert_array_equal(got[1], want[0])  # the init runs one seed after another: exact


def test_the_written_gradient_serves_where_autodiffs_is_slow():
    # one vmapped seed keeps autodiff's own gradient, so its runs are those of the commits before (decision T20)
    for seeds, axis, written in ((1, "vmap", False), (2, "vmap", True), (1, "map", True), (3, "map", True)):
        trainer = Trainer(make_config("scratch", num_seeds=seeds, seed_axis=axis, **TINY_SCRATCH))
        assert trainer.actor.written_grad is written and trainer.critic.written_grad is written


def test_seed_axis_is_checked():
    with pytest.raises(ConfigError, match="seed_axis = 'pmap' is out of range; allowed: 'vmap' or 'map'"):
        make_config("scratch", seed_axis="pmap")
