"""Batched episodes: the lane queue, the sweep grid, the CLI's grid and its files."""

import csv
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import packhunt
from packhunt.core import evaluate
from packhunt.app import trained
from packhunt.frontends.cli import main
from packhunt.app.results import parse_values
from packhunt.core.evaluate import evaluate_grid, run_episodes, run_episodes_grid
from packhunt.params import ConfigError
from packhunt.core.scripted import get_policy

ROOT = Path(__file__).resolve().parents[1]


# env, policy, n_episodes and lanes static: equal envs and the same policy reuse one compiled program.
_RUN = jax.jit(run_episodes, static_argnums=(0, 2, 4, 5))


def _run(env, params, policy, n, lanes=None, seed=0):
    res = _RUN(env, params, policy, jax.random.PRNGKey(seed), n, lanes)
    return np.asarray(res.outcome), np.asarray(res.steps)


@pytest.mark.slow
def test_lanes_do_not_change_any_episode():
    # 24 episodes through 24 and 5 lanes: episode i's layout and keys depend on i alone, so every
    # outcome and length is the same (formation has no matrix products to round differently). Episode 3,
    # replayed alone with env.reset and env.step from the same keys, ends the same way after the same steps.
    env, params = packhunt.make("group", enemy_max_accel=0.7)
    policy = get_policy("formation", env)
    ref = _run(env, params, policy, 24, lanes=24, seed=4)
    got = _run(env, params, policy, 24, lanes=5, seed=4)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert np.all(ref[0] != packhunt.Outcome.RUNNING) and np.all(ref[1] >= 1)
    key = jax.random.fold_in(jax.random.PRNGKey(4), 3)
    _, state = env.reset(jax.random.fold_in(key, 0), params)
    step = jax.jit(lambda k, s: env.step(k, s, policy(k, s, params), params))
    while int(state.outcome) == packhunt.Outcome.RUNNING:
        _, state, *_ = step(jax.random.fold_in(jax.random.fold_in(key, 1), state.step), state)
    assert int(state.outcome) == ref[0][3] and int(state.step) == ref[1][3]


@pytest.mark.parametrize("scenario,groups", [("group", 1), ("swarm", 3)])
@pytest.mark.slow
def test_grid_equals_cells_run_one_by_one(scenario, groups):
    env, params = packhunt.make(scenario, groups=groups)
    policy = get_policy("formation", env)
    accels = [0.45, 0.8]
    grid = run_episodes_grid(env, params, policy, jax.random.PRNGKey(1), 16, "enemy_max_accel", accels)
    for i, a in enumerate(accels):  # one compiled program for both cells (params are an argument)
        one = _run(env, params.replace(enemy_max_accel=a), policy, 16, seed=1)
        assert np.array_equal(np.asarray(grid.outcome[i]), one[0])
        if scenario == "group":
            assert np.array_equal(np.asarray(grid.steps[i]), one[1])
        else:
            # XLA compiles the vmapped while_loop with another float contraction; in the swarm's long
            # chases at 0.8 (1000+ steps) that moves the end of a chase by a step or two (decisions.md, R2).
            same = np.asarray(grid.steps[i]) == one[1]
            assert same.sum() >= 14 and np.all(np.abs(np.asarray(grid.steps[i]) - one[1]) <= 5)


@pytest.mark.slow
def test_evaluate_grid_cells_are_labelled_and_consistent():
    env, params = packhunt.make("group")
    cells = evaluate_grid(env, params, get_policy("constant:approach", env), 0, 20, [0.45, 0.6])
    assert [c["enemy_max_accel"] for c in cells] == [0.45, 0.6]
    assert [c["accel_ratio"] for c in cells] == [1.5, 2.0]  # a_max^enemy / a_max = 0.45 / 0.3, 0.6 / 0.3
    for c in cells:
        assert sum(c["outcomes"].values()) == 20 and c["outcomes"]["running"] == 0
        assert c["ci95"][0] <= c["success_rate"] <= c["ci95"][1]


def _grid_both_ways(monkeypatch, env, params, policy, n, accels, seed):
    """``evaluate_grid``'s one program and its cell-by-cell path (``on_cell``): ``(cells, raw)`` of each, raw being
    every cell's per-episode ``(outcome, steps)`` as ``grid_cells`` received them."""
    original, raw = evaluate.grid_cells, []

    def recording(env, params, result, accels, seed):
        raw.extend(zip(np.asarray(result.outcome), np.asarray(result.steps)))
        return original(env, params, result, accels, seed)

    monkeypatch.setattr(evaluate, "grid_cells", recording)
    one = evaluate_grid(env, params, policy, seed, n, accels)
    one_raw, raw[:] = list(raw), []
    ended = []
    by_cell = evaluate_grid(env, params, policy, seed, n, accels, on_cell=ended.append)
    assert ended == by_cell  # each cell reported as it ends, in order
    return (one, one_raw), (by_cell, raw)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["scripted-swarm", "held-checkpoint-group", "stacked-checkpoint-swarm"])
def test_cells_one_by_one_equal_the_one_program_bit_for_bit(case, monkeypatch):
    # eval runs its cells one after another (progress per cell): each is the grid's vmapped program at one a_max,
    # and every episode's outcome and steps, so every cell's success rate and times, equal the one program's.
    if case == "scripted-swarm":  # the long chases of R2 (decisions.md), at 0.8 and above
        env, params = packhunt.make("swarm", groups=3)
        runs = [(get_policy("formation", env), 16, [0.45, 0.8, 1.1], 1)]
    else:
        learned = trained.load(ROOT / "checkpoints" / ("bio-scratch" if case.startswith("held") else "bio"))
        env, params = packhunt.make("group" if case.endswith("group") else "swarm")
        env = learned.wrap(env)  # decision_period 5 (bio-scratch), obs_stack 2 (bio)
        n, accels = (48, [0.45, 0.6, 0.75, 0.9]) if case.endswith("group") else (12, [0.45, 0.7])
        modes = ("sampled", "greedy") if case.endswith("group") else ("greedy",)
        runs = [(learned.policy(env, mode), n, accels, 3) for mode in modes]
    for policy, n, accels, seed in runs:
        (one, one_raw), (by_cell, raw) = _grid_both_ways(monkeypatch, env, params, policy, n, accels, seed)
        assert by_cell == one  # success rates, intervals, outcome counts, mean and median times: ==, not approx
        assert len(raw) == len(one_raw) == len(accels)
        for (outcome, steps), (outcome_1, steps_1) in zip(raw, one_raw):
            assert np.array_equal(outcome, outcome_1) and np.array_equal(steps, steps_1)
        assert any(c["outcomes"]["success"] for c in one) and len({c["mean_time_s"] for c in one}) == len(accels)


def test_parse_values():
    # 0.45:0.9:0.05 is inclusive: (0.9 - 0.45) / 0.05 + 1 = 10 values.
    assert parse_values("0.45:0.9:0.05", "--enemy-accel") == pytest.approx([0.45 + 0.05 * i for i in range(10)])
    assert parse_values("0.5,0.7", "--enemy-accel") == [0.5, 0.7]
    assert parse_values("1,3,6", "--groups", int, low=1) == [1, 3, 6]
    for bad in ("0.9:0.45:0.05", "a,b", "0.4:0.5:0", "-1"):
        with pytest.raises(ConfigError, match="--enemy-accel"):
            parse_values(bad, "--enemy-accel")
    with pytest.raises(ConfigError, match="--groups"):
        parse_values("0,3", "--groups", int, low=1)


@pytest.mark.slow
def test_cli_grid_writes_csv_json_markdown(tmp_path, capsys):
    out = tmp_path / "grid"
    argv = ["eval", "--policy", "formation", "--enemy-accel", "0.45:0.55:0.05", "--groups", "1,2", "--episodes", "8",
            "--json", "--out", str(out)]
    assert main(argv) == 0
    cells = json.loads(capsys.readouterr().out)["cells"]
    assert [(c["groups"], c["enemy_max_accel"]) for c in cells] == [(g, a) for g in (1, 2) for a in (0.45, 0.5, 0.55)]
    assert [c["scenario"] for c in cells] == ["group"] * 3 + ["swarm"] * 3
    rows = list(csv.DictReader((out / "eval.csv").open()))
    assert len(rows) == 6 and float(rows[4]["enemy_max_accel"]) == 0.5 and rows[4]["uavs"] == "8"
    assert json.loads((out / "eval.json").read_text())["cells"] == cells
    assert (out / "eval.md").read_text().count("| formation |") == 6


@pytest.mark.parametrize("argv,needle", [
    (["--enemy-accel", "0.9:0.5:0.1"], "--enemy-accel"),
    (["--groups", "1,x"], "--groups"),
    (["--scenario", "group", "--groups", "3"], "--groups"),
])
def test_cli_grid_bad_input_exits_2(argv, needle, capsys):
    assert main(["eval", "--policy", "formation", "--episodes", "4"] + argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


@pytest.mark.slow
def test_grid_queue_is_shared_across_cells():
    """A lane freed by a cell's short episode takes the next episode of any cell: with 3 lanes for 2 cells x 6
    episodes, refilled every 2 decisions, every episode is still the one the default lanes run, bit for bit."""
    env, params = packhunt.make("group")
    policy = get_policy("formation", env)
    key, accels = jax.random.PRNGKey(2), [0.45, 0.8]
    ref = run_episodes_grid(env, params, policy, key, 6, "enemy_max_accel", accels)
    got = run_episodes_grid(env, params, policy, key, 6, "enemy_max_accel", accels, lanes=3, refill_every=2)
    assert np.array_equal(np.asarray(got.outcome), np.asarray(ref.outcome))
    assert np.array_equal(np.asarray(got.steps), np.asarray(ref.steps))
    assert got.outcome.shape == (2, 6)
    with pytest.raises(packhunt.ConfigError, match="lanes = 13"):
        run_episodes_grid(env, params, policy, key, 6, "enemy_max_accel", accels, lanes=13)


@pytest.mark.slow
def test_seeds_and_modes_in_one_program_equal_each_alone():
    """Three actors of one spec in both modes: with the mode an argument of the program (actor_either_grid, what the
    report runs), and all six in one program (actor_seeds_grid: each policy's queue of lanes beside the others', its
    products batched over the policies), every policy's episodes are those of its own grid in its mode, bit for bit."""
    from packhunt.train.config import make_config

    config = make_config("scratch", hidden=16)  # decision_period 5: the held env of the runs from scratch
    spec = trained.actor_spec(config)
    obs = jnp.zeros((1, 12 * spec.obs_stack))
    seeds = [trained.TrainedPolicy(ROOT, i, config, spec.network().init(jax.random.PRNGKey(i), obs)) for i in range(3)]
    env, params = packhunt.make("group", action_space=config.action_space)
    accels, modes = [0.45, 0.8], ("sampled", "greedy")
    pairs = [(mode, s) for mode in modes for s in seeds]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[s.actor_params for _, s in pairs])
    greedy = jnp.asarray([mode == "greedy" for mode, _ in pairs])
    key, values = jax.random.PRNGKey(3), jnp.asarray(accels, jnp.float32)
    together = trained.actor_seeds_grid(params, key, stacked, greedy, values, env=env, actor_spec=spec, n_episodes=6,
                                        lanes=None)
    assert together.outcome.shape == (6, 2, 6)
    for i, (mode, learned) in enumerate(pairs):
        alone = trained.actor_episode_grid(params, key, learned.actor_params, values, env=env, actor_spec=spec,
                                           mode=mode, n_episodes=6, lanes=None)
        assert np.array_equal(np.asarray(together.outcome[i]), np.asarray(alone.outcome))
        assert np.array_equal(np.asarray(together.steps[i]), np.asarray(alone.steps))
    for learned in seeds:
        assert trained.modes_grid(learned, env, params, modes, 3, 6, accels) == {
            mode: learned.grid(env, params, mode, 3, 6, accels) for mode in modes}
    assert len({int(np.sum(np.asarray(together.steps[i]))) for i in range(6)}) > 1  # the policies play differently
