"""The decision period (decision T19): an actor that decides every ``decision_period`` steps of dt. One held step
equals ``decision_period`` steps of the env with the same actions, ends where the episode ends, sums the rewards; the
trainer and the policy layer play in the same held env."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.core.env import AutoResetWrapper, HeldEnv, actor_env, hold, stack
from packhunt.params import ConfigError
from packhunt.app.trained import actor_spec
from packhunt.train.config import make_config
from packhunt.train.mappo import Trainer

from conftest import GROUP_LAYOUT, TINY

KEY = jax.random.PRNGKey(0)
ACTIONS = jnp.array([0, 5, 7, 1])


def _steps(env, state, actions, params, n):
    """``n`` plain steps: the last ``(obs, state, terminated, truncated)`` and the summed reward."""
    total = 0.0
    for _ in range(n):
        obs, state, rew, terminated, truncated, _ = env.step(KEY, state, actions, params)
        total = total + rew
    return obs, state, total, terminated, truncated


@pytest.mark.slow
def test_one_held_step_is_decision_period_steps_with_the_same_actions():
    env, params = packhunt.make("group")
    held = hold(env, 4)
    _, start = env.reset_to(GROUP_LAYOUT, params)
    obs, state, rew, terminated, truncated, info = jax.jit(held.step)(KEY, start, ACTIONS, params)
    want_obs, want_state, want_rew, _, _ = _steps(env, start, ACTIONS, params, 4)
    assert int(state.step) == 4 and int(info["substeps"]) == 4  # step still counts steps of dt
    for a, b in zip(jax.tree_util.tree_leaves(state), jax.tree_util.tree_leaves(want_state)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-5)
    np.testing.assert_allclose(obs, want_obs, atol=1e-5)
    np.testing.assert_allclose(rew, want_rew, rtol=1e-5)  # the sum of the four steps' rewards, per UAV
    assert rew.shape == (4,) and not bool(terminated) and not bool(truncated)


def test_a_held_step_ends_where_the_episode_ends():
    """The enemy starts inside the attack range (5 m) of all four UAVs: success after the first step, and the held
    step stops there: one step taken, its reward alone, the state frozen at the success."""
    env, params = packhunt.make("group")
    layout = dict(base=[10.0, 50.0], uav_pos=[[62.0, 50.0], [58.0, 50.0], [60.0, 52.0], [60.0, 48.0]],
                  uav_vel=[[0.0, 0.0]] * 4, enemy_pos=[60.0, 50.0], enemy_vel=[0.0, 0.0])
    _, start = env.reset_to(layout, params)
    _, state, rew, terminated, _, info = hold(env, 5).step(KEY, start, ACTIONS, params)
    _, one, one_rew, one_terminated, _ = _steps(env, start, ACTIONS, params, 1)
    assert bool(one_terminated) and bool(terminated)
    assert int(info["substeps"]) == 1 and int(state.step) == 1
    np.testing.assert_array_equal(rew, one_rew)
    np.testing.assert_array_equal(state.uav_pos, one.uav_pos)


def test_held_frames_keep_shifting_every_step():
    """hold(stack(env, 2), 3): frame 1 of the observation after a held step is eq. (40) one step of dt before."""
    env, params = packhunt.make("group")
    held = actor_env(env, 2, 3)
    assert isinstance(held, HeldEnv) and held.obs_size == 24 and held.n_uavs == 4
    obs0, start = held.reset_to(GROUP_LAYOUT, params)
    obs, state, *_ = held.step(KEY, start, ACTIONS, params)
    _, two, *_ = _steps(env, start.core, ACTIONS, params, 2)
    np.testing.assert_allclose(obs[:, 12:], env.observe(two), atol=1e-5)
    np.testing.assert_allclose(obs[:, :12], env.observe(state.core), atol=1e-5)


def test_hold_checks_its_input():
    env, _ = packhunt.make("group")
    assert hold(env, 1) is env and actor_env(env, 1, 1) is env
    assert hold(env, 3) == hold(env, 3) and hash(hold(env, 3)) == hash(hold(env, 3)) and hold(env, 3) != hold(env, 2)
    assert hold(env, decision_period=3) == HeldEnv(env, decision_period=3)  # the period's one name, by keyword too
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ConfigError, match="decision_period = .* is out of range; allowed: an integer >= 1"):
            hold(env, bad)
    with pytest.raises(ConfigError, match="allowed: a PackHuntEnv or a StackedEnv"):
        hold(AutoResetWrapper(env), 2)
    with pytest.raises(ConfigError, match="decision_period"):
        make_config("fast", decision_period=0)


@pytest.mark.slow
def test_the_trainer_and_the_policy_layer_play_in_the_held_env():
    config = make_config("fast", **dict(TINY, teacher="none", warmup_chunks=0, decision_period=3))
    trainer = Trainer(config)
    assert trainer.env.env == hold(packhunt.make("group")[0], 3)  # the rollout's env, under the auto-reset
    assert all(isinstance(env, HeldEnv) and env.decision_period == 3 for env, _ in trainer.eval_sets)
    spec = actor_spec(config)
    assert spec.decision_period == 3 and spec.network().obs_stack == 1
    runner = trainer.init(trainer.seed_keys())
    runner, metrics = trainer.chunk(runner)
    # every env-step is one decision of 3 steps of dt: 2 updates x 16 decisions = 96 steps of dt in every env,
    # none of which ends an episode that soon (an exposure takes several hundred steps); deciding every step: 32
    assert int(np.sum(metrics.episodes)) == 0
    np.testing.assert_array_equal(runner.env_state.step, 3 * config.ppo.rollout_len * config.run.updates_per_chunk)


def test_actor_env_rewraps_an_env_it_made():
    env, _ = packhunt.make("group")
    assert actor_env(actor_env(env, 2, 5), 2, 5) == actor_env(env, 2, 5)
    assert actor_env(actor_env(env, 2, 5), 1, 1) is env


def _reference_held(stacked, period):
    """A held step of ``stacked`` as the frames shift: ``period`` of its steps, frozen once the episode ends."""

    def step(key, state, actions, params):
        out = stacked.step(key, state, actions, params)
        total, taken = out[2], jnp.ones((), jnp.int32)
        for _ in range(period - 1):
            done = out[3] | out[4]
            nxt = stacked.step(key, out[1], actions, params)
            out = jax.tree_util.tree_map(lambda old, new: jnp.where(done, old, new), out, nxt)
            total, taken = total + jnp.where(done, 0.0, nxt[2]), taken + jnp.where(done, 0, 1)
        return out[0], out[1], total, out[3], out[4], dict(out[5], substeps=taken)

    return step


SUCCESS_LAYOUT = dict(base=[10.0, 50.0], uav_pos=[[62.0, 50.0], [58.0, 50.0], [60.0, 52.0], [60.0, 48.0]],
                      uav_vel=[[0.0, 0.0]] * 4, enemy_pos=[60.0, 50.0], enemy_vel=[0.0, 0.0])
COMBINED_SENSING = dict(sensing_delay=0.6, position_noise=2.0, velocity_noise=0.2, message_loss=0.3,
                        position_filter=8.0, velocity_filter=0.6)


def test_a_held_stack_equals_its_frames_shifted_every_step():
    """hold(stack(env, k), d) builds its frames once, from the last k worlds (decision T19's held step): the same
    outputs as stepping the stack d times, for k below, at and above d, an episode that ends after one step (the old
    frames shift in), the swarm, and (in the inner run) a swarm that senses. In the paper's world bit for bit under FMA
    off (the inner run; here to 1e-5). The world that senses is held to 1e-5 under FMA off only: its backups' PD reads
    the mean of four sensed enemies, a reduction XLA may order differently in another program (1 ulp of
    ``pd_prev_error``), and with FMA the PD's derivative term, (e - e_prev) / T_s, makes such an ulp 3e-4 of an
    acceleration."""
    exact = bool(os.environ.get("PACKHUNT_HOLD_EXACT"))
    cases = [("group", {}, GROUP_LAYOUT, 2, 5), ("group", {}, GROUP_LAYOUT, 3, 2), ("group", {}, GROUP_LAYOUT, 4, 3),
             ("group", {}, SUCCESS_LAYOUT, 3, 5), ("swarm", {}, None, 2, 5), ("swarm", COMBINED_SENSING, None, 2, 5)]
    for scenario, world, layout, depth, period in cases[:None if exact else -1]:
        env, params = packhunt.make(scenario, **world)
        stacked, held = stack(env, depth), hold(stack(env, depth), period)
        _, state = held.reset(KEY, params) if layout is None else held.reset_to(layout, params)
        actions = jnp.resize(ACTIONS, env.n_uavs)
        step, want_step = jax.jit(held.step), jax.jit(_reference_held(stacked, period))
        want_state = state
        tolerance = 0.0 if exact and not world else 1e-5
        for t in range(3):  # three held steps in a row: the frames the first built feed the second
            key = jax.random.PRNGKey(t)
            got, want = step(key, state, actions, params), want_step(key, want_state, actions, params)
            leaves = zip(jax.tree_util.tree_leaves_with_path(got), jax.tree_util.tree_leaves(want), strict=True)
            for (path, a), b in leaves:
                np.testing.assert_allclose(a, b, rtol=tolerance, atol=tolerance,
                                           err_msg=f"{scenario} {world} k={depth} d={period} t={t} {path}")
            state, want_state = got[1], want[1]


@pytest.mark.slow
def test_a_held_stack_equals_its_frames_shifted_every_step_bit_for_bit(rerun_without_fma):
    if os.environ.get("PACKHUNT_HOLD_EXACT"):
        pytest.skip("the inner run runs the test above")
    code, output = rerun_without_fma(__file__, "PACKHUNT_HOLD_EXACT", "frames_shifted_every_step and not bit_for_bit")
    assert code == 0 and "1 passed" in output, output
