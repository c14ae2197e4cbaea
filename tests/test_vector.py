"""The batched env (packhunt.wrappers.vector): its step against the core's, autoreset with the final observation and info
kept, Gymnasium's vector-env contract (batched spaces, seeding, SAME_STEP autoreset; Gymnasium ships no checker
for vector envs), the swarm's handover, backups' ignored actions, per-world enemy a_max, and bad input."""

from __future__ import annotations

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from packhunt import ConfigError
from packhunt.sim import reward as reward_lib
from packhunt.core.evaluate import simulate
from packhunt.params import batch_axes
from packhunt.core.scripted import get_policy
from packhunt.sim.outcome import Outcome
from packhunt.wrappers.vector import PackHuntVectorEnv, make_vector_env

WORLDS = 4
T_MAX = 4.0  # s: 20 steps, so that random play meets many timeouts (and autoresets) in a few hundred steps
# One env per scenario for every test (the compiled programs are shared anyway); world 1 meets a slower enemy.
ACCELS = np.array([0.45, 0.15, 0.3, 0.45], np.float32)


@functools.cache
def shared_env(scenario: str) -> PackHuntVectorEnv:
    env = make_vector_env(scenario, WORLDS, t_max=T_MAX)
    env.set_enemy_max_accel(ACCELS)
    return env


@functools.cache
def core_step(scenario: str):
    """The core's step vmapped over the worlds (keys unused by the world), as a reference."""
    env = shared_env(scenario)
    return jax.jit(jax.vmap(env.core.step, in_axes=(None, 0, 0, batch_axes(env.params, "enemy_max_accel"))))


def world_params(env, e):
    return jax.tree_util.tree_map(lambda x: x[e] if np.ndim(x) else x, env.params)


def stack(states):
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *states)


def full_actions(env, infos, actions, rng):
    """``[N, k]`` actions of every UAV: the sub-envs' at their UAVs, random ones for the backups."""
    full = rng.integers(0, env.core.n_actions, (env.num_worlds, env.core.n_uavs)).astype(np.int32)
    uav = infos["uav"].reshape(env.num_worlds, -1)
    np.put_along_axis(full, uav, actions.reshape(env.num_worlds, -1), axis=1)
    return full


def gather(per_world, uav):
    """``per_world [N, k, ...]`` at the sub-envs' UAVs ``uav [N * A]`` -> ``[N * A, ...]``."""
    n = per_world.shape[0]
    index = uav.reshape(n, -1)
    return np.take_along_axis(per_world, index.reshape(index.shape + (1,) * (per_world.ndim - 2)), axis=1).reshape(
        (-1,) + per_world.shape[2:])


@functools.cache
def core_reset(scenario: str):
    return jax.jit(shared_env(scenario).core.reset)


def first_obs(env, seed, world, episode):
    """What world ``world``'s episode ``episode`` starts from: ``core.reset(fold_in(fold_in(PRNGKey(seed), e), j))``."""
    key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), world), episode)
    obs, state = core_reset(env.core.config.scenario)(key, world_params(env, world))
    return np.asarray(obs), state


# -- the step is the core's step ------------------------------------------------------------------
# Bit for bit where the CPU has no fused multiply-add: XLA lets LLVM contract a * b + c into one FMA, and whether it
# does depends on the fusion an expression lands in, so one program (the batched step with its autoreset and
# packing) and another (the reference) may round a velocity or a reward differently by an ulp. With
# --xla_cpu_max_isa=AVX (no FMA) they agree bit for bit: test_step_equals_the_cores_step_bit_for_bit runs the same
# test so, in a process of its own; in this process floats are compared to a few ulps, everything else exactly.
EXACT = os.environ.get("PACKHUNT_VECTOR_EXACT") == "1"


def assert_floats(got, want, atol=1e-5):
    if EXACT:
        np.testing.assert_array_equal(got, want)
    else:
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=atol)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["group", "swarm"])
def test_step_equals_the_cores_step(scenario):
    """Over 60 random steps (timeouts and autoresets included) every world's next state, the acting UAVs'
    observations, rewards, final observations, terminations, truncations and outcomes are the core's step's
    (vmapped over the worlds). Backups take random actions in the reference: the result is the same, so their
    actions are ignored."""
    env, step = shared_env(scenario), core_step(scenario)
    rng = np.random.default_rng(1)
    obs, infos = env.reset(seed=11)
    for _ in range(60):
        states, actions = env.states, env.action_space.sample()
        full = full_actions(env, infos, actions, rng)
        want_obs, want_state, want_reward, want_term, want_trunc, _ = jax.device_get(
            step(jax.random.PRNGKey(0), states, full, env.params))
        uav = infos["uav"]
        obs, reward, terminated, truncated, infos = env.step(actions)
        done = terminated | truncated
        per_sub = functools.partial(np.repeat, repeats=env.agents_per_world)
        np.testing.assert_array_equal(terminated, per_sub(want_term))
        np.testing.assert_array_equal(truncated, per_sub(want_trunc) | (infos["handover"] & ~per_sub(want_term)))
        assert_floats(reward, gather(want_reward, uav), atol=1e-6)
        stepped = gather(want_obs, uav)
        assert_floats(obs[~done], stepped[~done])
        if done.any():
            assert_floats(np.stack(infos["final_obs"][done]), stepped[done])
            np.testing.assert_array_equal(infos["final_info"]["outcome"][done], per_sub(want_state.outcome)[done])
        running = ~(want_term | want_trunc)
        for got, want in zip(jax.tree_util.tree_leaves(env.states), jax.tree_util.tree_leaves(want_state)):
            got, want = np.asarray(got)[running], want[running]
            assert_floats(got, want) if np.issubdtype(want.dtype, np.floating) else np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(infos["steps"][per_sub(~running)], 0)


@pytest.mark.slow
def test_step_equals_the_cores_step_bit_for_bit(rerun_without_fma):
    """The test above, bit for bit, in a process whose XLA emits no fused multiply-add."""
    if EXACT:
        pytest.skip("this is the inner run")
    returncode, output = rerun_without_fma(__file__, "PACKHUNT_VECTOR_EXACT",
                                           "test_step_equals_the_cores_step and not bit_for_bit", timeout=600)
    assert returncode == 0 and "2 passed" in output, output


@pytest.mark.slow
def test_backup_actions_are_ignored():
    """In the swarm only the attack group's UAVs are sub-envs; whatever the backups would do, the step is the same."""
    env, step = shared_env("swarm"), core_step("swarm")
    _, infos = env.reset(seed=2)
    actions = env.action_space.sample()
    runs = [jax.device_get(step(jax.random.PRNGKey(0), env.states, full_actions(env, infos, actions, rng), env.params))
            for rng in (np.random.default_rng(0), np.random.default_rng(1))]
    for a, b in zip(jax.tree_util.tree_leaves(runs[0][1]), jax.tree_util.tree_leaves(runs[1][1])):
        np.testing.assert_array_equal(a, b)
    assert env.num_envs == 4 * WORLDS and np.all(infos["uav"] >= 8) and not infos["is_backup"].any()
    env.step(actions)
    for a, b in zip(jax.tree_util.tree_leaves(env.states), jax.tree_util.tree_leaves(runs[0][1])):
        np.testing.assert_array_equal(a, b)


# -- autoreset ------------------------------------------------------------------------------------
def group_layouts(env):
    """World 0 about to succeed (four UAVs 2 m around the enemy), world 1 about to be exposed (the enemy 2 m from
    the base), worlds 2 and 3 in the paper's layout."""
    params = world_params(env, 0)
    around = np.array([[52.0, 50.0], [48.0, 50.0], [50.0, 52.0], [50.0, 48.0]])
    success = {"base": [10.0, 50.0], "uav_pos": around, "enemy_pos": [50.0, 50.0]}
    line = np.array([[20.0, 35.0], [20.0, 45.0], [20.0, 55.0], [20.0, 65.0]])
    exposed = {"base": [10.0, 50.0], "uav_pos": line, "enemy_pos": [12.0, 50.0]}
    normal = {"base": [10.0, 50.0], "uav_pos": line, "enemy_pos": [90.0, 50.0]}
    return stack([env.core.reset_to(layout, params)[1] for layout in (success, exposed, normal, normal)])


@pytest.mark.slow
def test_autoreset_keeps_the_final_observation_and_outcome():
    env = shared_env("group")
    env.reset(seed=5)
    obs0, infos0 = env.set_states(group_layouts(env))
    before = env.states
    void = env.core.action_names.index("void")
    want_obs, _, want_reward, *_ = jax.device_get(
        core_step("group")(jax.random.PRNGKey(0), before, np.full((WORLDS, 4), void, np.int32), env.params))
    obs, reward, terminated, truncated, infos = env.step(np.full(env.num_envs, void))
    done = terminated | truncated
    np.testing.assert_array_equal(done, np.repeat([True, True, False, False], 4))
    assert terminated[:8].all() and not truncated.any()
    np.testing.assert_array_equal(infos["_final_obs"], done)
    np.testing.assert_array_equal(infos["_final_info"], done)
    assert all(o is None for o in infos["final_obs"][~done])
    np.testing.assert_array_equal(np.stack(infos["final_obs"][:8]), want_obs[:2].reshape(8, 12))
    final = infos["final_info"]
    np.testing.assert_array_equal(final["outcome"][:8], np.repeat([Outcome.SUCCESS, Outcome.EXPOSED], 4))
    np.testing.assert_array_equal(final["_outcome"], done)
    np.testing.assert_array_equal(final["steps"][:8], 1)
    np.testing.assert_allclose(reward[:8], want_reward[:2].reshape(-1), rtol=3e-7, atol=3e-7)
    # The next observation is the first of each world's next episode (its episode 1 after the reset).
    for e in (0, 1):
        fresh, _ = first_obs(env, 5, e, 1)
        np.testing.assert_allclose(obs[4 * e:4 * e + 4], fresh, atol=1e-5)
        assert not np.allclose(obs[4 * e:4 * e + 4], obs0[4 * e:4 * e + 4])
    np.testing.assert_array_equal(infos["steps"], np.repeat([0, 0, 1, 1], 4))
    np.testing.assert_array_equal(infos["outcome"], 0)



def test_a_scripted_episode_ends_with_the_cores_outcome_code():
    """Every world plays one whole episode under the formation controller (world 0 from 2 m round the enemy, world 1
    with the enemy 2 m from the base, worlds 2 and 3 in the paper's layout; t_max 4 s). Each world's 4 sub-envs end
    with ``final_info["outcome"]`` and ``["steps"]`` of the same episode played by the core (``evaluate.simulate``),
    codes of :class:`packhunt.Outcome`; the infos of what ``obs`` shows say RUNNING."""
    env = shared_env("group")
    env.reset(seed=5)
    env.set_states(group_layouts(env))
    starts = env.states
    policy = get_policy("formation", env.core)
    want = [simulate(env.core, world_params(env, e), policy, jax.random.PRNGKey(0),
                     jax.tree_util.tree_map(lambda x: x[e], starts)) for e in range(WORLDS)]
    batched = jax.jit(jax.vmap(policy, in_axes=(None, 0, batch_axes(env.params, "enemy_max_accel"))))
    ended = {}  # world -> (outcome [4], steps [4]) of its first episode's end
    while len(ended) < WORLDS:
        actions = np.asarray(batched(None, env.states, env.params)).reshape(-1)
        _, _, terminated, truncated, infos = env.step(actions)
        np.testing.assert_array_equal(infos["outcome"], Outcome.RUNNING)
        for e in np.unique(env.world[terminated | truncated]):
            subs = slice(4 * e, 4 * e + 4)
            ended.setdefault(int(e), (infos["final_info"]["outcome"][subs], infos["final_info"]["steps"][subs]))
    for e, episode in enumerate(want):
        code, steps = ended[e]
        assert code.dtype == np.int32 and set(code.tolist()) <= {int(o) for o in Outcome}
        np.testing.assert_array_equal(code, int(episode.outcome))
        np.testing.assert_array_equal(steps, episode.steps)
    assert {Outcome(int(episode.outcome)) for episode in want} == {Outcome.SUCCESS, Outcome.EXPOSED, Outcome.TIMEOUT}


def test_infos_count_worlds_slots_uavs_and_groups_from_0():
    """Sub-env ``4 e + k`` of the swarm is slot k of world e, UAV ``4 a + k`` (PettingZoo's ``uav_{4a+k}``) of group
    a, a the zone ``[a L / G, (a + 1) L / G)`` holding world e's enemy, all counted from 0."""
    env = shared_env("swarm")
    env.reset(seed=3)
    params = world_params(env, 0)
    uav = np.array([[x, 35.0 + 10 * i] for x in (20.0, 78.3, 130.0) for i in range(4)])
    enemy_x = [30.0, 160.0, 100.0, 70.0]  # zones 0, 2, 1, 1 of 175 m / 3
    _, infos = env.set_states(stack([env.core.reset_to({"base": [10.0, 50.0], "uav_pos": uav, "enemy_pos": [x, 50.0]},
                                                       params)[1] for x in enemy_x]))
    zone = float(params.field_length) / env.core.n_groups
    attack_group = np.repeat((np.array(enemy_x) // zone).astype(np.int32), 4)
    assert set(attack_group.tolist()) == set(range(env.core.n_groups))
    sub = np.arange(env.num_envs)
    np.testing.assert_array_equal(infos["world"], sub // 4)
    np.testing.assert_array_equal(infos["slot"], sub % 4)
    np.testing.assert_array_equal(infos["attack_group"], attack_group)
    np.testing.assert_array_equal(infos["uav"], 4 * attack_group + sub % 4)
    np.testing.assert_array_equal(infos["group"], attack_group)

def test_same_step_autoreset_over_many_random_steps():
    """300 random steps: observations in the space, flags consistent with the outcome and the step counts, the
    masks of Gymnasium's SAME_STEP infos."""
    env = shared_env("swarm")
    obs, infos = env.reset(seed=3)
    steps = infos["steps"].copy()
    ends = 0
    for _ in range(300):
        obs, reward, terminated, truncated, infos = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert obs.dtype == np.float32 and reward.dtype == np.float32 and obs.shape == (env.num_envs, 12)
        assert terminated.dtype == bool and truncated.dtype == bool
        done = terminated | truncated
        assert not (terminated & truncated).any()
        if not done.any():
            assert "final_obs" not in infos and "final_info" not in infos
            np.testing.assert_array_equal(infos["steps"], steps + 1)
        else:
            final = infos["final_info"]
            outcome = final["outcome"]
            np.testing.assert_array_equal(terminated, done & np.isin(outcome, [Outcome.SUCCESS, Outcome.EXPOSED]))
            np.testing.assert_array_equal(truncated, done & ((outcome == Outcome.TIMEOUT) |
                                                             (final["handover"] & (outcome == Outcome.RUNNING))))
            np.testing.assert_array_equal(final["steps"][done], steps[done] + 1)
            reset = done & (outcome != Outcome.RUNNING)
            np.testing.assert_array_equal(infos["steps"][reset], 0)
            for row in infos["final_obs"][done]:
                assert env.single_observation_space.contains(row)
            ends += int(reset.sum())
        for key in ("world", "uav", "attack_group", "outcome", "handover", "steps", "is_backup", "slot", "group"):
            assert infos[key].shape == (env.num_envs,) and infos[f"_{key}"].all()
        steps = infos["steps"].copy()
    assert ends >= 4 * WORLDS * 10  # 300 steps of 20-step episodes: every world reset many times


# -- the handover ---------------------------------------------------------------------------------
def handover_states(env):
    """World 0: the enemy 0.13 m right of the edge between zones 2 and 3 (x = 116.67 m), flying left at its top
    speed, so that after one step group 2 (UAVs 4-7) attacks instead of group 3 (UAVs 8-11)."""
    params = world_params(env, 0)
    uav = np.array([[20.0, 35.0 + 10 * i] for i in range(4)] + [[78.3, 35.0 + 10 * i] for i in range(4)]
                   + [[130.0, 35.0 + 10 * i] for i in range(4)])
    crossing = {"base": [10.0, 50.0], "uav_pos": uav, "enemy_pos": [116.8, 50.0], "enemy_vel": [-1.5, 0.0]}
    still = {"base": [10.0, 50.0], "uav_pos": uav, "enemy_pos": [160.0, 50.0]}
    return stack([env.core.reset_to(layout, params)[1] for layout in (crossing, still, still, still)])


def test_handover_truncates_the_old_group_and_hands_out_the_new_groups_observations():
    env = shared_env("swarm")
    env.reset(seed=0)
    _, infos = env.set_states(handover_states(env))
    np.testing.assert_array_equal(infos["uav"][:4], [8, 9, 10, 11])
    actions = env.action_space.sample()
    want_obs, want_state, want_reward, *_ = jax.device_get(core_step("swarm")(
        jax.random.PRNGKey(0), env.states, full_actions(env, infos, actions, np.random.default_rng(0)), env.params))
    obs, reward, terminated, truncated, infos = env.step(actions)
    assert int(want_state.outcome[0]) == Outcome.RUNNING
    np.testing.assert_array_equal(truncated, np.repeat([True, False, False, False], 4))
    assert not terminated.any()
    final = infos["final_info"]
    np.testing.assert_array_equal(final["handover"][:4], True)
    np.testing.assert_array_equal(final["uav"][:4], [8, 9, 10, 11])
    np.testing.assert_array_equal(final["is_backup"][:4], True)  # the old group is a backup now
    np.testing.assert_array_equal(np.stack(infos["final_obs"][:4]), want_obs[0, 8:12])  # the old group's last obs
    np.testing.assert_allclose(reward[:4], want_reward[0, 8:12], rtol=3e-7, atol=3e-7)  # the old group's reward
    np.testing.assert_array_equal(obs[:4], want_obs[0, 4:8])  # the new group's observations
    np.testing.assert_array_equal(infos["uav"][:4], [4, 5, 6, 7])
    np.testing.assert_array_equal(infos["attack_group"][:4], 1)
    np.testing.assert_array_equal(infos["steps"][:4], 1)  # the world did not reset
    np.testing.assert_array_equal(np.asarray(env.states.enemy_pos[0]), want_state.enemy_pos[0])


# -- the Gymnasium contract -----------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["group", "swarm"])
def test_batched_spaces(scenario):
    env = shared_env(scenario)
    assert isinstance(env, VectorEnv) and env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert env.num_envs == 4 * WORLDS and env.num_worlds == WORLDS
    assert env.single_observation_space.shape == (12,) and env.single_observation_space.dtype == np.float32
    assert env.observation_space.shape == (env.num_envs, 12) and env.observation_space.dtype == np.float32
    np.testing.assert_array_equal(env.observation_space.high[0], env.single_observation_space.high)
    assert env.single_action_space == spaces.Discrete(9)
    assert isinstance(env.action_space, spaces.MultiDiscrete) and env.action_space.shape == (env.num_envs,)
    obs, infos = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(infos["world"], np.repeat(np.arange(WORLDS), 4))
    np.testing.assert_array_equal(infos["slot"], np.tile(np.arange(4), WORLDS))


def test_seeding():
    env, other = shared_env("swarm"), make_vector_env("swarm", WORLDS, t_max=T_MAX)
    other.set_enemy_max_accel(ACCELS)
    a, _ = env.reset(seed=7)
    b, _ = other.reset(seed=7)
    np.testing.assert_array_equal(a, b)  # same seed, same layouts
    c, _ = env.reset(seed=8)
    assert not np.array_equal(a, c)  # another seed, other layouts
    worlds = a.reshape(WORLDS, 4, 12)
    assert all(not np.array_equal(worlds[i], worlds[j]) for i in range(WORLDS) for j in range(i))  # each world its own
    for e in range(WORLDS):  # world e's layout is core.reset of fold_in(fold_in(PRNGKey(7), e), 0), whatever N is
        fresh, _ = first_obs(env, 7, e, 0)
        np.testing.assert_allclose(worlds[e], fresh[8:12], atol=1e-5)
    # Unseeded resets after a seeded one follow from the seed (Gymnasium's np_random); a fresh env draws entropy.
    env.reset(seed=9)
    other.reset(seed=9)
    np.testing.assert_array_equal(env.reset()[0], other.reset()[0])
    fresh_a, _ = make_vector_env("swarm", WORLDS, t_max=T_MAX).reset()
    fresh_b, _ = make_vector_env("swarm", WORLDS, t_max=T_MAX).reset()
    assert not np.array_equal(fresh_a, fresh_b)


def test_enemy_max_accel_per_world():
    env = shared_env("group")
    np.testing.assert_allclose(env.enemy_max_accel, ACCELS)
    with pytest.raises(ConfigError, match="enemy_max_accel"):
        env.set_enemy_max_accel(0.5)  # above the limit the observation space was made for
    with pytest.raises(ConfigError, match="enemy_max_accel"):
        env.set_enemy_max_accel([0.1, 0.2])
    with pytest.raises(ConfigError, match="enemy_max_accel"):
        env.set_enemy_max_accel(0.0)
    np.testing.assert_allclose(env.enemy_max_accel, ACCELS)


def test_render_returns_a_frame():
    env = make_vector_env("swarm", WORLDS, t_max=T_MAX, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    env.close()
    assert env.closed


# -- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, field", [
    ({"num_worlds": 0}, "num_worlds"), ({"num_worlds": -3}, "num_worlds"), ({"num_worlds": 2.5}, "num_worlds"),
    ({"num_worlds": True}, "num_worlds"), ({"scenario": "flock"}, "scenario"), ({"action_space": "up"}, "action_space"),
    ({"groups": 0, "scenario": "swarm"}, "groups"), ({"enemy_max_accel": 0.6, "enemy_accel_limit": 0.45}, "enemy_max_accel"),
    ({"enemy_accel_limit": -1.0}, "enemy_accel_limit"), ({"drag": -1.0}, "drag"), ({"render_mode": "human"}, "render_mode"),
])
def test_bad_input_raises_config_error(kwargs, field):
    args = {"scenario": "group", "num_worlds": 2, **kwargs}
    with pytest.raises(ConfigError, match=field):
        make_vector_env(**args)


def test_bad_actions_raise():
    env = shared_env("group")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, int))
    with pytest.raises(ValueError, match="lie in"):
        env.step(np.full(env.num_envs, 9))


# -- obs_stack ------------------------------------------------------------------------------------
@functools.cache
def stacked_env(scenario: str) -> PackHuntVectorEnv:
    env = make_vector_env(scenario, WORLDS, t_max=T_MAX, obs_stack=2)
    env.set_enemy_max_accel(ACCELS)
    return env


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["group", "swarm"])
def test_stacked_observations_shift_and_restart(scenario):
    # obs [num_envs, 24]: eq. (40) now, then one step ago. Where nothing ended and no handover happened, the second
    # frame is the last step's first, exactly; an ended sub-env's final_obs carries the same shift, and its new
    # episode's two frames are equal (the first observation repeated, decision O3). The first frame is the k = 1
    # env's observation of the same worlds.
    env, plain = stacked_env(scenario), shared_env(scenario)
    assert env.single_observation_space.shape == (24,) and env.observation_space.shape == (env.num_envs, 24)
    np.testing.assert_array_equal(env.single_observation_space.high, np.tile(plain.single_observation_space.high, 2))
    obs, _ = env.reset(seed=3)
    ref, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(obs[:, :12], ref)
    np.testing.assert_array_equal(obs[:, 12:], ref)
    rng, ended_seen = np.random.default_rng(0), 0
    for _ in range(40):
        actions = rng.integers(0, 9, env.num_envs)
        new, _, terminated, truncated, infos = env.step(actions)
        ref, *_ = plain.step(actions)
        np.testing.assert_allclose(new[:, :12], ref, rtol=1e-6, atol=1e-5)
        ended = terminated | truncated
        kept = ~ended
        np.testing.assert_array_equal(new[kept, 12:], obs[kept, :12])
        for i in np.flatnonzero(ended):
            np.testing.assert_array_equal(infos["final_obs"][i][12:], obs[i, :12])
            if infos["final_info"]["outcome"][i] != Outcome.RUNNING:  # the world reset (not a handover)
                np.testing.assert_array_equal(new[i, :12], new[i, 12:])
        ended_seen += ended.sum()
        assert env.observation_space.contains(new)
        obs = new
    assert ended_seen > 0


@pytest.mark.slow
def test_a_new_attack_group_sees_its_own_past():
    # A handover in world 0: the new attack group's (UAVs 4-7) second frame is their own eq. (40) one step ago,
    # kept in the worlds' frames while they were backups, not the old group's.
    env = stacked_env("swarm")
    env.reset(seed=0)
    obs, infos = env.set_states(handover_states(env))
    np.testing.assert_array_equal(obs[:, :12], obs[:, 12:])  # fresh stacks
    before = np.asarray(env.states.frames[0, 0])  # world 0's newest frame of every UAV [12, 12]
    obs, _, _, truncated, infos = env.step(env.action_space.sample())
    assert truncated[:4].all() and list(infos["uav"][:4]) == [4, 5, 6, 7]
    np.testing.assert_array_equal(obs[:4, 12:], before[4:8])
    assert not np.array_equal(obs[:4, 12:], before[8:12])


@pytest.mark.slow
@pytest.mark.parametrize("scenario,period", [("group", 1), ("swarm", 5)])
def test_the_potential_reward_form(scenario, period):
    """reward_form='potential' pays each acting UAV omega_s suc(s') + gamma Phi(s') - Phi(s) over its (held) step,
    Phi the weighted dense terms of eq. (48) of that UAV before and after (Phi(s') = 0 after a success or exposure),
    here worked out from the worlds' states with packhunt.sim.reward; the observations are those of reward_form 'dense'."""
    env = make_vector_env(scenario, num_worlds=3, decision_period=period, reward_form="potential", gamma=0.9)
    plain = make_vector_env(scenario, num_worlds=3, decision_period=period)
    _, infos = env.reset(seed=4)
    plain.reset(seed=4)
    params = jax.tree_util.tree_map(lambda x: np.asarray(x).reshape(-1)[0], env.params)
    cfg = env.core.config
    rng = np.random.default_rng(0)
    for _ in range(6):
        before, uav = env.states, infos["uav"]
        actions = rng.integers(0, env.core.n_actions, env.num_envs)
        obs, rew, terminated, _, infos = env.step(actions)
        want_obs = plain.step(actions)[0]
        after = env.states if "final_info" not in infos else None
        if after is None:
            continue  # an episode ended: the state after is the next episode's
        world = np.repeat(np.arange(3), env.agents_per_world)

        def terms(states):
            pos = np.asarray(states.uav_pos)[world, uav]
            return reward_lib.reward_terms(pos, np.asarray(states.enemy_pos)[world], np.asarray(states.base)[world],
                                           np.asarray(states.step)[world], np.asarray(states.outcome)[world], params,
                                           cfg.dt, cfg.t_max)

        phi_now = reward_lib.potential(terms(before), params)
        want = reward_lib.potential_reward(terms(after), phi_now, terminated, 0.9, params)
        np.testing.assert_allclose(rew, want, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(obs, want_obs)
    with pytest.raises(ConfigError, match="reward_form = 'shaped' is not known"):
        make_vector_env("group", reward_form="shaped")
    with pytest.raises(ConfigError, match="gamma = 1.5 is out of range"):
        make_vector_env("group", reward_form="potential", gamma=1.5)
