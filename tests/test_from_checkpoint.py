"""A run started from a trained run's policies (``warm_start.checkpoint``, train/from_checkpoint.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import serialization

from packhunt.params import ConfigError
from packhunt.train import checkpoint
from packhunt.train.config import config_table, make_config
from packhunt.train.mappo import Trainer
from packhunt.train.resume import trainer_and_start
from packhunt.train.runner import train

from test_seeds import TINY_SCRATCH


def _config(**overrides):
    return make_config("scratch", **{**TINY_SCRATCH, "eval_every": 1, "total_steps": 256, **overrides})


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A checkpoint of seeds 2 and 3 of the tiny scratch recipe, each at its own curriculum level (0.3, 0.55)."""
    config = _config(seed=2, num_seeds=2)
    trainer = Trainer(config)
    runner = trainer.init(trainer.seed_keys(), jnp.asarray([0.3, 0.55], jnp.float32))
    return checkpoint.save(tmp_path_factory.mktemp("source") / "source.ckpt", runner,
                           {"config": config_table(config), "chunk": 0})


def _start(tmp_path, **overrides):
    return trainer_and_start(_config(**overrides), tmp_path / "run", False, print)


def test_each_seed_starts_from_the_same_seed_of_the_checkpoint(trained, tmp_path):
    saved = serialization.msgpack_restore(checkpoint.read_header(checkpoint.resolve(trained))[1])
    trainer, start = _start(tmp_path, seed=3, num_seeds=1, **{"warm_start.checkpoint": str(trained)})
    assert not start.resumed and start.chunk == 0
    for part in ("actor", "critic"):  # seed 3 is index 1 of the checkpoint (seeds 2, 3)
        for got, want in zip(jax.tree_util.tree_leaves(start.runner.params[part]),
                             jax.tree_util.tree_leaves(saved["params"][part])):
            np.testing.assert_array_equal(got[0], want[1])
    np.testing.assert_array_equal(start.runner.level, saved["level"][1:2])
    # a fresh Adam: its step counts 0, whatever the source had done
    counts = [x for x in jax.tree_util.tree_leaves(start.runner.opt_state) if np.asarray(x).dtype == np.int32]
    assert counts and all(int(np.asarray(c).max()) == 0 for c in counts)
    assert float(start.runner.level[0]) == pytest.approx(0.55)


@pytest.mark.slow
def test_a_run_from_a_checkpoint_trains_and_resumes(trained, tmp_path):
    config = _config(seed=3, num_seeds=1, **{"warm_start.checkpoint": str(trained)})
    first = train(config, tmp_path, progress=False, max_chunks=1)
    assert first["rows"] and np.isfinite(first["rows"][-1]["policy_loss"])
    _, again = trainer_and_start(config, tmp_path, True, print)  # a resume reads its own folder, not the source
    assert again.resumed and again.chunk == 1


def test_seeds_made_at_a_given_level_are_the_fresh_seeds_when_it_is_the_start():
    trainer = Trainer(_config(seed=2, num_seeds=2))
    keys = trainer.seed_keys()
    at_start = trainer.init(keys, jnp.full(2, trainer.config.curriculum.start, jnp.float32))
    for a, b in zip(jax.tree_util.tree_leaves(trainer.init(keys)), jax.tree_util.tree_leaves(at_start)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("overrides, named", [
    ({"hidden": 32}, "ppo.hidden = 16 there, 32 here"),
    ({"action_space": "original"}, "action_space = 'bio' there, 'original' here"),
    ({"seed": 4}, "holds seeds 2..3; run.seed = 4"),
    ({"seed": 3, "num_seeds": 2}, "holds seeds 2..3; run.seed = 3 with num_seeds = 2"),
])
def test_a_checkpoint_of_another_run_is_refused_naming_the_field(trained, tmp_path, overrides, named):
    with pytest.raises(ConfigError, match="warm_start.checkpoint") as err:
        _start(tmp_path, **{"warm_start.checkpoint": str(trained), **overrides})
    assert named in str(err.value)


def test_a_missing_checkpoint_or_a_teacher_beside_it_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="warm_start.checkpoint = .*no such file"):
        _start(tmp_path, **{"warm_start.checkpoint": str(tmp_path / "nowhere.ckpt")})
    with pytest.raises(ConfigError, match="warm_start.teacher = 'formation' is out of range; allowed: 'none' with"):
        make_config("fast", **{"warm_start.checkpoint": "x.ckpt"})
