"""The outcome rules of eqs (1)-(3): the function itself, its codes and names, and hand-built episodes through the
env (success, exposure and the timeout, and which wins on one step; in a swarm, UAVs of any group count)."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt.sim.outcome import OUTCOME_NAMES, Outcome, outcome, outcome_name, uavs_in_range

from env_helpers import FAR_UAVS, around, env_and_params, jitted_step, step1, swarm_layout, void

ENEMY = jnp.array([50.0, 50.0])
BASE = jnp.array([10.0, 50.0])


def ring(radius, n=4):
    # n UAVs on a circle of the given radius round the enemy
    ang = jnp.arange(n) * 2 * jnp.pi / n
    return ENEMY + radius * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)


def test_attack_range_is_inclusive():
    # eq. (1) uses <=: four UAVs at 4.999 m count; one pushed to 5.5 m leaves three
    assert int(uavs_in_range(ring(4.999), ENEMY, 5.0)) == 4
    pos = ring(4.999).at[0].set(ENEMY + jnp.array([5.5, 0.0]))
    assert int(uavs_in_range(pos, ENEMY, 5.0)) == 3
    assert int(outcome(pos, ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING


def test_success_needs_four():
    assert int(outcome(ring(3.0), ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.SUCCESS
    assert int(outcome(ring(3.0, 3), ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING


def test_exposure_is_strict_and_loses_to_success():
    far = ring(30.0)
    # enemy exactly 5 m from the base: eq. (2) holds (>=), not exposed
    assert int(outcome(far, BASE + jnp.array([5.0, 0.0]), BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING
    assert int(outcome(far, BASE + jnp.array([4.9, 0.0]), BASE, 1, 100, 5.0, 5.0)) == Outcome.EXPOSED
    # both on the same step: success wins
    enemy = BASE + jnp.array([4.9, 0.0])
    around = enemy + ring(2.0) - ENEMY
    assert int(outcome(around, enemy, BASE, 1, 100, 5.0, 5.0)) == Outcome.SUCCESS


def test_timeout_at_max_steps():
    far = ring(30.0)
    assert int(outcome(far, ENEMY, BASE, 99, 100, 5.0, 5.0)) == Outcome.RUNNING
    assert int(outcome(far, ENEMY, BASE, 100, 100, 5.0, 5.0)) == Outcome.TIMEOUT
    # success on the last step is success, not timeout
    assert int(outcome(ring(3.0), ENEMY, BASE, 100, 100, 5.0, 5.0)) == Outcome.SUCCESS


# -- the codes and their names ----------------------------------------------------------------------
def test_outcome_is_one_exported_enum_of_codes_and_names():
    import packhunt

    assert packhunt.Outcome is Outcome and "Outcome" in packhunt.__all__
    assert [(o.name, int(o)) for o in Outcome] == [("RUNNING", 0), ("SUCCESS", 1), ("EXPOSED", 2), ("TIMEOUT", 3)]
    for o in Outcome:
        assert outcome_name(o) == outcome_name(int(o)) == outcome_name(np.int32(o)) == o.name.lower()
        assert OUTCOME_NAMES[int(o)] == o.name.lower() and Outcome(o.name.lower()) is o and Outcome(int(o)) is o
    with pytest.raises(ValueError):
        outcome_name(4)
    with pytest.raises(ValueError):
        Outcome("SUCCESS")  # the names are lower case, as every string of an outcome is


def test_a_code_equals_its_int_and_its_name():
    """The old string compare (PettingZoo's ``infos[a]["outcome"] == "success"``) keeps working; a code hashes as
    its int, so ``OUTCOME_NAMES[code]`` and sets of codes work, and arrays compare element-wise either way round."""
    for o in Outcome:
        others = [p for p in Outcome if p is not o]
        assert o == int(o) and o == o.name.lower() and not o != o.name.lower() and o != "SUCCESS"
        assert all(o != p.name.lower() and not o == p.name.lower() and o != int(p) for p in others)
        assert hash(o) == hash(int(o)) and {o: 1}[int(o)] == 1 and o.name.lower() in (o,)
        assert o == np.int32(o) and np.int32(o) == o and str(o) == str(int(o))
    codes = np.array([0, 1, 2, 3], np.int32)
    np.testing.assert_array_equal(codes == Outcome.EXPOSED, [False, False, True, False])
    np.testing.assert_array_equal(Outcome.EXPOSED == codes, [False, False, True, False])
    np.testing.assert_array_equal(Outcome.EXPOSED != jnp.asarray(codes), [True, True, False, True])


def test_import_packhunt_stays_light():
    """``import packhunt`` (and so ``packhunt.Outcome``) loads neither a wrapper's dependencies nor torch."""
    code = ("import sys, packhunt; packhunt.Outcome; "
            "print(sorted(m for m in ('pettingzoo', 'gymnasium', 'torch', 'stable_baselines3', 'ray') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert result.stdout.strip() == "[]"


# -- hand-built episodes --------------------------------------------------------------------------

def test_four_uavs_in_range_succeed_after_the_step():
    env, params = env_and_params("group")
    enemy = [60.0, 50.0]
    obs, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": around(enemy, 1.0), "enemy_pos": enemy}, params)
    # At t = 0 nothing has been checked yet.
    assert int(state.outcome) == Outcome.RUNNING and int(state.step) == 0
    _, nxt, rew, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.SUCCESS == int(info["outcome"])
    assert bool(terminated) and not bool(truncated)
    assert int(info["uavs_in_range"]) == 4
    np.testing.assert_array_equal(info["reward_terms"]["suc"], 1.0)


def test_three_uavs_in_range_do_not_succeed():
    env, params = env_and_params("group")
    enemy = [60.0, 50.0]
    uavs = around(enemy, 1.0)
    uavs[3] = [60.0, 56.5]  # the fourth just outside 5 m (it can move 0.2 m in a step at most)
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": uavs, "enemy_pos": enemy}, params)
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.RUNNING
    assert not bool(terminated) and not bool(truncated)
    assert int(info["uavs_in_range"]) == 3


def test_outcome_is_checked_on_the_state_after_the_step():
    env, params = env_and_params("group")
    enemy = np.array([60.0, 50.0])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    vmax = float(params.max_speed)
    approach, retreat = env.action_names.index("approach"), env.action_names.index("retreat")
    # 5.1 m away, closing at v_max: in range only after the step.
    inbound = {
        "base": [10.0, 50.0],
        "uav_pos": (enemy + 5.1 * dirs).tolist(),
        "uav_vel": (-vmax * dirs).tolist(),
        "enemy_pos": enemy.tolist(),
    }
    _, state = env.reset_to(inbound, params)
    _, nxt, _, terminated, _, info = step1(env, params, state, np.full(4, approach))
    assert int(nxt.outcome) == Outcome.SUCCESS and bool(terminated)
    # 4.9 m away, leaving at v_max: in range only before the step.
    outbound = dict(inbound, uav_pos=(enemy + 4.9 * dirs).tolist(), uav_vel=(vmax * dirs).tolist())
    _, state = env.reset_to(outbound, params)
    _, nxt, _, terminated, _, info = step1(env, params, state, np.full(4, retreat))
    assert int(nxt.outcome) == Outcome.RUNNING and not bool(terminated)
    assert int(info["uavs_in_range"]) == 0


def test_enemy_near_base_is_exposed():
    env, params = env_and_params("group")
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [12.0, 50.0]}, params)
    assert int(state.outcome) == Outcome.RUNNING
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.EXPOSED
    assert bool(terminated) and not bool(truncated)
    np.testing.assert_array_equal(info["reward_terms"]["suc"], -1.0)
    # Just outside the detection range and held there (enemy at rest, 0.02 m of motion): still running.
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [15.5, 50.0]}, params)
    _, nxt, _, terminated, _, _ = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.RUNNING and not bool(terminated)


def test_success_wins_over_exposure_on_the_same_step():
    env, params = env_and_params("group")
    enemy = [12.0, 50.0]
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": around(enemy, 1.0), "enemy_pos": enemy}, params)
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(nxt.outcome) == Outcome.SUCCESS
    assert bool(terminated) and not bool(truncated)
    assert float(np.linalg.norm(np.asarray(nxt.enemy_pos) - np.asarray(nxt.base))) < float(params.detect_range)


def test_timeout_truncates():
    env, params = env_and_params("group", 2.0)
    _, state = env.reset_to({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [60.0, 90.0]}, params)
    step = jitted_step("group", 2.0)
    key = jax.random.PRNGKey(0)
    for t in range(1, env.max_steps + 1):
        _, state, _, terminated, truncated, info = step(key, state, jnp.asarray(void(env)), params)
        assert not bool(terminated)
        if t < env.max_steps:
            assert int(state.outcome) == Outcome.RUNNING and not bool(truncated), t
    assert int(state.step) == 10
    np.testing.assert_allclose(float(info["time"]), 2.0, rtol=1e-6)
    assert int(state.outcome) == Outcome.TIMEOUT
    assert bool(truncated) and not bool(terminated)
    np.testing.assert_array_equal(info["reward_terms"]["suc"], float(params.timeout_score))


def test_success_and_exposure_beat_the_timeout():
    env, params = env_and_params("group", 2.0)
    enemy = [60.0, 50.0]
    for layout, expected in (
        ({"base": [10.0, 50.0], "uav_pos": around(enemy, 1.0), "enemy_pos": enemy}, Outcome.SUCCESS),
        ({"base": [10.0, 50.0], "uav_pos": FAR_UAVS, "enemy_pos": [12.0, 50.0]}, Outcome.EXPOSED),
    ):
        _, state = env.reset_to(layout, params)
        state = state.replace(step=jnp.int32(env.max_steps - 1))
        _, nxt, _, terminated, truncated, _ = step1(env, params, state, void(env))
        assert int(nxt.outcome) == expected
        assert bool(terminated) and not bool(truncated)


# -- swarm success across groups ------------------------------------------------------------------
def test_swarm_success_counts_uavs_of_two_groups():
    env, params = env_and_params("swarm")
    enemy = (100.0, 50.0)
    _, state = env.reset_to(swarm_layout(enemy, [0, 1, 4, 5]), params)
    _, nxt, _, terminated, truncated, info = step1(env, params, state, void(env))
    assert int(info["uavs_in_range"]) == 4
    assert int(nxt.outcome) == Outcome.SUCCESS and bool(terminated) and not bool(truncated)
    # Three, from two groups, are not enough.
    _, state = env.reset_to(swarm_layout(enemy, [0, 1, 4]), params)
    _, nxt, _, terminated, _, info = step1(env, params, state, void(env))
    assert int(info["uavs_in_range"]) == 3
    assert int(nxt.outcome) == Outcome.RUNNING and not bool(terminated)
