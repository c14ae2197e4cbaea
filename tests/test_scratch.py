"""Learning from scratch (issue 14): the potential-based reward, the curriculum on the enemy and the episode log."""

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt.params import ConfigError, EnvParams
from packhunt.train import checkpoint
from packhunt.sim.reward import potential, potential_reward
from packhunt.sim.outcome import Outcome
from packhunt.train.config import make_config
from packhunt.train.mappo import Trainer
from packhunt.train.runner import EPISODES, _advance_curriculum, episode_rows, train

from conftest import TINY

SCRATCH = dict(TINY, teacher="none", warmup_chunks=0)


def terms(suc, dis, encircle, base, time):
    return {k: jnp.asarray(v, jnp.float32) for k, v in
            dict(suc=suc, dis=dis, encircle=encircle, base=base, time=time).items()}


def test_potential_reward_by_hand():
    params = EnvParams()  # omega = 10, 2, 3, 3, 1
    # Phi(s') = 2 * 0.5 + 3 * (-1) + 3 * (-0.2) + 1 * 0.1 = 1 - 3 - 0.6 + 0.1 = -2.5
    after = terms(0.0, 0.5, -1.0, -0.2, 0.1)
    assert float(potential(after, params)) == pytest.approx(-2.5)
    # running, gamma 0.9, Phi(s) = 1: 0 + 0.9 * (-2.5) - 1 = -3.25
    assert float(potential_reward(after, 1.0, False, 0.9, params)) == pytest.approx(-3.25)
    # a success ends the episode: Phi(s') counts 0, so 10 * 1 + 0 - 1 = 9
    won = terms(1.0, 0.5, -1.0, -0.2, 0.1)
    assert float(potential_reward(won, 1.0, True, 0.9, params)) == pytest.approx(9.0)
    # a timeout is not terminal (truncated): -10 * 1 + 0.9 * (-2.5) - 1 = -13.25 (timeout_score -1)
    late = terms(-1.0, 0.5, -1.0, -0.2, 0.1)
    assert float(potential_reward(late, 1.0, False, 0.9, params)) == pytest.approx(-13.25)


def test_potential_shaping_telescopes_whatever_the_path():
    """Over a terminated episode sum_t gamma^t (gamma Phi(s_t+1) - Phi(s_t)) = -Phi(s_0): the dense part pays the
    same for every path, so only the success term ranks policies (the sparse reward's optimum)."""
    params, gamma = EnvParams(), 0.97
    rng = np.random.default_rng(3)
    for _ in range(5):
        n = int(rng.integers(2, 30))
        path = [terms(0.0, *rng.uniform(-1, 1, 4)) for _ in range(n + 1)]
        phis = [float(potential(t, params)) for t in path]
        paid = sum(gamma ** t * float(potential_reward(path[t + 1], phis[t], t + 1 == n, gamma, params))
                   for t in range(n))
        assert paid == pytest.approx(-phis[0], abs=1e-4)


def test_curriculum_spreads_and_validates():
    # level 0.3, spread 0.1, start 0.15: the 8 envs' a_max evenly over [0.2, 0.3]; below the start it clips to it
    trainer = Trainer(make_config("fast", **dict(SCRATCH, curriculum_start=0.15, curriculum_spread=0.1)))
    params, _ = trainer.rollout_params_at(jnp.float32(0.3))
    np.testing.assert_allclose(params.enemy_max_accel, 0.2 + np.arange(8) * 0.1 / 7, rtol=1e-6)
    params, _ = trainer.rollout_params_at(jnp.float32(0.2))
    np.testing.assert_allclose(params.enemy_max_accel, 0.15 + np.arange(8) * 0.05 / 7, rtol=1e-6)
    # spread 0.1 from level 0.4: at 0.3 every env at the level; at 0.6 the 8 envs over [0.5, 0.6]
    trainer = Trainer(make_config("fast", **dict(SCRATCH, curriculum_start=0.15, curriculum_spread=0.1,
                                                 curriculum_spread_from=0.4)))
    np.testing.assert_allclose(trainer.rollout_params_at(jnp.float32(0.3))[0].enemy_max_accel, [0.3] * 8, rtol=1e-6)
    np.testing.assert_allclose(trainer.rollout_params_at(jnp.float32(0.6))[0].enemy_max_accel,
                               0.5 + np.arange(8) * 0.1 / 7, rtol=1e-6)
    # the one spread, (below, above) = (0.05, 0.1), in group names: at level 0.3 the 8 envs over [0.25, 0.4]
    trainer = Trainer(make_config("fast", **dict(SCRATCH, **{"curriculum.start": 0.15,
                                                             "enemy_max_accel_spread": (0.05, 0.1)})))
    params, _ = trainer.rollout_params_at(jnp.float32(0.3))
    np.testing.assert_allclose(params.enemy_max_accel, 0.25 + np.arange(8) * 0.15 / 7, rtol=1e-6)
    for bad, needle in ((dict(curriculum_start=0.5), "curriculum_start = 0.5 is out of range"),
                        (dict(curriculum_start=0.15, curriculum_threshold=0), "curriculum_threshold"),
                        (dict(enemy_max_accel_spread=(0.5, 0.0)), "enemy_max_accel_spread = .* is out of range"),
                        (dict(curriculum_start=0.15, curriculum_step=-0.1), "curriculum_step"),
                        (dict(curriculum_start=0.15, curriculum_replay=0.25), "'curriculum_replay' is no longer built"),
                        (dict(reward="shaped"), "'dense', 'sparse' or 'potential'"),
                        (dict(potential_from=0.3), "potential_from = 0.3 is out of range")):
        with pytest.raises(ConfigError, match=needle):
            make_config("fast", **bad)


class FakeTrainer:
    """A trainer whose curriculum checks return fixed success rates (the group's, and the swarm's where given)."""

    def __init__(self, config, success, swarm=None):
        self.config, self.success, self.swarm = config, np.asarray(success), swarm

    def curriculum_check(self, runner, key):
        return self.success

    def curriculum_swarm_check(self, runner, key):
        return np.asarray(self.swarm)

    def curriculum_key(self):
        return Trainer.curriculum_key(self)


@pytest.mark.slow
def test_curriculum_advances_on_the_check():
    # threshold 0.8, step 0.05, end 0.45: seed 0 passes (0.8) and rises 0.30 -> 0.35, seed 1 fails (0.79) and stays,
    # seed 2 passes at 0.43 and stops at 0.45, not 0.48
    config = make_config("fast", **dict(SCRATCH, num_seeds=3, curriculum_start=0.15))
    runner = Trainer(config).init(Trainer(config).seed_keys())
    runner = runner._replace(level=jnp.asarray([0.30, 0.30, 0.43], jnp.float32))
    rows = [{}, {}, {}]
    runner = _advance_curriculum(FakeTrainer(config, [0.8, 0.79, 0.9]), runner, 0, rows)
    np.testing.assert_allclose(runner.level, [0.35, 0.30, 0.45], rtol=1e-6)
    assert [r["curriculum_level"] for r in rows] == pytest.approx([0.30, 0.30, 0.43])
    assert [r["curriculum_success"] for r in rows] == pytest.approx([0.8, 0.79, 0.9])


def test_curriculum_both_needs_the_swarm_to_pass_too():
    # both scenarios at threshold 0.8: seed 0 passes both (0.9, 0.8) and rises; seed 1 passes the group (0.95) but not
    # the swarm (0.6) and stays; seed 2 passes the swarm (0.85) but not the group (0.7) and stays
    config = make_config("fast", **dict(SCRATCH, num_seeds=3, curriculum_start=0.15, curriculum_scenario="both"))
    runner = Trainer(config).init(Trainer(config).seed_keys())
    runner = runner._replace(level=jnp.asarray([0.30, 0.30, 0.30], jnp.float32))
    rows = [{}, {}, {}]
    runner = _advance_curriculum(FakeTrainer(config, [0.9, 0.95, 0.7], [0.8, 0.6, 0.85]), runner, 0, rows)
    np.testing.assert_allclose(runner.level, [0.35, 0.30, 0.30], rtol=1e-6)
    assert [r["curriculum_swarm_success"] for r in rows] == pytest.approx([0.8, 0.6, 0.85])


@pytest.mark.slow
def test_the_swarm_has_its_own_threshold():
    # group threshold 0.8, the swarm's 0.7: seed 0 (0.9, 0.72) rises; seed 1 (0.9, 0.69) stays; seed 2 (0.79, 0.95)
    # stays on the group's own 0.8
    config = make_config("fast", **dict(SCRATCH, num_seeds=3, curriculum_start=0.15, curriculum_scenario="both",
                                        **{"curriculum.swarm_threshold": 0.7}))
    runner = Trainer(config).init(Trainer(config).seed_keys())
    runner = runner._replace(level=jnp.asarray([0.30, 0.30, 0.30], jnp.float32))
    runner = _advance_curriculum(FakeTrainer(config, [0.9, 0.9, 0.79], [0.72, 0.69, 0.95]), runner, 0, [{}, {}, {}])
    np.testing.assert_allclose(runner.level, [0.35, 0.30, 0.30], rtol=1e-6)


def test_the_floor_share_keeps_the_slow_enemies_in_play():
    # 20 envs, floor_share 0.3 -> the first 6 over [0.45, level], the other 14 as the spread says; spread (0.15, 0)
    # from 0.6: at level 0.5 every env at 0.5; at 0.9: 6 over [0.45, 0.9] (step 0.09), 14 over [0.75, 0.9]
    trainer = Trainer(make_config("fast", **dict(SCRATCH, num_envs=20, curriculum_start=0.15, enemy_max_accel=1.0,
                                                 curriculum_spread=0.15, curriculum_spread_from=0.6,
                                                 **{"curriculum.floor_share": 0.3})))
    np.testing.assert_allclose(trainer.rollout_params_at(jnp.float32(0.5))[0].enemy_max_accel, [0.5] * 20, rtol=1e-6)
    accels = trainer.rollout_params_at(jnp.float32(0.9))[0].enemy_max_accel
    np.testing.assert_allclose(accels[:6], [0.45, 0.54, 0.63, 0.72, 0.81, 0.9], rtol=1e-6)
    np.testing.assert_allclose(accels[6:], 0.75 + np.arange(14) * 0.15 / 13, rtol=1e-6)
    with pytest.raises(ConfigError, match="floor_share = 1.0 is out of range; allowed: a number >= 0 and < 1"):
        make_config("scratch", **{"curriculum.floor_share": 1.0})


def test_the_entropy_bonus_moves_to_its_end():
    # 8 envs x 16 steps = 128 decisions an update; ent_coef 0.01 -> 0.001 over 256 decisions: 0.01 at update 0,
    # 0.0055 at update 1 (half way), 0.001 from update 2 on; without an end, the constant 0.01 itself
    trainer = Trainer(make_config("fast", **dict(SCRATCH, ent_coef=0.01, **{"ppo.ent_coef_end": 0.001,
                                                                            "ppo.ent_decay_steps": 256})))
    assert [float(trainer.entropy_coef(jnp.int32(u))) for u in (0, 1, 2, 7)] == pytest.approx([0.01, 0.0055, 0.001, 0.001])
    assert Trainer(make_config("fast", **SCRATCH)).entropy_coef(jnp.int32(5)) == 0.01


def test_the_scratch_preset_pays_the_potential_form():
    # eq. (48)'s potential form in both action spaces (decision T24); eq. (48) as printed one setting away
    assert make_config("scratch").reward == make_config("scratch", action_space="original").reward == "potential"
    assert make_config("scratch", reward="dense").reward == "dense"


def test_episode_rows_keep_the_order_episodes_ended():
    # [S=1 seed, U=2 updates, T=2 steps, E=3 envs]: update 0 step 0 env 1 succeeds, step 1 env 0 is exposed and env 2
    # times out; update 1 step 1 env 2 succeeds -> "S", "E", "T", "S" in that order
    o = np.zeros((1, 2, 2, 3), np.int8)
    o[0, 0, 0, 1], o[0, 0, 1, 0], o[0, 0, 1, 2], o[0, 1, 1, 2] = Outcome.SUCCESS, Outcome.EXPOSED, Outcome.TIMEOUT, 1
    assert episode_rows(o, [7], 4, 1000) == [{"seed": 7, "chunk": 4, "env_steps": 1000, "outcomes": "SETS"}]


@pytest.mark.slow
def test_scratch_run_with_curriculum_and_potential_reward(tmp_path):
    """A tiny run with teacher=none, reward=potential and the curriculum: every chunk's row has its level and check,
    and episodes.csv holds as many outcomes as metrics.csv counts episodes, chunk by chunk."""
    config = make_config("fast", **dict(SCRATCH, reward="potential", curriculum_start=0.15, curriculum_episodes=8))
    res = train(config, tmp_path / "run", progress=False)
    rows = res["rows"]
    assert [r["phase"] for r in rows] == ["ppo"] * 3
    assert all(0.15 <= r["curriculum_level"] <= 0.45 and 0 <= r["curriculum_success"] <= 1 for r in rows)
    assert all(np.isfinite(r["mean_return"]) or r["episodes"] == 0 for r in rows)
    with open(tmp_path / "run" / EPISODES) as f:
        episodes = list(csv.DictReader(f))
    assert [int(e["chunk"]) for e in episodes] == [0, 1, 2]
    assert [len(e["outcomes"]) for e in episodes] == [r["episodes"] for r in rows]
    assert set("".join(e["outcomes"] for e in episodes)) <= set("SET")


@pytest.mark.slow
def test_stack_seeds_joins_one_seed_runs(tmp_path):
    """Two one-seed runs (seeds 0 and 1) stacked: seed index i of the result is run i's actor, the header lists join,
    and a run of another config or a seed out of order is refused."""
    from packhunt.app.trained import load
    from packhunt.train.checkpoint import stack_seeds

    runs = [train(make_config("fast", **dict(SCRATCH, seed=s, total_steps=256)), tmp_path / f"s{s}", progress=False)
            for s in (0, 1)]
    out = stack_seeds([r["best"] for r in runs], tmp_path / "both.ckpt")
    for i, r in enumerate(runs):
        mine, alone = load(out, i), load(r["best"], 0)
        for a, b in zip(jax.tree_util.tree_leaves(mine.actor_params), jax.tree_util.tree_leaves(alone.actor_params)):
            np.testing.assert_array_equal(a, b)
    meta, _ = checkpoint.read_header(out)
    assert meta["config"]["run"]["num_seeds"] == 2 and meta["config"]["run"]["seed"] == 0
    assert meta["best_eval_success"] == runs[0]["best_eval_success"] + runs[1]["best_eval_success"]
    with pytest.raises(ConfigError, match="seed 0; expected 2"):
        stack_seeds([runs[1]["best"], runs[0]["best"]], tmp_path / "bad.ckpt")
    other = train(make_config("fast", **dict(SCRATCH, seed=1, total_steps=256, hidden=8)), tmp_path / "o", progress=False)
    with pytest.raises(ConfigError, match="differs"):
        stack_seeds([runs[0]["best"], other["best"]], tmp_path / "bad.ckpt")
    assert not (tmp_path / "bad.ckpt").exists()
