"""The PettingZoo wrapper: PettingZoo's own API and seed tests, spaces that hold every reachable
observation (random play, hand-built extreme layouts, a policy flying to the corners), rendering,
the swarm's ignored backup actions, episode ends and parameter errors."""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from packhunt import ConfigError, Outcome
from packhunt.wrappers.pettingzoo import parallel_env
from packhunt.wrappers.spaces import RELATIVE_MARGIN, observation_bounds
from packhunt.core.scripted import get_policy
from packhunt.sim.outcome import outcome, outcome_name

SCRATCH = Path(__file__).resolve().parents[1] / "checkpoints" / "bio-scratch"  # decides every 5 steps of dt
CONFIGS = [("group", "bio"), ("group", "original"), ("swarm", "bio"), ("swarm", "original")]
RANDOM_STEPS_PER_CONFIG = 2_500  # 10,000 over the four configs
# matplotlib's tab10 colours of groups 1-3 and the enemy's red (see viz.plots).
GROUP_RGB = [(31, 119, 180), (44, 160, 44), (255, 127, 14)]
ENEMY_RGB = (214, 39, 40)


@functools.cache
def shared_env(scenario, action_space, **params):
    """One env per config for the tests that only reset and step it (compiled programs are shared anyway)."""
    return parallel_env(scenario, action_space=action_space, **params)


def action_id(env, name):
    return env.core.action_names.index(name)


def assert_obs_in_spaces(env, observations):
    for agent, obs in observations.items():
        space = env.observation_space(agent)
        assert space.contains(obs), (agent, obs, space.high)


# -- PettingZoo's checks ------------------------------------------------------------------------
@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("scenario, action_space", CONFIGS)
def test_pettingzoo_api_and_seed_tests(scenario, action_space):
    parallel_api_test(parallel_env(scenario, action_space=action_space), num_cycles=30)
    parallel_seed_test(lambda: parallel_env(scenario, action_space=action_space))


@pytest.mark.slow
@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("scenario", ["group", "swarm"])
def test_pettingzoo_api_and_seed_tests_with_a_decision_period(scenario):
    """A step holds the actions for 5 steps of dt; t_max = 3 s (15 steps, 3 decisions) ends episodes in the test."""
    parallel_api_test(parallel_env(scenario, decision_period=5, obs_stack=2, t_max=3.0), num_cycles=20)
    parallel_seed_test(lambda: parallel_env(scenario, decision_period=5))


def test_a_held_step_is_k_steps_and_a_checkpoint_sets_the_period():
    """One step of decision_period 5 is 5 steps of dt with the same actions: the same observation and steps as five
    steps of a period-1 env, the rewards summed; checkpoint= reads the period and rejects another."""
    held, plain = parallel_env("group", decision_period=5), parallel_env("group")
    held.reset(seed=4), plain.reset(seed=4)
    actions = {"uav_0": 0, "uav_1": 3, "uav_2": 5, "uav_3": 7}
    obs, rew, *_, infos = held.step(actions)
    total = 0.0
    for _ in range(5):
        want, plain_rew, *_, plain_infos = plain.step(actions)
        total += plain_rew["uav_1"]
    assert infos["uav_0"]["steps"] == plain_infos["uav_0"]["steps"] == 5
    np.testing.assert_allclose(obs["uav_2"], want["uav_2"], atol=1e-5)
    assert rew["uav_1"] == pytest.approx(total, rel=1e-5)
    assert parallel_env("group", checkpoint=SCRATCH).decision_period == 5
    with pytest.raises(ConfigError, match="decision_period = 2 differs from checkpoint"):
        parallel_env("group", decision_period=2, checkpoint=SCRATCH)
    with pytest.raises(ConfigError, match="decision_period = 0 is out of range"):
        parallel_env("group", decision_period=0)


@pytest.mark.filterwarnings("error")
def test_pettingzoo_api_test_through_episode_ends():
    """t_max = 2 s is 10 steps: the API test sees every agent truncated and removed, twice."""
    parallel_api_test(parallel_env("group", action_space="original", t_max=2.0), num_cycles=25)


def test_same_seed_same_episode_and_unseeded_resets_follow_the_seed():
    """Two envs reset with one seed (then unseeded) step alike; another seed differs."""
    env_a, env_b = parallel_env("swarm"), parallel_env("swarm")
    for env in (env_a, env_b):
        env.reset(seed=3)
    for seed in (None, None):
        obs_a, _ = env_a.reset(seed=seed)
        obs_b, _ = env_b.reset(seed=seed)
        rng = np.random.default_rng(0)
        for _ in range(20):
            actions = {agent: int(rng.integers(9)) for agent in env_a.agents}
            out_a, out_b = env_a.step(actions), env_b.step(actions)
            for dict_a, dict_b in zip(out_a, out_b):
                assert dict_a.keys() == dict_b.keys()
                for agent in dict_a:
                    np.testing.assert_array_equal(dict_a[agent], dict_b[agent])
        np.testing.assert_array_equal(env_a.state(), env_b.state())
    first, _ = env_a.reset(seed=3)
    other, _ = env_a.reset(seed=4)
    assert not np.array_equal(first["uav_0"], other["uav_0"])
    # reset(seed=s) is the core's reset(PRNGKey(s)) (run here op by op, hence the tolerance).
    core_obs = env_a.core.reset(jax.random.PRNGKey(3), env_a.params)[0]
    np.testing.assert_allclose(np.stack([first[a] for a in env_a.possible_agents]), core_obs, atol=1e-4)


# -- spaces -------------------------------------------------------------------------------------
@pytest.mark.parametrize("scenario, action_space", CONFIGS)
def test_spaces_are_fixed_objects_with_finite_bounds(scenario, action_space):
    env = shared_env(scenario, action_space)
    k = 12 if scenario == "swarm" else 4
    assert env.possible_agents == [f"uav_{i}" for i in range(k)]
    for agent in env.possible_agents:
        obs_space, act_space = env.observation_space(agent), env.action_space(agent)
        assert obs_space is env.observation_space(agent) and act_space is env.action_space(agent)
        assert obs_space.shape == (12,) and obs_space.dtype == np.float32
        assert np.all(np.isfinite(obs_space.low)) and np.all(obs_space.high > 0)
        assert act_space.n == (9 if action_space == "bio" else 5)
    length = 175.0 if scenario == "swarm" else 100.0
    # Field 100 (or 175) x 100 m; v_max = 0.3 / 0.3 = 1 m/s, v_max^enemy = 0.45 / 0.3 = 1.5 m/s.
    expected = np.array([length, 100.0, 2.5, 2.5] + [length, 100.0] * 4) * (1 + RELATIVE_MARGIN)
    np.testing.assert_allclose(env.observation_space("uav_0").high, expected, rtol=1e-6)
    assert env.state_space.shape == (23 * (k // 4),)


@pytest.mark.parametrize("scenario, action_space", CONFIGS)
def test_random_play_stays_in_the_spaces(scenario, action_space):
    """2,500 random steps per config (10,000 in all), episodes restarting as they end."""
    env = shared_env(scenario, action_space)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(100 + i)
    observations, _ = env.reset(seed=11)
    episodes = 1
    for step in range(RANDOM_STEPS_PER_CONFIG):
        if not env.agents:
            observations, _ = env.reset()
            episodes += 1
        assert_obs_in_spaces(env, observations)
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
        assert all(type(r) is float and np.isfinite(r) for r in rewards.values())
        assert all(type(t) is bool for t in (*terminations.values(), *truncations.values()))
        if step % 25 == 0 or not env.agents:
            assert env.state_space.contains(env.state())
    assert_obs_in_spaces(env, observations)
    assert episodes >= 2  # some episodes ended and were restarted


def corner_layout(length, width, v_max, v_max_enemy, axis):
    """The UAVs in the four corners, the enemy and the base in the far one: every observed position
    difference reaches the field's side; the UAVs fly at full speed against the enemy along ``axis``."""
    direction = np.eye(2)[axis]
    return {
        "base": [length, width],
        "uav_pos": [[0.0, 0.0], [length, width], [0.0, width], [length, 0.0]],
        "uav_vel": [list(-v_max * direction), list(v_max * direction), list(-v_max * direction), [0.0, 0.0]],
        "enemy_pos": [length, width],
        "enemy_vel": list(v_max_enemy * direction),
    }


def test_extreme_layouts_reach_the_bounds_and_stay_inside():
    env = shared_env("group", "original")
    params = env.params
    bounds = env.observation_space("uav_0").high
    largest = np.zeros(12)
    for axis in (0, 1):
        layout = corner_layout(100.0, 100.0, float(params.max_speed), float(params.enemy_max_speed), axis)
        observations, _ = env.reset(options={"layout": layout})
        assert_obs_in_spaces(env, observations)
        largest = np.maximum(largest, np.abs(np.stack(list(observations.values()))).max(axis=0))
        # Every UAV pushes on out through its walls.
        push = {"uav_0": "left", "uav_1": "right", "uav_2": "up", "uav_3": "down"}
        for _ in range(3):
            observations, *_ = env.step({agent: action_id(env, name) for agent, name in push.items()
                                         if agent in env.agents})
            assert_obs_in_spaces(env, observations)
            if not env.agents:
                break
    # The bounds are tight: every component reaches its bound (less the margin) in these layouts.
    np.testing.assert_allclose(largest, bounds / (1 + RELATIVE_MARGIN), rtol=1e-5)


def toward(env, position, corner):
    """The original action that thrusts (at max_accel) along the axis with more of the way to ``corner``
    left; in the corner, on into its wall."""
    gap = np.asarray(corner) - position
    axis = int(np.argmax(np.abs(gap)))
    positive = gap[axis] > 0 if gap[axis] != 0 else corner[axis] > 0
    return action_id(env, (("left", "right"), ("down", "up"))[axis][int(positive)])


def test_flying_to_the_corners_at_full_thrust_stays_inside():
    """uav_0 and uav_1 fly to (0, 0), uav_2 and uav_3 to (L, W) at full thrust (v_max = 2 m/s) and
    push on into the walls there; a slow enemy keeps the episode going."""
    env = shared_env("group", "original", max_accel=0.6, enemy_max_accel=0.05)
    observations, _ = env.reset(seed=5)
    corners = [(0.0, 0.0)] * 2 + [(100.0, 100.0)] * 2
    fastest = 0.0
    for _ in range(400):
        positions, velocities = env.state()[:8].reshape(4, 2), env.state()[8:16].reshape(4, 2)
        fastest = max(fastest, float(np.linalg.norm(velocities, axis=1).max()))
        actions = {agent: toward(env, positions[i], corners[i]) for i, agent in enumerate(env.possible_agents)}
        observations, *_ = env.step(actions)
        assert_obs_in_spaces(env, observations)
        assert env.agents, "the slow enemy should not reach the base"
    assert fastest > 0.99 * 2.0
    # uav_0's 2nd and 3rd mates (uav_2, uav_3; obs 8:12) are a field's length and width away.
    np.testing.assert_array_equal(observations["uav_0"][6:12], [0.0, 0.0, 100.0, 100.0, 100.0, 100.0])


def test_starts_outside_the_field_are_covered():
    """With base_y < enemy_y_noise the enemy can start below the field; the spaces allow for it."""
    overrides = {"base_y": 12.0, "enemy_y_noise": 20.0, "uav_spacing": 2.0, "uav_noise": 1.0}
    env = shared_env("group", "bio", **overrides)
    assert env.observation_space("uav_0").high[1] > 100.0 * (1 + RELATIVE_MARGIN)
    below = 0
    for seed in range(12):
        observations, _ = env.reset(seed=seed)
        assert_obs_in_spaces(env, observations)
        below += bool(env.state()[17] < 0)  # the enemy's y
    assert below > 0


def test_observation_bounds_follow_the_params():
    env = parallel_env("group", max_accel=0.6, drag=0.2, enemy_max_accel=0.2, field_length=80.0)
    high = env.observation_space("uav_0").high
    np.testing.assert_allclose(high[:4], np.array([80.0, 100.0, 4.0, 4.0]) * (1 + RELATIVE_MARGIN), rtol=1e-6)
    np.testing.assert_allclose(high, observation_bounds(env.params, "group", 1))


# -- steps, roles, episode ends ---------------------------------------------------------------------
def test_backup_uavs_actions_are_ignored():
    env = shared_env("swarm", "bio")
    _, infos = env.reset(seed=0)
    attack_group = infos["uav_0"]["attack_group"]
    backups = [a for a in env.possible_agents if infos[a]["is_backup"]]
    attackers = [a for a in env.possible_agents if not infos[a]["is_backup"]]
    assert attack_group == 2 and backups == [f"uav_{i}" for i in range(8)] and len(attackers) == 4
    approach, retreat = action_id(env, "approach"), action_id(env, "retreat")

    def after_one_step(changed):
        env.reset(seed=0)
        actions = dict.fromkeys(env.possible_agents, approach)
        actions.update(dict.fromkeys(changed, retreat))
        observations, _, _, _, infos = env.step(actions)
        return env.state(), observations, infos

    reference, ref_obs, step_infos = after_one_step([])
    changed_backups, backup_obs, _ = after_one_step(backups)
    np.testing.assert_array_equal(changed_backups, reference)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(backup_obs[agent], ref_obs[agent])
    assert all(step_infos[a]["is_backup"] for a in backups)
    assert not any(step_infos[a]["is_backup"] for a in attackers)
    changed_attacker, _, _ = after_one_step(attackers[:1])
    assert not np.array_equal(changed_attacker, reference)


def test_missing_agents_take_the_void_action_and_bad_actions_raise():
    env = shared_env("group", "bio")
    env.reset(seed=2)
    partial = env.step({"uav_1": action_id(env, "approach")})[0]
    env.reset(seed=2)
    explicit = env.step({"uav_0": action_id(env, "void"), "uav_1": action_id(env, "approach"),
                         "uav_2": action_id(env, "void"), "uav_3": action_id(env, "void")})[0]
    for agent in env.possible_agents:
        np.testing.assert_array_equal(partial[agent], explicit[agent])
    with pytest.raises(ValueError, match="uav_0"):
        env.step({"uav_0": 9})
    with pytest.raises(ValueError, match="uav_7"):
        env.step({"uav_7": 0})


def test_timeout_truncates_every_agent_and_ends_the_episode():
    env = shared_env("group", "original", t_max=2.0)
    env.reset(seed=0)
    for _ in range(10):
        _, _, terminations, truncations, infos = env.step({})
    assert env.agents == []
    assert all(truncations.values()) and not any(terminations.values()) and len(truncations) == 4
    assert {info["outcome"] for info in infos.values()} == {Outcome.TIMEOUT}
    assert {info["outcome_name"] for info in infos.values()} == {"timeout"}
    assert all(info["outcome"] == "timeout" for info in infos.values())  # the old string compare
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_exposure_terminates_every_agent():
    env = shared_env("group", "original")
    layout = {"base": [10.0, 50.0], "uav_pos": [[90.0, 10.0], [90.0, 20.0], [95.0, 10.0], [95.0, 20.0]],
              "enemy_pos": [15.1, 50.0], "enemy_vel": [-1.0, 0.0]}
    _, infos = env.reset(options={"layout": layout})
    assert "outcome" not in infos["uav_0"]
    _, _, terminations, truncations, infos = env.step({})
    assert all(terminations.values()) and not any(truncations.values())
    assert infos["uav_3"]["outcome"] == "exposed" and env.agents == []  # the old string compare
    assert infos["uav_3"]["outcome"] == Outcome.EXPOSED == 2 and infos["uav_3"]["outcome_name"] == "exposed"



def play_to_the_end(env, policy_name, seed):
    """One episode of ``env`` under a scripted policy (:mod:`packhunt.core.scripted`, on the wrapper's JAX state) to its
    end: ``(terminations, truncations, infos)`` of the last step, the core's final state and the outcome code
    eqs. (1)-(3) give for that state (:func:`packhunt.sim.outcome.outcome`)."""
    policy = jax.jit(get_policy(policy_name, env.core))
    env.reset(seed=seed)
    while env.agents:
        actions = np.asarray(policy(None, env._state, env.params))
        _, _, terminations, truncations, infos = env.step(dict(zip(env.possible_agents, actions.tolist())))
    state, params = env._state, env.params
    code = outcome(state.uav_pos, state.enemy_pos, state.base, state.step, env.core.config.max_steps,
                   params.attack_range, params.detect_range)
    return terminations, truncations, infos, Outcome(int(code))


# (scenario, action space, params, scripted policy, the outcome the episode is meant to cover)
SCRIPTED_EPISODES = [("swarm", "bio", {}, "formation", Outcome.SUCCESS),
                     ("group", "bio", {}, "constant:void", Outcome.EXPOSED),
                     ("group", "original", {"t_max": 2.0}, "formation", Outcome.TIMEOUT)]


@pytest.mark.parametrize("scenario, action_space, params, policy_name, covers", SCRIPTED_EPISODES)
def test_the_outcome_of_a_scripted_episode_is_the_enum_code_and_its_name(scenario, action_space, params, policy_name,
                                                                         covers):
    """At the end of a whole episode every agent's ``outcome`` is the :class:`packhunt.Outcome` of the final state
    (eqs. 1-3 on it), equal to its int and to its name (the old string), ``outcome_name`` that name; the
    terminations and truncations follow from the code (W6)."""
    env = shared_env(scenario, action_space, **params)
    terminations, truncations, infos, code = play_to_the_end(env, policy_name, seed=0)
    assert code == covers, f"the scripted episode ended {code!r}, not {covers!r}: it no longer covers that outcome"
    name = code.name.lower()
    others = [o.name.lower() for o in Outcome if o != code]
    assert set(infos) == set(env.possible_agents)
    for agent, info in infos.items():
        assert type(info["outcome"]) is Outcome and info["outcome"] is code and info["outcome"] == int(code)
        assert info["outcome_name"] == name == outcome_name(int(code))
        assert info["outcome"] == name and not any(info["outcome"] == other for other in others)  # the old compare
        assert Outcome(info["outcome_name"]) is code
        assert terminations[agent] == (code in (Outcome.SUCCESS, Outcome.EXPOSED))
        assert truncations[agent] == (code == Outcome.TIMEOUT)


def test_infos_count_groups_and_uavs_from_0():
    """``attack_group`` a is the zone ``[a L / G, (a + 1) L / G)`` holding the enemy, counted from 0 at x = 0, and
    ``uav_i`` is UAV i of group i // 4: the backups are the agents of every other group. With no thrust the enemy
    flies through every zone to the base."""
    env = shared_env("swarm", "bio")
    zone = float(env.params.field_length) / env.core.n_groups
    _, infos = env.reset(seed=0)
    seen = set()
    while True:
        attack_group = int(float(env._state.enemy_pos[0]) // zone)
        seen.add(attack_group)
        for i, agent in enumerate(env.possible_agents):
            assert agent == f"uav_{i}" and infos[agent]["attack_group"] == attack_group
            assert infos[agent]["is_backup"] == (i // 4 != attack_group)
        if not env.agents:
            break
        _, _, _, _, infos = env.step({})
    assert seen == set(range(env.core.n_groups))

# -- render, state, errors ------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["group", "swarm"])
def test_render_rgb_array_draws_the_field(scenario):
    env = parallel_env(scenario, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step({agent: 0 for agent in env.agents})
    frame = env.render()
    env.close()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and min(frame.shape[:2]) > 200
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert len(colours) > 20
    groups = 3 if scenario == "swarm" else 1
    for rgb in GROUP_RGB[:groups] + [ENEMY_RGB]:
        assert rgb in colours, rgb


def test_render_without_a_mode_warns_and_returns_none():
    env = shared_env("group", "bio")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert env.render() is None


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"drag": -1.0}, "drag"),
        ({"enemy_max_accel": 0.0}, "enemy_max_accel"),
        ({"no_such_param": 1.0}, "no_such_param"),
        ({"scenario": "group", "groups": 2}, "groups"),
        ({"action_space": "joystick"}, "action_space"),
        ({"render_mode": "ansi"}, "render_mode"),
    ],
)
def test_bad_parameters_raise_config_error_naming_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        parallel_env(**kwargs)


@pytest.mark.parametrize("copier", ["pickle", "deepcopy"])
def test_copies_draw_their_own_layouts_and_seeds_stay_deterministic(copier):
    # SuperSuit's vector envs copy one env by pickling it: each copy must draw fresh entropy at an unseeded reset,
    # or 8 copies play one layout 8 times. A seeded reset is the same on every copy.
    import copy
    import pickle

    env = parallel_env("group")
    env.reset(seed=0)
    make_copy = (lambda e: pickle.loads(pickle.dumps(e))) if copier == "pickle" else copy.deepcopy
    copies = [make_copy(env) for _ in range(8)]
    firsts = {tuple(c.reset()[0]["uav_0"].tolist()) for c in copies}
    assert len(firsts) == 8
    seeded = [c.reset(seed=5)[0]["uav_0"] for c in copies[:2]] + [env.reset(seed=5)[0]["uav_0"]]
    np.testing.assert_array_equal(seeded[0], seeded[1])
    np.testing.assert_array_equal(seeded[0], seeded[2])


def test_render_accepts_a_mode_argument():
    # RLlib's ParallelPettingZooEnv calls render(mode); the env's own render_mode decides.
    env = parallel_env("group", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render("rgb_array")
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    np.testing.assert_array_equal(frame, env.render())
