"""The DAgger swarms (clone_swarm_envs) and the held-out evaluation on both scenarios (eval_scenario='both')."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt.sim import swarm
from packhunt.params import ConfigError
from packhunt.train.clone import Cloner
from packhunt.train.config import make_config
from packhunt.train.mappo import Trainer

SMALL = dict(num_envs=4, rollout_len=8, hidden=16, num_minibatches=2, clone_rounds=1, clone_rollout=6, clone_steps=2,
             clone_batch=16, clone_buffer_rounds=2, clone_beta_rounds=1, eval_episodes=4, obs_stack=2,
             clone_swarm_envs=3, enemy_max_accel_high=0.9)


def _seed0(tree):
    return jax.tree_util.tree_map(lambda x: x[0], tree)


@pytest.mark.slow
def test_swarm_samples_are_the_attack_groups_states_and_the_teachers_labels():
    # With beta = 1 the teacher drives every UAV. Replaying the 3 swarms by hand (teacher actions, the env's step),
    # the samples must be, step by step and swarm by swarm, observe_group(state, first) of the attack group
    # (first = 4 * attack_group(enemy x)) and the teacher's actions of those four UAVs; all of them used.
    trainer = Trainer(make_config("fast", **SMALL))
    cloner = Cloner(trainer)
    state = _seed0(cloner.init(trainer.init(trainer.seed_keys())))
    sw = trainer.swarm
    np.testing.assert_allclose(sw.params.enemy_max_accel, [0.45, 0.675, 0.9])  # the group's spread, over 3 swarms
    key = jax.random.PRNGKey(5)
    end, (obs, labels, agree, used) = cloner._collect_swarm(state.actor, state.swarm_state, 1.0, key)
    assert obs.shape == (6 * 3 * 4, 24) and labels.shape == (6 * 3 * 4,) and bool(jnp.all(used))

    world = state.swarm_state
    keys = jax.random.split(key, 6)
    for t in range(6):
        step_keys = jax.random.split(keys[t], 3)
        for e in range(3):
            s = jax.tree_util.tree_map(lambda x: x[e], world)
            p = sw.params.replace(enemy_max_accel=sw.params.enemy_max_accel[e])
            first = int(swarm.attack_group(sw.env.core_state(s).enemy_pos[0], p.field_length, 3)) * 4
            k_teacher, _, k_env = jax.random.split(step_keys[e], 3)
            teacher = sw.teacher(k_teacher, s, p)
            rows = slice((t * 3 + e) * 4, (t * 3 + e) * 4 + 4)
            # the scan's fused arithmetic and this eager replay agree to float32 rounding, not bit for bit
            np.testing.assert_allclose(obs[rows], sw.env.observe_group(s, first), rtol=1e-5, atol=1e-5)
            np.testing.assert_array_equal(labels[rows], teacher[first:first + 4])
        _, world, *_ = jax.vmap(sw.env.step, in_axes=(0, 0, 0, sw.axes))(
            jnp.stack([jax.random.split(step_keys[e], 3)[2] for e in range(3)]), world,
            jax.vmap(sw.teacher, in_axes=(0, 0, sw.axes))(
                jnp.stack([jax.random.split(step_keys[e], 3)[0] for e in range(3)]), world, sw.params),
            sw.params)
    np.testing.assert_allclose(sw.env.core_state(end).uav_pos, sw.env.core_state(world).uav_pos, rtol=1e-5, atol=1e-4)


@pytest.mark.slow
def test_a_round_fills_the_replay_with_group_and_swarm_samples():
    # One round: 4 groups x 4 UAVs + 3 swarms x 4 attack-group UAVs, 6 steps each = (16 + 12) * 6 = 168 rows;
    # the env-steps of the warm start count both: (4 + 3) * 6 per round.
    config = make_config("fast", **SMALL)
    trainer = Trainer(config)
    cloner = Cloner(trainer)
    state, metrics = cloner.round(cloner.init(trainer.init(trainer.seed_keys())))
    assert int(state.filled[0]) == 168 and cloner.capacity == 336
    assert config.clone_env_steps == 7 * 6
    assert float(metrics.teacher_share[0]) == 1.0
    assert Trainer(make_config("fast", **dict(SMALL, clone_swarm_envs=0))).swarm is None


@pytest.mark.slow
def test_held_out_evaluation_on_both_scenarios_is_their_mean():
    # eval_scenario='both': the group of 4, then the swarm of eval_groups groups, each at every eval a_max; the score is
    # the mean success over all of them, so it equals the mean of the two single-scenario scores on the same episodes.
    both = Trainer(make_config("fast", **dict(SMALL, eval_scenario="both", eval_enemy_max_accels="0.45,0.9")))
    assert [env.n_uavs for env, _ in both.eval_sets] == [4, 12]
    runner = both.init(both.seed_keys())
    key = jax.random.PRNGKey(3)
    score = both.evaluate(runner, key)[0]
    singles = [Trainer(make_config("fast", **dict(SMALL, eval_scenario=s, eval_enemy_max_accels="0.45,0.9")))
               for s in ("group", "swarm")]
    parts = [float(t.evaluate(runner, key)[0][0]) for t in singles]
    assert float(score[0]) == pytest.approx(np.mean(parts))


@pytest.mark.parametrize("bad, needle", [
    (dict(clone_swarm_envs=-1), "clone_swarm_envs = -1 is out of range"),
    (dict(clone_swarm_groups=1), "clone_swarm_groups = 1 is out of range"),
    (dict(groups=2, clone_swarm_envs=4), "clone_swarm_envs = 4 is out of range"),
    (dict(eval_scenario="all"), "eval_scenario = 'all' is out of range; allowed: 'group', 'swarm' or 'both'"),
])
def test_bad_clone_swarm_settings_name_the_field(bad, needle):
    with pytest.raises(ConfigError, match=needle):
        make_config("fast", **bad)


def test_the_swarms_may_have_a_teacher_of_their_own():
    # clone_swarm_teacher='formation' beside teacher='formation-tuned': on the same swarm state the two label by
    # their own gains ('' keeps the group's teacher). A state where the ring closes at 12.5 m but not at 10 m tells
    # them apart: the shipped gains pull the four in, the tuned ones hold the arc.
    from packhunt.core.scripted import SHIPPED_GAINS, TUNED_GAINS

    tuned = Trainer(make_config("fast", **dict(SMALL, teacher="formation-tuned")))
    split = Trainer(make_config("fast", **dict(SMALL, teacher="formation-tuned", clone_swarm_teacher="formation")))
    _, state = tuned.swarm.env.reset(jax.random.PRNGKey(0), tuned.swarm.params.replace(enemy_max_accel=0.45))
    core = tuned.swarm.env.core_state(state)
    enemy = core.enemy_pos
    ring = enemy + 11.0 * jnp.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])  # 11 m out: 10 < 11 < 12.5
    core = core.replace(uav_pos=core.uav_pos.at[8:12].set(ring))
    state = state.replace(core=core)
    params = tuned.swarm.params.replace(enemy_max_accel=0.45)
    a_tuned = tuned.swarm.teacher(None, state, params)[8:12]
    a_shipped = split.swarm.teacher(None, state, params)[8:12]
    assert SHIPPED_GAINS.capture_trigger > 11.0 > TUNED_GAINS.capture_trigger
    assert not np.array_equal(np.asarray(a_tuned), np.asarray(a_shipped))
    with pytest.raises(ConfigError, match="clone_swarm_teacher = 'pd' is out of range"):
        make_config("fast", clone_swarm_teacher="pd")
