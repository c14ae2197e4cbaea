"""PPO on the grouped swarm beside the group (issue 22): the mixed batch, the handover's truncation, resume."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt.params import ConfigError
from packhunt.sim.outcome import Outcome
from packhunt.sim.swarm import attack_group, zone_edges
from packhunt.train import checkpoint
from packhunt.train.config import make_config
from packhunt.train.mappo import SwarmRunner, Trainer
from packhunt.train.runner import train

from conftest import TINY

# 8 groups and 4 swarms of 3 groups, 16 decisions each an update, from scratch.
MIXED = dict(TINY, teacher="none", warmup_chunks=0, swarm_envs=4, total_steps=3 * 2 * 12 * 16)


def one_seed(tree):
    return jax.tree_util.tree_map(lambda x: x[0], tree)


@pytest.mark.slow
def test_mixed_batch_shapes():
    trainer = Trainer(make_config("fast", **MIXED))
    runner = one_seed(trainer.init(trainer.seed_keys()))
    assert runner.swarm.env_state.uav_pos.shape == (4, 12, 2)  # 4 swarms of 12 UAVs
    runner, (traj, swarm_traj) = trainer._rollout(runner)
    assert traj.obs.shape == (16, 8, 4, 12) and traj.state.shape == (16, 8, 23)
    assert swarm_traj.obs.shape == (16, 4, 4, 12) and swarm_traj.state.shape == (16, 4, 23)  # the attack group's
    assert swarm_traj.value.shape == swarm_traj.bootstrap.shape == swarm_traj.reward.shape == (16, 4, 4)
    batch = trainer._batch(traj, swarm_traj)
    n = 16 * (8 + 4)  # every group's and every swarm's decisions, one critic input shape
    assert batch.obs.shape == (n, 4, 12) and batch.state.shape == (n, 23) and batch.advantage.shape == (n, 4)
    # the swarms' samples come after the groups': their last rows are the swarms' last step
    np.testing.assert_array_equal(batch.state[-4:], swarm_traj.state[-1])
    assert trainer.config.steps_per_update == n


def _handover_state(trainer, key):
    """Two swarms at rest as reset lays them out; in swarm 0 the enemy sits 0.2 m inside zone 1 flying toward the base
    at 2 m/s, so it crosses into zone 0 within the held step (5 steps of 0.2 s); swarm 1's enemy is mid-zone 2."""
    env, params = trainer.ppo_swarm.env, trainer.ppo_swarm.params
    _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, 2), params)
    edge = float(zone_edges(params.field_length, 3)[0])
    enemy_pos = jnp.asarray([[edge + 0.2, 50.0], [150.0, 50.0]], jnp.float32)
    enemy_vel = jnp.asarray([[-2.0, 0.0], [0.0, 0.0]], jnp.float32)
    return state.replace(enemy_pos=enemy_pos, enemy_vel=enemy_vel), params


@pytest.mark.slow
def test_handover_truncates_the_old_groups_transitions():
    trainer = Trainer(make_config("fast", **dict(MIXED, swarm_envs=2, decision_period=5)))
    runner = one_seed(trainer.init(trainer.seed_keys()))
    state, params = _handover_state(trainer, jax.random.PRNGKey(7))
    assert [int(attack_group(x, params.field_length, 3)) for x in state.enemy_pos[:, 0]] == [1, 2]
    swarm = SwarmRunner(state, jnp.zeros(2), jnp.zeros(2, jnp.int32))
    fixed = trainer.swarm_params_at(runner.level)
    after, tr = trainer._swarm_step(runner.params, swarm, jax.random.PRNGKey(0), fixed, runner.level)
    nxt = after.env_state
    assert [int(attack_group(x, params.field_length, 3)) for x in nxt.enemy_pos[:, 0]] == [0, 2]
    # swarm 0 handed over (group 1 -> 0) and goes on: its 4 transitions end truncated, not terminated
    np.testing.assert_array_equal(tr.done, [1.0, 0.0])
    np.testing.assert_array_equal(tr.terminated, [0.0, 0.0])
    np.testing.assert_array_equal(tr.outcome, [Outcome.RUNNING, Outcome.RUNNING])
    assert int(nxt.step[0]) == 5 and int(after.episode_length[0]) == 5  # the world did not reset
    # each bootstraps from V of its own group's state after the step: group 1's (and group 2's), never group 0's
    critic = lambda g: trainer.critic.apply(runner.params["critic"], g)  # noqa: E731
    world = jax.vmap(trainer.ppo_swarm.env.global_state)(nxt)  # [2, 3, 23]
    np.testing.assert_allclose(tr.bootstrap[0], critic(world[0, 1]), rtol=1e-6)
    np.testing.assert_allclose(tr.bootstrap[1], critic(world[1, 2]), rtol=1e-6)
    assert not np.allclose(tr.bootstrap[0], critic(world[0, 0]))
    # the observation and critic input were the old group's (UAVs 4..7); its reward is theirs
    np.testing.assert_allclose(tr.obs[0], trainer.ppo_swarm.env.observe_group(jax.tree_util.tree_map(
        lambda x: x[0], state), 4), rtol=1e-6)
    np.testing.assert_allclose(tr.state[0], jax.vmap(trainer.ppo_swarm.env.global_state)(state)[0, 1], rtol=1e-6)
    # the next decision is the new group's (UAVs 0..3), from its own observation
    _, tr2 = trainer._swarm_step(runner.params, after, jax.random.PRNGKey(1), fixed, runner.level)
    np.testing.assert_allclose(tr2.obs[0], trainer.ppo_swarm.env.observe_group(jax.tree_util.tree_map(
        lambda x: x[0], nxt), 0), rtol=1e-6)
    np.testing.assert_allclose(tr2.state[0], world[0, 0], rtol=1e-6)


@pytest.mark.slow
def test_handover_cuts_the_advantage_trace():
    """GAE over a handover: the old group's last advantage is its own TD error, r + gamma V(own s') - V(s)."""
    trainer = Trainer(make_config("fast", **dict(MIXED, swarm_envs=2, decision_period=5)))
    runner = one_seed(trainer.init(trainer.seed_keys()))
    state, _ = _handover_state(trainer, jax.random.PRNGKey(7))
    swarm = SwarmRunner(state, jnp.zeros(2), jnp.zeros(2, jnp.int32))
    fixed = trainer.swarm_params_at(runner.level)
    steps, key = [], jax.random.PRNGKey(0)
    swarm_step = jax.jit(trainer._swarm_step)  # one compile for the 3 steps: op by op they took minutes
    for _ in range(3):
        key, sub = jax.random.split(key)
        swarm, tr = swarm_step(runner.params, swarm, sub, fixed, runner.level)
        steps.append(tr)
    traj = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *steps)
    batch = trainer._flat(traj)  # rows: step t, swarm e -> t * 2 + e
    gamma = trainer.config.ppo.gamma
    own_td = traj.reward[0, 0] + gamma * traj.bootstrap[0, 0] - traj.value[0, 0]
    np.testing.assert_allclose(batch.advantage[0], own_td, rtol=1e-5, atol=1e-6)
    # swarm 1 did not hand over: its first advantage carries the later steps' errors
    td1 = traj.reward[0, 1] + gamma * traj.bootstrap[0, 1] - traj.value[0, 1]
    assert not np.allclose(batch.advantage[1], td1)


@pytest.mark.slow
def test_resume_with_swarm_envs_is_bit_identical(tmp_path):
    config = make_config("fast", **MIXED)
    whole = train(config, tmp_path / "whole", progress=False)
    train(config, tmp_path / "parts", progress=False, max_chunks=1)
    resumed = train(config, tmp_path / "parts", resume=True, progress=False)
    assert [float(r["handovers"]) for r in resumed["rows"]] == [float(r["handovers"]) for r in whole["rows"]]
    last = lambda folder: checkpoint.read_header(checkpoint.list_checkpoints(folder)[0])[1]  # noqa: E731
    assert last(tmp_path / "parts") == last(tmp_path / "whole")


@pytest.mark.slow
def test_sampled_evaluation_chooses_best_and_logs_greedy(tmp_path):
    config = make_config("fast", **dict(MIXED, eval_mode="sampled", total_steps=2 * 12 * 16))
    result = train(config, tmp_path / "run", progress=False)
    for row in result["rows"]:
        assert row["eval_success"] == row["eval_sampled"]
        assert 0.0 <= row["eval_greedy"] <= 1.0
    meta = checkpoint.read_header(tmp_path / "run" / checkpoint.BEST)[0]
    assert meta["best_eval_success"][0] == max(r["eval_sampled"] for r in result["rows"])


@pytest.mark.parametrize("field, value", [("swarm_envs", -1), ("swarm_groups", 1), ("eval_mode", "argmax"),
                                          ("curriculum_scenario", "swarm")])
def test_swarm_fields_validate(field, value):
    extra = dict(curriculum_start=0.15) if field == "curriculum_scenario" else {}
    with pytest.raises(ConfigError, match=field):
        make_config("fast", **{**MIXED, **extra, field: value})
    with pytest.raises(ConfigError, match="swarm_envs"):
        make_config("fast", **dict(MIXED, groups=2))


@pytest.mark.slow
def test_ship_scratch_trains_each_seed_and_stacks(tmp_path):
    """benchmarks/ship_scratch.py: two tiny seeds, each its own run, stacked with their rows; a rerun trains nothing."""
    import subprocess
    import sys

    from packhunt.io import read_csv_rows
    from packhunt.app.trained import load

    tiny = [f"--param={k}={v}" for k, v in dict(MIXED, total_steps=2 * 2 * 12 * 16, eval_episodes=4).items()]
    cmd = [sys.executable, "benchmarks/ship_scratch.py", "--space", "bio", "--seeds", "0,1", "--preset", "fast",
           "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out"), *tiny]
    subprocess.run(cmd, check=True, capture_output=True)
    out = tmp_path / "out"
    stacked, run1 = load(out, 1), load(tmp_path / "runs" / "bio-fast-s1", 0)
    assert stacked.config.run.num_seeds == 2 and stacked.config.ppo.swarm_envs == 4
    jax.tree_util.tree_map(np.testing.assert_array_equal, stacked.actor_params, run1.actor_params)
    rows = read_csv_rows(out / "metrics.csv")
    assert [r["seed"] for r in rows] == ["0", "0", "1", "1"]
    text = (out / "COMMAND.md").read_text()
    assert "--param swarm_envs=4" in text and "from fresh networks" in text
    before = (out / "best.ckpt").read_bytes()
    subprocess.run(cmd, check=True, capture_output=True)  # the runs are finished: resumed, nothing trained
    assert (out / "best.ckpt").read_bytes() == before


def test_a_checkpoint_from_before_the_swarm_field_restores(tmp_path):
    """A runner state saved before RunnerState had ``swarm`` (its fields without it) restores with ``swarm`` None."""
    from typing import NamedTuple

    from packhunt.train.mappo import RunnerState

    Before = NamedTuple("RunnerState", [(f, object) for f in RunnerState._fields if f != "swarm"])
    trainer = Trainer(make_config("fast", **dict(MIXED, swarm_envs=0)))
    runner = trainer.init(trainer.seed_keys())
    checkpoint.save(tmp_path / "old.ckpt", Before(*runner[:-1]), {"chunk": 0})
    restored, _ = checkpoint.restore(tmp_path / "old.ckpt", runner)
    assert restored.swarm is None
    np.testing.assert_array_equal(restored.obs, runner.obs)
