"""A trained policy plays the same everywhere: greedily through PettingZoo, through the batched Gymnasium env and
through its ONNX model, built for the checkpoint (its action space, obs_stack and decision period), it gets the
outcomes and episode lengths of ``packhunt eval`` (:func:`packhunt.app.trained.actor_episode_grid`) on the same starts.

Each case is 64 starts (``packhunt eval``'s episodes 0-63 of episode seed 0, laid out by ``reset_to``) of the group
and of the swarm of 12 at enemy a_max 0.45 and 0.75, for a checkpoint that decides every 5 steps
(``bio-scratch``) and one that stacks 2 frames (``bio``, the flagship).

The reference is each of eval's episodes replayed alone (:func:`packhunt.core.evaluate.replay_episode`: its start, keys
and policy). With FMA contraction off (``--xla_cpu_max_isa=AVX``, as the batched env's bit-identity test runs)
PettingZoo and the batched env match it on every start; by default the actor's products may round by an ulp
elsewhere and a near tie go the other way, so 62 of 64 must match. Eval's batched program itself (64 lanes in one
``while_loop``) sums the network's products in another order: against it, 57 of 64 starts matched on the flagship
in the swarm at 0.75 (its own runs at 1 and at 64 lanes differ on one), every start in the seven other cases, so
that bound is ``MIN_BATCHED``. ONNX sums in another order again: where its greedy action differs from JAX's on the
same observation, the best two logits are within ``export.ARGMAX_TOLERANCE``, checked at each such decision.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.core import evaluate
from packhunt.frontends import export
from packhunt.app import trained
from packhunt.wrappers.pettingzoo import parallel_env
from packhunt.wrappers.vector import make_vector_env

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = {"period 5": ROOT / "checkpoints" / "bio-scratch", "stack 2": ROOT / "checkpoints" / "bio"}
STARTS = 64
CASES = [(name, scenario, a) for name in CHECKPOINTS for scenario in ("group", "swarm") for a in (0.45, 0.75)]
EXACT = os.environ.get("PACKHUNT_PLAY_EXACT") == "1"
MIN_MATCH = STARTS if EXACT else STARTS - 2
MIN_BATCHED = STARTS - 8


@functools.lru_cache(maxsize=None)
def learned(name: str):
    return trained.load(CHECKPOINTS[name], 0)


@functools.lru_cache(maxsize=None)
def eval_reference(name: str, scenario: str, a_max: float):
    """``packhunt eval``'s 64 episodes of seed 0: ``(starts as reset_to layouts, outcomes [64], steps [64])`` of its
    batched program (:func:`packhunt.app.trained.actor_episode_grid`), and ``(outcomes, steps)`` of each episode replayed
    alone (:func:`packhunt.core.evaluate.replay_episode`: the same start, policy and keys, in a program of its own)."""
    pol = learned(name)
    env, params = packhunt.make(scenario, enemy_max_accel=a_max)
    result = trained.actor_episode_grid(params, jax.random.PRNGKey(0), pol.actor_params, jnp.asarray([a_max], jnp.float32),
                                       env=env, actor_spec=pol.spec, mode="greedy", n_episodes=STARTS, lanes=None)
    played, greedy = pol.wrap(env), pol.policy(env, "greedy")
    layouts, replayed = [], []
    for i in range(STARTS):
        trajectory, start = evaluate.replay_episode(played, params, greedy, jax.random.PRNGKey(0), i)
        core = jax.device_get(played.core_state(start))
        layouts.append(dict(base=core.base, uav_pos=core.uav_pos, uav_vel=core.uav_vel, enemy_pos=core.enemy_pos,
                            enemy_vel=core.enemy_vel))
        replayed.append((trajectory.outcome, int(trajectory.step[-1])))  # steps of dt (a held step is k of them)
    batched = (np.asarray(result.outcome[0]), np.asarray(result.steps[0]))
    return layouts, batched, tuple(np.array(x) for x in zip(*replayed))


@functools.lru_cache(maxsize=None)
def greedy_fn(name: str):
    pol = learned(name)
    return jax.jit(lambda obs: jnp.argmax(pol.logits_fn(pol.actor_params, obs), axis=-1))


def play_pettingzoo(env, layout, choose) -> tuple[int, int]:
    """One episode from ``layout``, the acting agents' actions from ``choose(obs [A, n]) -> [A]``: (outcome, steps)."""
    obs, infos = env.reset(options={"layout": layout})
    while env.agents:
        acting = [a for a in env.agents if not infos[a]["is_backup"]]
        chosen = choose(np.stack([obs[a] for a in acting]))
        obs, _, _, _, infos = env.step({a: int(c) for a, c in zip(acting, chosen)})
    last = infos[env.possible_agents[0]]
    return ("running", "success", "exposed", "timeout").index(last["outcome"]), last["steps"]


def play_vector(name, scenario, a_max, layouts) -> tuple[np.ndarray, np.ndarray]:
    """The 64 starts as 64 worlds of the batched env, each to the end of its first episode: (outcomes, steps)."""
    env = make_vector_env(scenario, num_worlds=STARTS, checkpoint=CHECKPOINTS[name], enemy_max_accel=a_max)
    env.reset(seed=0)
    core_env, params = packhunt.make(scenario, enemy_max_accel=a_max)
    states = [core_env.reset_to(lay, params)[1] for lay in layouts]  # checked on the host: one at a time
    states = jax.tree_util.tree_map(lambda *x: np.stack(x), *states)
    obs, _ = env.set_states(states)
    outcome, steps = np.zeros(STARTS, np.int64), np.zeros(STARTS, np.int64)
    while not outcome.all():
        obs, _, terminated, truncated, infos = env.step(np.asarray(greedy_fn(name)(obs)))
        if "final_info" in infos:  # a handover ends sub-envs too, its outcome running (0): not the world's end
            final = infos["final_info"]
            for sub in np.flatnonzero(infos["_final_info"] & (final["outcome"] != 0)):
                world = infos["world"][sub]
                if outcome[world] == 0:
                    outcome[world], steps[world] = final["outcome"][sub], final["steps"][sub]
    return outcome, steps


@pytest.mark.slow
@pytest.mark.parametrize("name,scenario,a_max", CASES)
def test_pettingzoo_plays_as_eval(name, scenario, a_max):
    layouts, batched, replayed = eval_reference(name, scenario, a_max)
    env = parallel_env(scenario, checkpoint=CHECKPOINTS[name], enemy_max_accel=a_max)
    assert (env.obs_stack, env.decision_period) == (learned(name).obs_stack, learned(name).config.actor.decision_period)
    got = np.array([play_pettingzoo(env, lay, lambda o: np.asarray(greedy_fn(name)(o))) for lay in layouts])
    assert_plays_as_eval(got[:, 0], got[:, 1], batched, replayed)


def assert_plays_as_eval(outcome, steps, batched, replayed):
    """Outcomes and steps of dt of the 64 starts against eval's replayed episodes (MIN_MATCH) and its batched
    program (MIN_BATCHED)."""
    same = (outcome == replayed[0]) & (steps == replayed[1])
    assert same.sum() >= MIN_MATCH, f"{same.sum()} of {STARTS} match eval's episodes; differ at {np.flatnonzero(~same)}"
    same = (outcome == batched[0]) & (steps == batched[1])
    assert same.sum() >= MIN_BATCHED, f"{same.sum()} of {STARTS} match eval's batched run"


@pytest.mark.slow
@pytest.mark.parametrize("name,scenario,a_max", CASES)
def test_vector_env_plays_as_eval(name, scenario, a_max):
    layouts, batched, replayed = eval_reference(name, scenario, a_max)
    assert_plays_as_eval(*play_vector(name, scenario, a_max, layouts), batched, replayed)


@pytest.mark.slow
@pytest.mark.parametrize("name,scenario,a_max", CASES)
def test_onnx_plays_as_jax_but_for_near_ties(name, scenario, a_max, tmp_path):
    """ONNX's greedy actions in PettingZoo; at every decision where they differ from JAX's argmax on the same
    observation, JAX's best two logits are within ARGMAX_TOLERANCE (each such decision is recorded and checked)."""
    ort = pytest.importorskip("onnxruntime")
    export.export_checkpoint(CHECKPOINTS[name], tmp_path / "policy.onnx")
    session = ort.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    pol = learned(name)
    logits_fn = jax.jit(lambda obs: pol.logits_fn(pol.actor_params, obs))
    near_ties = []

    def choose(obs):
        chosen = session.run(["action"], {"obs": obs.astype(np.float32)})[0]
        logits = np.asarray(logits_fn(obs))
        for row, action in zip(logits, chosen):
            if action != np.argmax(row):
                near_ties.append(row.max() - row[action])
        return chosen

    layouts, _, (want_outcome, want_steps) = eval_reference(name, scenario, a_max)
    env = parallel_env(scenario, checkpoint=CHECKPOINTS[name], enemy_max_accel=a_max)
    got = np.array([play_pettingzoo(env, lay, choose) for lay in layouts])
    assert all(gap <= export.ARGMAX_TOLERANCE for gap in near_ties), near_ties
    same = (got[:, 0] == want_outcome) & (got[:, 1] == want_steps)
    # an episode may differ from eval only through a near tie (or, by default, through eval's own rounding)
    assert same.sum() >= MIN_MATCH - len(near_ties), f"{same.sum()} of {STARTS}; near ties {near_ties}"


@pytest.mark.slow
def test_pettingzoo_and_vector_match_eval_bit_for_bit(rerun_without_fma):
    """The two tests above in a process whose XLA emits no fused multiply-add: every one of the 64 starts matches."""
    if EXACT:
        pytest.skip("this is the inner run")
    returncode, output = rerun_without_fma(__file__, "PACKHUNT_PLAY_EXACT", "plays_as_eval", marks="slow")
    assert returncode == 0 and f"{2 * len(CASES)} passed" in output, output


def handover_layout():
    """A swarm of 12 whose enemy, 0.83 m right of the edge between zones 2 and 1 and flying left at 1 m/s, crosses
    it within the first held step of 5 (checked below step by step)."""
    env, params = packhunt.make("swarm")
    start = jax.device_get(env.reset(jax.random.PRNGKey(5), params)[1])
    edge = float(params.field_length) * 2 / 3
    return env, params, dict(base=start.base, uav_pos=start.uav_pos, uav_vel=start.uav_vel,
                             enemy_pos=[edge + 0.83, float(start.base[1])], enemy_vel=[-1.0, 0.0])


def plain_steps(env, params, layout, acting, n=5):
    """``n`` steps of the core with ``acting [4]`` for group 2 and 0 for the others (as eval gives backups):
    ``(attack group after each step, obs after the last [12, 12], group 2's rewards summed [4])``."""
    _, state = env.reset_to(layout, params)
    full = np.zeros(env.n_uavs, np.int32)
    full[8:12] = acting
    groups, total = [], np.zeros(4)
    for _ in range(n):
        obs, state, rew, *_ = env.step(None, state, full, params)
        groups.append(int(packhunt.sim.swarm.attack_group(state.enemy_pos[0], params.field_length, env.n_groups)))
        total += np.asarray(rew)[8:12]
    return groups, np.asarray(obs), total


@pytest.mark.slow
def test_a_handover_inside_a_held_step():
    """The enemy crosses into zone 1 at a step inside one held step of 5. PettingZoo: the 12 observations are those
    after 5 plain steps (group 1, a backup when the step began and given no action, flies id 0 once it attacks), group
    2's rewards are its 5 steps' sum. Batched env: group 2's 4 sub-envs end truncated by the handover, their final
    observation and reward are group 2's after the 5 steps, and they go on as group 1's UAVs."""
    env, params, layout = handover_layout()
    acting = np.array([0, 3, 5, 7])
    groups, want_obs, want_reward = plain_steps(env, params, layout, acting)
    assert groups == [2, 2, 2, 1, 1]  # the handover at the 4th step of dt: group 1 flies the 5th on its held id 0

    pz = parallel_env("swarm", decision_period=5)
    obs, infos = pz.reset(options={"layout": layout})
    assert infos["uav_8"]["attack_group"] == 2 and infos["uav_4"]["is_backup"]
    obs, rewards, *_, infos = pz.step({f"uav_{8 + i}": int(a) for i, a in enumerate(acting)})
    np.testing.assert_allclose(np.stack([obs[f"uav_{i}"] for i in range(12)]), want_obs, atol=1e-4)
    np.testing.assert_allclose([rewards[f"uav_{8 + i}"] for i in range(4)], want_reward, rtol=1e-5)
    assert infos["uav_4"]["attack_group"] == 1 and infos["uav_0"]["steps"] == 5

    vec = make_vector_env("swarm", num_worlds=1, decision_period=5)
    vec.reset(seed=0)
    obs, infos = vec.set_states(jax.tree_util.tree_map(lambda x: np.asarray(x)[None], env.reset_to(layout, params)[1]))
    assert list(infos["uav"]) == [8, 9, 10, 11]
    obs, reward, terminated, truncated, infos = vec.step(acting)
    assert infos["handover"].all() and truncated.all() and not terminated.any()
    np.testing.assert_array_equal(infos["final_info"]["uav"], [8, 9, 10, 11])
    np.testing.assert_allclose(np.stack(infos["final_obs"]), want_obs[8:12], atol=1e-4)
    np.testing.assert_allclose(reward, want_reward, rtol=1e-5)
    np.testing.assert_array_equal(infos["uav"], [4, 5, 6, 7])
    np.testing.assert_allclose(obs, want_obs[4:8], atol=1e-4)
    assert (infos["steps"] == 5).all()


if __name__ == "__main__":  # the counts behind the bounds above: .venv/bin/python tests/test_play_everywhere.py
    for case in CASES:
        lays, (batch_outcome, batch_steps), (replay_outcome, replay_steps) = eval_reference(*case)
        zoo = parallel_env(case[1], checkpoint=CHECKPOINTS[case[0]], enemy_max_accel=case[2])
        played = np.array([play_pettingzoo(zoo, lay, lambda o, n=case[0]: np.asarray(greedy_fn(n)(o))) for lay in lays])
        vec_outcome, vec_steps = play_vector(*case, lays)

        def count(outcome, steps, want_outcome, want_steps):
            return int(((outcome == want_outcome) & (steps == want_steps)).sum())

        print(*case, "of 64 matching: eval's batched run vs its replayed episodes",
              count(batch_outcome, batch_steps, replay_outcome, replay_steps),
              "| PettingZoo vs replayed", count(played[:, 0], played[:, 1], replay_outcome, replay_steps),
              "vs batched", count(played[:, 0], played[:, 1], batch_outcome, batch_steps),
              "| batched env vs replayed", count(vec_outcome, vec_steps, replay_outcome, replay_steps),
              "vs batched", count(vec_outcome, vec_steps, batch_outcome, batch_steps), flush=True)
