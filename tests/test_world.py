"""A variant of the world: EnvParams overrides in training, stored in the checkpoint, played by eval and the wrappers."""

import json
import warnings

import numpy as np
import pytest

from packhunt.frontends.cli import main
from packhunt.params import ConfigError
from packhunt.train import checkpoint
from packhunt.train.config import config_table, from_dict, make_config, training_overrides
from packhunt.train.mappo import Trainer
from packhunt.train.play import play_overrides
from packhunt.train.runner import train

# PPO alone, tiny: 8 envs x 16 steps an update, 2 updates a chunk, 2 chunks; 16-unit networks.
TINY = dict(teacher="none", num_envs=8, rollout_len=16, hidden=16, num_minibatches=2, num_epochs=1,
            updates_per_chunk=2, checkpoint_every=1, eval_episodes=8, total_steps=512)


def test_param_names_an_envparams_field_or_a_training_one():
    got = training_overrides({"weight_encircle": "5", "env.attack_range": "8", "enemy_max_accel": "0.6", "lr": "1e-3"})
    # enemy_max_accel is the training field (its curriculum, its spread), not the world's
    assert got == {"enemy_max_accel": 0.6, "lr": 1e-3, "env": {"weight_encircle": 5.0, "attack_range": 8.0}}
    config = make_config("fast", **got)
    assert config.env == (("attack_range", 8.0), ("weight_encircle", 5.0))  # one sorted tuple, whatever the order
    with pytest.raises(ConfigError, match="env.drag = 'fast' is not a number"):
        training_overrides({"drag": "fast"})
    with pytest.raises(ConfigError, match="training parameter 'dragg' is not known"):
        training_overrides({"dragg": "1"})


@pytest.mark.parametrize("overrides, message", [
    (dict(env={"attack_range": -1.0}), r"env.attack_range = -1.0 is out of range; allowed: > 0"),
    (dict(env={"field_length": 150.0}, layout="mixed"),
     r"env.field_length clashes with layout = 'mixed', which sets field_length"),
    (dict(env={"weight_dis": 1.0}, reward="sparse"), r"env.weight_dis clashes with reward = 'sparse', which sets weight_dis"),
    (dict(env={"enemy_max_accel": 0.6}), r"env.enemy_max_accel is the training field enemy_max_accel"),
    (dict(env={"speed": 1.0}), r"env.speed is not an EnvParams field; allowed: drag, "),
])
def test_a_world_that_clashes_or_is_out_of_range_is_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        make_config("fast", **overrides)


def test_every_env_the_trainer_builds_is_in_the_world():
    config = make_config("fast", **dict(TINY, swarm_envs=2, eval_scenario="both", curriculum_start=0.3,
                                        curriculum_scenario="both"), env={"attack_range": 8.0, "field_length": 120.0})
    trainer = Trainer(config)
    assert float(trainer.env_params.attack_range) == 8.0 and float(trainer.env_params.field_length) == 120.0
    (_, group), (_, swarm) = trainer.eval_sets
    assert float(group.attack_range) == float(swarm.attack_range) == float(trainer.ppo_swarm.params.attack_range) == 8.0
    # a swarm of 3 keeps its own field: 3 zones of 58.3 m
    assert float(group.field_length) == 120.0 and float(swarm.field_length) == pytest.approx(175.0)
    assert float(trainer.ppo_swarm.params.field_length) == pytest.approx(175.0)


def test_a_checkpoint_from_before_worlds_loads_as_the_papers_world():
    old = config_table(make_config("fast"))
    del old["env"], old["run"]["anneal_restart"]
    assert play_overrides(from_dict(old), "group") == play_overrides(from_dict(old), "swarm") == {}


# A cloned formation teacher that intercepts (3 DAgger rounds of 32 envs x 64 steps, 300 Adam steps each; one PPO
# chunk): about 30 s. Trained with attack_range 8 it wins far more often there than at Table 1's 5 m.
CLONED = dict(num_envs=32, rollout_len=16, hidden=32, num_minibatches=2, num_epochs=1, updates_per_chunk=1,
              total_steps=512, checkpoint_every=1, eval_episodes=16, clone_rounds=3, clone_rollout=64, clone_steps=300,
              clone_batch=256, clone_buffer_rounds=3, clone_beta_rounds=1, warmup_chunks=0)


@pytest.fixture(scope="module")
def run_in_another_world(tmp_path_factory):
    out = tmp_path_factory.mktemp("world") / "run"
    train(make_config("fast", **CLONED, env={"attack_range": 8.0}), out, progress=False)
    return out


def _eval(capsys, *args):
    assert main(["eval", "--episodes", "64", "--mode", "greedy", "--json", *args]) == 0
    captured = capsys.readouterr()
    return json.loads(captured.out), captured.err


@pytest.mark.slow
def test_eval_plays_a_checkpoint_in_its_world(run_in_another_world, capsys):
    meta = checkpoint.read_header(checkpoint.resolve(run_in_another_world))[0]
    assert meta["config"]["env"] == {"attack_range": 8.0}  # the user's override only, as JSON holds it
    stored, _ = _eval(capsys, "--checkpoint", str(run_in_another_world))
    given, err = _eval(capsys, "--checkpoint", str(run_in_another_world), "--param", "attack_range=8")
    paper, err_paper = _eval(capsys, "--checkpoint", str(run_in_another_world), "--param", "attack_range=5")
    assert stored == given
    assert stored["success_rate"] > paper["success_rate"]  # it plays in its world unless told otherwise
    assert "eval: the checkpoint's world: attack_range = 8" in err
    assert "--param overrides it: attack_range = 5 (trained with 8)" in err_paper


@pytest.mark.slow
def test_wrappers_loading_the_checkpoint_play_in_its_world(run_in_another_world):
    from packhunt.wrappers.pettingzoo import parallel_env
    from packhunt.wrappers.vector import make_vector_env

    env = parallel_env("group", checkpoint=run_in_another_world)
    assert float(env.params.attack_range) == 8.0
    assert float(parallel_env("group", checkpoint=run_in_another_world, attack_range=6.0).params.attack_range) == 6.0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vec = make_vector_env("swarm", num_worlds=2, checkpoint=run_in_another_world)
    assert float(np.asarray(vec.params.attack_range).reshape(-1)[0]) == 8.0 and not caught


@pytest.mark.slow
def test_export_metadata_names_the_world(run_in_another_world, tmp_path):
    onnx = pytest.importorskip("onnx")
    from packhunt.frontends.export import export_checkpoint

    info = export_checkpoint(run_in_another_world, tmp_path / "policy.onnx")
    assert info["world"] == {"attack_range": 8.0}
    props = {p.key: p.value for p in onnx.load(str(tmp_path / "policy.onnx")).metadata_props}
    assert json.loads(props["world"]) == {"attack_range": 8.0}
