"""Stacked observations (decision O3): the actor sees the last ``obs_stack`` observations of eq. (40), newest first,
[12 obs_stack] a UAV; the frames live in the env state. Hand-built states: the padding at a reset, the shift, the
auto-reset's re-padding, a handover in the swarm, obs_stack = 1 as the core, the teacher on the world, resume, and every
consumer."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.sim import observe, swarm
from packhunt.frontends.cli import main
from packhunt.core.env import AutoResetWrapper, StackedEnv, StackedState, stack
from packhunt.core.evaluate import actor_policy
from packhunt.params import ConfigError
from packhunt.core.scripted import get_policy
from packhunt.train import checkpoint
from packhunt.train.config import TrainConfig, config_table, from_dict, make_config
from packhunt.train.envs import on_world
from packhunt.train.networks import Actor

from conftest import GROUP_LAYOUT

KEY = jax.random.PRNGKey(0)

# One group in mid-field, every body moving (so consecutive frames differ), far from the field's edges.


def _core_obs(state):
    return observe.local_observation(state.uav_pos, state.uav_vel, state.enemy_pos, state.enemy_vel, state.base)


def test_reset_repeats_the_first_observation_in_every_frame():
    env, params = packhunt.make("group")
    stacked = stack(env, 3)
    obs, state = stacked.reset(KEY, params)
    core_obs, core_state = env.reset(KEY, params)
    assert isinstance(stacked, StackedEnv) and isinstance(state, StackedState)
    assert obs.shape == (4, 36) and stacked.obs_size == 36 and state.frames.shape == (3, 4, 12)
    for j in range(3):  # frame j = values 12 j .. 12 j + 11: all the first observation
        np.testing.assert_array_equal(obs[:, 12 * j:12 * j + 12], core_obs)
    for a, b in zip(jax.tree_util.tree_leaves(state.core), jax.tree_util.tree_leaves(core_state)):
        np.testing.assert_array_equal(a, b)
    # reset_to pads the same way
    obs, state = stacked.reset_to(GROUP_LAYOUT, params)
    np.testing.assert_array_equal(obs, jnp.tile(_core_obs(state.core), (1, 3)))


def test_step_shifts_the_frames_newest_first():
    env, params = packhunt.make("group")
    stacked = stack(env, 3)
    obs, state = stacked.reset_to(GROUP_LAYOUT, params)
    core = state.core
    seen = [_core_obs(core)]
    actions = jnp.array([0, 5, 7, 1])
    step, core_step = jax.jit(stacked.step), jax.jit(env.step)
    for t in range(1, 5):
        obs, state, rew, terminated, truncated, info = step(KEY, state, actions, params)
        core_next, core_rew = core_step(KEY, core, actions, params)[1:3]
        core = core_next
        seen.append(_core_obs(core))
        np.testing.assert_array_equal(rew, core_rew)
        assert int(stacked.core_state(state).step) == t  # the world, through the env's one accessor
        want = [seen[max(t - j, 0)] for j in range(3)]  # now, one step ago, two steps ago (the start repeated)
        np.testing.assert_array_equal(obs, jnp.concatenate(want, axis=1))
    # Two frames hold motion: the base's relative position moves by minus the UAV's own displacement.
    displacement = np.asarray(obs[:, 16:18]) - np.asarray(obs[:, 4:6])  # base_rel(t-1) - base_rel(t) = p_t - p_(t-1)
    np.testing.assert_allclose(displacement, np.asarray(stacked.core_state(state).uav_vel) * env.config.dt, atol=2e-5)


def test_one_frame_is_the_core_env_bit_for_bit():
    env, params = packhunt.make("swarm", groups=3)
    assert stack(env, 1) is env and stack(stack(env, 2), 1) is env and env.obs_stack == 1
    assert stack(stack(env, 2), 3) == stack(env, 3)  # a stack is restacked from its core
    assert stack(env, obs_stack=3) == StackedEnv(env, obs_stack=3)  # the frame count's one name, by keyword too
    one = StackedEnv(env, 1)  # a stack of one frame observes exactly what the core does
    obs, state = jax.jit(one.reset)(KEY, params)
    core_obs, core = jax.jit(env.reset)(KEY, params)
    actions = jnp.zeros(12, jnp.int32)
    step, core_step = jax.jit(one.step), jax.jit(env.step)
    for _ in range(3):
        np.testing.assert_array_equal(obs, core_obs)
        obs, state, *_ = step(KEY, state, actions, params)
        core_obs, core, *_ = core_step(KEY, core, actions, params)
    # the actor of obs_stack 1 is the actor of eq. (40): same parameters, same logits
    actor = Actor(9, 16, 2)
    variables = actor.init(KEY, jnp.zeros((1, 12)))
    np.testing.assert_array_equal(Actor(9, 16, 2, 1).apply(variables, core_obs), actor.apply(variables, core_obs))


def test_bad_stacks_raise_config_error():
    env, _ = packhunt.make("group")
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ConfigError, match="obs_stack = .* is out of range; allowed: an integer >= 1"):
            stack(env, bad)
    with pytest.raises(ConfigError, match="AutoResetWrapper"):
        stack(AutoResetWrapper(env), 2)  # stack first, then auto-reset
    with pytest.raises(ConfigError, match="obs_stack = 0"):
        make_config("fast", obs_stack=0)
    # a plain state given to a stacked env (or to a policy of one) names the fix
    _, plain = env.reset(KEY, env.default_params)
    with pytest.raises(ConfigError, match="StackedState"):
        stack(env, 2).observe(plain)
    actor = Actor(9, 16, 2, obs_stack=2)
    variables = actor.init(KEY, jnp.zeros((1, 24)))
    assert variables["params"]["Dense_0"]["kernel"].shape == (24, 16)
    with pytest.raises(ConfigError, match="takes observations of 24 values"):
        actor.apply(variables, jnp.zeros((1, 12)))


def test_auto_reset_repads_the_frames():
    env, params = packhunt.make("group", t_max=0.4)  # two steps, then a timeout
    wrapped = AutoResetWrapper(stack(env, 2))
    obs0, state = wrapped.reset(KEY, params)
    actions = jnp.array([0, 1, 2, 3])
    obs1, state, *_ = wrapped.step(jax.random.PRNGKey(1), state, actions, params)
    np.testing.assert_array_equal(obs1[:, 12:], obs0[:, :12])  # no reset yet: the frames shift
    key = jax.random.PRNGKey(2)
    obs2, state, _, _, truncated, info = wrapped.step(key, state, actions, params)
    assert bool(truncated) and bool(info["done"]) and int(state.core.step) == 0
    reset_obs, reset_state = stack(env, 2).reset(jax.random.split(key)[1], params)
    np.testing.assert_array_equal(obs2, reset_obs)  # the new episode's frames are its first observation, twice
    np.testing.assert_array_equal(state.frames[0], state.frames[1])
    np.testing.assert_array_equal(state.frames, reset_state.frames)
    np.testing.assert_array_equal(info["final_obs"][:, 12:], obs1[:, :12])  # the finished episode's last stack


def test_handover_in_the_swarm_gives_the_new_attack_group_its_own_past():
    env, params = packhunt.make("swarm", groups=3)
    stacked = stack(env, 2)
    edge = 2 * float(params.field_length) / 3  # between zone 1 and zone 2
    uav_pos = [[20.0 + 58.3 * g + 2.0 * i, 35.0 + 10.0 * i] for g in range(3) for i in range(4)]
    uav_vel = [[0.1 * (g + 1), 0.05 * (i - 1.5)] for g in range(3) for i in range(4)]
    layout = dict(base=[10.0, 50.0], uav_pos=uav_pos, uav_vel=uav_vel, enemy_pos=[edge + 0.05, 50.0],
                  enemy_vel=[-1.0, 0.0])
    _, state0 = stacked.reset_to(layout, params)
    assert int(swarm.attack_group(state0.core.enemy_pos[0], params.field_length, 3)) == 2
    actions = jnp.zeros(12, jnp.int32)
    _, state1, *_ = stacked.step(KEY, state0, actions, params)
    _, state2, _, _, _, info = stacked.step(KEY, state1, actions, params)
    assert int(swarm.attack_group(state1.core.enemy_pos[0], params.field_length, 3)) == 1  # the enemy crossed the edge
    # what the actor sees (eagerly, so the observation can be caught): group 1's stack of its own members' frames
    seen = []

    def logits_fn(_, obs):
        seen.append(np.asarray(obs))
        return jnp.zeros((obs.shape[0], 9))

    actor_policy(logits_fn, None, stacked, "greedy")(KEY, state1, params)
    now, before = _core_obs(state1.core), _core_obs(state0.core)
    np.testing.assert_array_equal(seen[0], np.concatenate([now[4:8], before[4:8]], axis=1))
    assert not np.array_equal(seen[0][:, 12:], before[8:12])  # not the previous attack group's frames
    # the backup UAVs' frames rolled on too: every UAV's stack is its own
    np.testing.assert_array_equal(stacked.observe(state2), np.concatenate([_core_obs(state2.core), now], axis=1))


def test_the_teacher_reads_the_world_of_a_stacked_state():
    env, params = packhunt.make("group")
    stacked = stack(env, 2)
    _, state = stacked.reset_to(GROUP_LAYOUT, params)
    formation = get_policy("formation", env)
    want = formation(KEY, state.core, params)
    np.testing.assert_array_equal(on_world(formation, stacked)(KEY, state, params), want)
    np.testing.assert_array_equal(on_world(formation, env)(KEY, state.core, params), want)
    assert not hasattr(state, "uav_pos")  # a wrapper's state holds its world as a field, and forwards nothing


def test_a_config_without_obs_stack_loads_as_one():
    stored = config_table(make_config("fast"))
    del stored["actor"]["obs_stack"]  # a checkpoint's config from before the field
    assert from_dict(stored).actor.obs_stack == 1 and TrainConfig().actor.obs_stack == 1
    from packhunt.app import trained

    for folder in ("bio", "original", "bio-eq40", "original-eq40", "bio-stack-045"):
        learned = trained.load(f"checkpoints/{folder}")
        meta, _ = checkpoint.read_header(learned.source)
        assert learned.obs_stack == meta["config"].get("obs_stack", 1) == learned.spec.obs_stack  # shipped: flat names
        env, _ = packhunt.make("group", action_space=learned.config.action_space)
        if learned.obs_stack == 1:
            assert learned.wrap(env) is env


def test_the_eval_path_of_a_k1_policy_is_the_old_formula():
    # The swarm branch of actor_policy once built the attack group's eq. (40) from slices of the state; observe_group
    # computes the same thing, bit for bit, and a k = 1 policy plays in the plain env.
    env, params = packhunt.make("swarm", groups=3)
    _, state = env.reset(KEY, params)
    for _ in range(5):
        _, state, *_ = env.step(KEY, state, jnp.zeros(12, jnp.int32), params)
    for first in (0, 4, 8):
        pos = jax.lax.dynamic_slice_in_dim(state.uav_pos, first, 4)
        vel = jax.lax.dynamic_slice_in_dim(state.uav_vel, first, 4)
        old = observe.local_observation(pos, vel, state.enemy_pos, state.enemy_vel, state.base)
        np.testing.assert_array_equal(env.observe_group(state, first), old)
        np.testing.assert_array_equal(stack(env, 2).observe_group(stack(env, 2).reset(KEY, params)[1], first)[:, :12],
                                      env.observe_group(env.reset(KEY, params)[1], first))


def test_pettingzoo_obs_stack_spaces_and_frames():
    from packhunt.wrappers.pettingzoo import parallel_env
    from packhunt.wrappers.spaces import observation_bounds

    env = parallel_env("swarm", groups=2, obs_stack=3)
    box = env.observation_space("uav_0")
    assert box.shape == (36,) and env.obs_stack == 3
    single = observation_bounds(packhunt.make("swarm", groups=2)[1], "swarm", 2)
    np.testing.assert_array_equal(box.high, np.tile(single, 3))
    observations, _ = env.reset(seed=3)
    first = observations["uav_5"]
    np.testing.assert_array_equal(first[12:24], first[:12])
    np.testing.assert_array_equal(first[24:], first[:12])
    nxt, *_ = env.step({a: 0 for a in env.agents})
    np.testing.assert_array_equal(nxt["uav_5"][12:], first[:24])
    assert all(box.contains(o) for o in nxt.values())
    with pytest.raises(ConfigError, match="obs_stack = 0"):
        parallel_env("group", obs_stack=0)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("scenario", ["group", "swarm"])
def test_pettingzoo_api_and_seed_tests_with_obs_stack(scenario):
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from packhunt.wrappers.pettingzoo import parallel_env

    parallel_api_test(parallel_env(scenario, obs_stack=2), num_cycles=30)
    parallel_seed_test(lambda: parallel_env(scenario, obs_stack=2))
    parallel_api_test(parallel_env("group", action_space="original", t_max=2.0, obs_stack=2), num_cycles=25)


def test_train_cli_rejects_a_bad_obs_stack(tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "r"), "--param", "obs_stack=0"]) == 2
    assert "obs_stack = 0 is out of range; allowed: an integer >= 1" in capsys.readouterr().err


@pytest.mark.slow
def test_resume_restores_the_frames_bit_identically(tmp_path):
    from test_train import TINY

    from packhunt.train.runner import train

    config = make_config("fast", **dict(TINY, obs_stack=2))
    whole = train(config, tmp_path / "whole", progress=False)
    train(config, tmp_path / "part", progress=False, max_chunks=1)  # stopped after a chunk, as a kill would
    train(config, tmp_path / "part", resume=True, progress=False)
    newest = {run: checkpoint.list_checkpoints(tmp_path / run)[0] for run in ("whole", "part")}
    assert newest["whole"].name == newest["part"].name
    assert checkpoint.read_header(newest["part"])[1] == checkpoint.read_header(newest["whole"])[1]
    runner = whole["runner"]  # the frames are part of the runner state: [seeds, envs, k, UAVs, 12]
    assert isinstance(runner.env_state, StackedState) and runner.env_state.frames.shape == (1, 8, 2, 4, 12)
    assert runner.obs.shape == (1, 8, 4, 24)
    np.testing.assert_array_equal(runner.env_state.frames[:, :, 0], runner.obs[..., :12])
    np.testing.assert_array_equal(runner.env_state.frames[:, :, 1], runner.obs[..., 12:])
    restored, meta = checkpoint.restore(newest["part"], runner)
    assert meta["config"]["actor"]["obs_stack"] == 2
    for a, b in zip(jax.tree_util.tree_leaves(restored), jax.tree_util.tree_leaves(runner)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_cli_trains_evaluates_and_exports_a_stacked_policy(tmp_path, capsys):
    ort = pytest.importorskip("onnxruntime")
    import onnx

    from packhunt.app import trained
    from packhunt.core.evaluate import simulate

    run = tmp_path / "run"
    tiny = dict(obs_stack=2, clone_rounds=1, num_envs=64, hidden=16, clone_rollout=32, clone_steps=20, eval_episodes=16)
    argv = ["train", "--out", str(run), "--no-progress", "--total-steps", "20000"]
    assert main(argv + [f"--param={k}={v}" for k, v in tiny.items()]) == 0
    capsys.readouterr()
    learned = trained.load(run)
    assert learned.obs_stack == 2 and learned.spec.obs_stack == 2
    assert learned.actor_params["params"]["Dense_0"]["kernel"].shape == (24, 16)
    for extra in (["--scenario", "swarm"], ["--mode", "greedy"]):
        assert main(["eval", "--checkpoint", str(run), "--episodes", "8", "--json"] + extra) == 0
        res = json.loads(capsys.readouterr().out)
        assert res["episodes"] == 8 and sum(res["outcomes"].values()) == 8
    # the application layer wraps the plain env it is given (sweeps, the report)
    env, params = packhunt.make("swarm", groups=2)
    (cell,) = learned.grid(env, params, "greedy", 0, 8, [0.6])
    assert cell["episodes"] == 8 and cell["groups"] == 2
    played = learned.wrap(env)
    _, state = played.reset(KEY, params)
    traj = simulate(played, params, learned.policy(env), KEY, state, 20)
    assert traj.uav_pos.shape == (21, 8, 2)
    # export: input [batch, 24], k and the stacked layout in the metadata, logits as JAX computes them
    out = tmp_path / "policy.onnx"
    assert main(["export", "--checkpoint", str(run), "--out", str(out)]) == 0
    assert "obs [batch, 24] (obs_stack 2)" in capsys.readouterr().out
    model = onnx.load(str(out))
    assert model.graph.input[0].type.tensor_type.shape.dim[1].dim_value == 24
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["obs_stack"] == "2" and "newest first" in meta["obs_layout"] and len(meta["obs_scale"].split(",")) == 24
    group, group_params = packhunt.make("group")
    stacked = stack(group, 2)
    obs, state = jax.vmap(stacked.reset, in_axes=(0, None))(jax.random.split(KEY, 16), group_params)
    seen = []
    for t in range(30):
        acts = jax.random.randint(jax.random.PRNGKey(t), (16, 4), 0, 9)
        obs, state, *_ = jax.vmap(stacked.step, in_axes=(0, 0, 0, None))(jax.random.split(KEY, 16), state, acts,
                                                                          group_params)
        seen.append(np.asarray(obs).reshape(-1, 24))
    seen = np.concatenate(seen)
    logits, action = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).run(None, {"obs": seen})
    np.testing.assert_allclose(logits, np.asarray(learned.logits_fn(learned.actor_params, seen)), rtol=1e-4, atol=1e-5)


def test_motion_input_is_frame_zero_and_the_rates_of_the_older_frames():
    # actor_input='motion', k = 3: obs @ M = [frame0 / OBS_SCALE, (frame0 - frame1) / (0.2 RATE_SCALE),
    # (frame0 - frame2) / (0.4 RATE_SCALE)]. A UAV whose enemy relative x went 30 -> 29.7 -> 29.4 m (closing at
    # 1.5 m/s) has a first rate of -0.3 / 0.2 = -1.5 m/s, i.e. -1.0 in units of VEL_SCALE, and the same over two steps.
    from packhunt.train.networks import OBS_SCALE, RATE_SCALE, input_map

    frames = np.zeros((3, 12), np.float32)
    frames[:, 0] = [29.4, 29.7, 30.0]  # newest first
    frames[:, 2] = [-1.5, -1.5, -1.5]  # relative velocity steady: its rate (an acceleration) is 0
    frames[:, 4] = [-20.0, -20.0, -20.0]
    x = frames.reshape(-1) @ input_map(3)
    np.testing.assert_allclose(x[:12], frames[0] / OBS_SCALE, rtol=1e-6)
    np.testing.assert_allclose(x[12], -0.3 / 0.2 / RATE_SCALE[0], rtol=1e-5)
    np.testing.assert_allclose(x[12], -1.0, rtol=1e-5)
    np.testing.assert_allclose(x[24], -0.6 / 0.4 / 1.5, rtol=1e-5)
    np.testing.assert_allclose(np.delete(x[12:], [0, 12]), 0.0, atol=1e-6)
    with pytest.raises(ConfigError, match="actor_input = 'motion' is out of range"):
        make_config("fast", actor_input="motion")  # obs_stack 1: nothing to take a rate of
    with pytest.raises(ConfigError, match="actor_input = 'speed'"):
        make_config("fast", actor_input="speed", obs_stack=2)


def test_a_motion_actor_exports_with_its_input_map():
    ort = pytest.importorskip("onnxruntime")
    from packhunt.frontends.export import actor_to_onnx
    from packhunt.train.networks import Actor

    actor = Actor(9, 16, 2, obs_stack=2, motion=True)
    params = actor.init(KEY, jnp.zeros((1, 24)))
    obs = np.asarray(jax.random.normal(KEY, (64, 24)) * 30.0, np.float32)
    model = actor_to_onnx(params, 9, obs_stack=2, motion=True)
    assert [n.op_type for n in model.graph.node][:2] == ["MatMul", "MatMul"]
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    logits, _ = sess.run(None, {"obs": obs})
    np.testing.assert_allclose(logits, np.asarray(actor.apply(params, obs)), rtol=1e-4, atol=1e-5)
    plain = Actor(9, 16, 2, obs_stack=2)  # the same weights read as frames give other logits
    assert not np.allclose(np.asarray(plain.apply(params, obs)), logits, atol=1e-3)
