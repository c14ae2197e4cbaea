import json
import os
import random
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from packhunt.frontends.cli import main
from packhunt.train import checkpoint
from packhunt.train.config import make_config
from packhunt.train.losses import Batch, gae, ppo_loss
from packhunt.sim.reward import total_reward
from packhunt.train.mappo import Trainer
from packhunt.train.networks import Actor, Critic
from packhunt.train.runner import train
from packhunt.params import ConfigError

from conftest import TINY

TINY_ARGS = [f"--param={k}={v}" for k, v in TINY.items() if k != "total_steps"] + ["--total-steps", str(TINY["total_steps"])]


def python_gae(rewards, values, bootstrap, terminated, done, gamma, lam):
    adv = np.zeros_like(rewards)
    carry = np.zeros_like(rewards[0])
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * (1 - terminated[t]) * bootstrap[t] - values[t]
        carry = delta + gamma * lam * (1 - done[t]) * carry
        adv[t] = carry
    return adv, adv + values


def test_gae_scan_equals_python_loop():
    rng = np.random.default_rng(0)
    T, E = 37, 5
    rewards, values, bootstrap = (rng.normal(size=(T, E)).astype(np.float32) for _ in range(3))
    done = (rng.random((T, E)) < 0.15).astype(np.float32)
    terminated = done * (rng.random((T, E)) < 0.5)  # some dones are timeouts: bootstrap kept
    got = gae(*map(jnp.asarray, (rewards, values, bootstrap, terminated, done)), 0.99, 0.95)
    want = python_gae(rewards, values, bootstrap, terminated, done, 0.99, 0.95)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-5, atol=1e-5)


def test_gae_by_hand():
    # two steps, no done: delta_1 = 1 + 0.5 * 2 - 1 = 1; delta_0 = 0 + 0.5 * 1 - 0 = 0.5
    # A_1 = 1; A_0 = 0.5 + 0.5 * 0.5 * 1 = 0.75.  With a termination at step 1: delta_1 = 1 - 1 = 0, A_0 = 0.5
    r, v, b = jnp.array([[0.0], [1.0]]), jnp.array([[0.0], [1.0]]), jnp.array([[1.0], [2.0]])
    zero = jnp.zeros((2, 1))
    np.testing.assert_allclose(gae(r, v, b, zero, zero, 0.5, 0.5)[0][:, 0], [0.75, 1.0])
    term = jnp.array([[0.0], [1.0]])
    np.testing.assert_allclose(gae(r, v, b, term, term, 0.5, 0.5)[0][:, 0], [0.5, 0.0])


@pytest.mark.slow
def test_losses_finite_on_random_batches():
    key = jax.random.PRNGKey(0)
    actor, critic = Actor(9, 32, 2), Critic(32, 2)
    params = {"actor": actor.init(key, jnp.zeros((1, 12))), "critic": critic.init(key, jnp.zeros((1, 23)))}
    for seed in range(5):
        k = jax.random.split(jax.random.PRNGKey(seed), 8)
        n = 64
        batch = Batch(
            obs=100 * jax.random.normal(k[0], (n, 4, 12)), state=100 * jax.random.normal(k[1], (n, 23)),
            action=jax.random.randint(k[2], (n, 4), 0, 9), log_prob=-jax.random.uniform(k[3], (n, 4), maxval=5),
            value=jax.random.normal(k[4], (n, 4)), advantage=10 * jax.random.normal(k[5], (n, 4)),
            target=10 * jax.random.normal(k[6], (n, 4)),
        )
        (loss, info), grads = jax.value_and_grad(ppo_loss, has_aux=True)(
            params, actor.apply, critic.apply, batch, 0.2, 0.5, 0.01)
        leaves = jax.tree_util.tree_leaves((loss, info, grads))
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in leaves)
        assert 0 < float(info.entropy) <= np.log(9) + 1e-5


@pytest.mark.slow
def test_tiny_run_end_to_end_no_recompilation(tmp_path):
    config = make_config("fast", **TINY)
    res = train(config, tmp_path / "run", progress=False)
    trainer = res["trainer"]
    assert trainer.warmup_trace_count == 1 and trainer.trace_count == 1  # 1 + 2 chunks, one compilation each
    rows = res["rows"]
    assert [int(r["chunk"]) for r in rows] == [-2, -1, 0, 1, 2]  # two DAgger rounds, then chunks 0-2
    assert [r["phase"] for r in rows] == ["clone", "clone", "warmup", "ppo", "ppo"]
    assert int(rows[2]["env_steps"]) == 2 * 8 * 8 + 2 * 8 * 16  # the warm start's env-steps come first
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0].split(",")
    for col in ("success_rate", "mean_return", "score_encircle", "entropy", "value_loss", "env_steps_per_s", "exposed_rate"):
        assert col in header
    ckpts = checkpoint.list_checkpoints(tmp_path / "run")
    assert [p.name for p in ckpts] == ["ckpt-00000006.ckpt", "ckpt-00000004.ckpt"]  # the last two kept
    meta, _ = checkpoint.read_header(ckpts[0])
    assert meta["config"]["ppo"]["hidden"] == 16 and meta["updates"] == 6 and meta["version"]
    # the runner state restores and equals what training ended with
    restored, _ = checkpoint.restore(ckpts[0], res["runner"])
    for a, b in zip(jax.tree_util.tree_leaves(restored), jax.tree_util.tree_leaves(res["runner"])):
        np.testing.assert_array_equal(a, b)
    assert list((tmp_path / "run" / "tb").iterdir())  # TensorBoard event files


@pytest.mark.slow
def test_best_checkpoint_holds_each_seeds_best_policy(tmp_path):
    from packhunt.app.trained import load_actor

    config = make_config("fast", **dict(TINY, num_seeds=2))
    res = train(config, tmp_path / "run", progress=False)
    scores = {s: [float(r["eval_success"]) for r in res["rows"] if int(r["seed"]) == s] for s in (0, 1)}
    meta, _ = checkpoint.read_header(tmp_path / "run" / "best.ckpt")
    assert meta["best_eval_success"] == [max(scores[0]), max(scores[1])]
    rows = {s: [r for r in res["rows"] if int(r["seed"]) == s] for s in (0, 1)}
    for seed in (0, 1):  # the best chunk is one of those with the highest held-out success
        best = [r for r in rows[seed] if int(r["chunk"]) + 1 == meta["best_chunk"][seed]]
        assert best and float(best[0]["eval_success"]) == max(scores[seed])
    # a run folder means its best.ckpt; each seed's actor evaluates to its recorded score on the held-out episodes
    assert checkpoint.resolve(tmp_path / "run") == tmp_path / "run" / "best.ckpt"
    trainer = res["trainer"]
    for seed in (0, 1):
        _, actor, _ = load_actor(tmp_path / "run", seed)
        stacked = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), actor)
        runner = res["runner"]._replace(params=dict(res["runner"].params, actor=stacked))
        success, time_s, _ = trainer.evaluate(runner, trainer.eval_key())
        assert float(success[0]) == meta["best_eval_success"][seed]
        assert float(time_s[0]) == pytest.approx(meta["best_eval_time_s"][seed], rel=1e-6) or not np.isfinite(time_s[0])


@pytest.mark.slow
def test_cloning_and_pull_losses_by_hand():
    from packhunt.train.losses import imitation_loss

    # p = (1/2, 1/4, 1/4), teacher picks action 1: -log(1/4) = 1.3863
    log_p = jnp.log(jnp.array([[0.5, 0.25, 0.25]]))
    np.testing.assert_allclose(imitation_loss(log_p, jnp.array([1])), np.log(4.0), rtol=1e-6)
    key = jax.random.PRNGKey(0)
    actor, critic = Actor(9, 16, 1), Critic(16, 1)
    params = {"actor": actor.init(key, jnp.zeros((1, 12))), "critic": critic.init(key, jnp.zeros((1, 23)))}
    k = jax.random.split(key, 6)
    n = 32
    batch = Batch(
        obs=jax.random.normal(k[0], (n, 4, 12)), state=jax.random.normal(k[1], (n, 23)),
        action=jax.random.randint(k[2], (n, 4), 0, 9), log_prob=jnp.full((n, 4), -np.log(9.0)),
        value=jnp.zeros((n, 4)), advantage=jax.random.normal(k[3], (n, 4)), target=jax.random.normal(k[4], (n, 4)),
        teacher_action=jax.random.randint(k[5], (n, 4), 0, 9),
    )
    # cloning: total = value term + cross-entropy, the policy-gradient term and entropy weigh nothing
    total, info = ppo_loss(params, actor.apply, critic.apply, batch, 0.2, 0.5, 0.0, policy_coef=0.0, imitation_coef=1.0)
    np.testing.assert_allclose(total, 0.5 * info.value + info.imitation, rtol=1e-6)
    # pull: PPO + 0.05 x cross-entropy
    total, info = ppo_loss(params, actor.apply, critic.apply, batch, 0.2, 0.5, 0.01, imitation_coef=0.05)
    np.testing.assert_allclose(total, info.policy + 0.5 * info.value - 0.01 * info.entropy + 0.05 * info.imitation,
                               rtol=1e-5)
    assert 0.0 <= float(info.agreement) <= 1.0


@pytest.mark.slow
def test_truncated_and_foreign_checkpoints(tmp_path, capsys):
    config = make_config("fast", **TINY)
    run = tmp_path / "run"
    train(config, run, progress=False)
    newest, older = checkpoint.list_checkpoints(run)
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])
    with pytest.raises(checkpoint.CheckpointError, match=f"checkpoint {newest}: truncated"):
        checkpoint.read_header(newest)
    warnings = []
    assert checkpoint.latest_valid(run, warnings.append) == older
    assert "falling back to the previous checkpoint" in warnings[0]
    foreign = tmp_path / "foreign.ckpt"
    foreign.write_bytes(b"PK\x03\x04 not ours")
    with pytest.raises(checkpoint.CheckpointError, match="not a packhunt checkpoint"):
        checkpoint.read_header(foreign)
    # the CLI names the file and exits 2
    rc = main(["eval", "--checkpoint", str(foreign), "--episodes", "4"])
    assert rc == 2 and f"checkpoint {foreign}: not a packhunt checkpoint" in capsys.readouterr().err
    # resume falls back to the older checkpoint and finishes
    res = train(config, run, resume=True, progress=False, warn=warnings.append)
    assert [p.name for p in checkpoint.list_checkpoints(run)][0] == "ckpt-00000006.ckpt"
    assert [int(r["chunk"]) for r in res["rows"]] == [-2, -1, 0, 1, 2]


def _train_cmd(out):
    return [sys.executable, "-m", "packhunt", "train", "--out", str(out), "--no-progress", *TINY_ARGS]


def _payload(folder):
    return checkpoint.read_header(checkpoint.list_checkpoints(folder)[0])[1]


@pytest.mark.slow
def test_kill_and_resume_is_bit_identical(tmp_path):
    # The runs share the session's compilation cache (tests/conftest.py): the tiny run's programs compile once.
    env = dict(os.environ)
    subprocess.run(_train_cmd(tmp_path / "whole"), check=True, env=env, capture_output=True)
    reference = _payload(tmp_path / "whole")

    rng = random.Random(1234)
    killed = tmp_path / "killed"
    kills = 0
    for attempt in range(6):
        args = _train_cmd(killed) + (["--resume"] if attempt else [])
        proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if kills < 3:
            # wait for the run to be under way (a new checkpoint, or start-up), then kill at a random point
            before = {p.name for p in checkpoint.list_checkpoints(killed)}
            deadline = time.time() + 60
            while proc.poll() is None and time.time() < deadline:
                if {p.name for p in checkpoint.list_checkpoints(killed)} - before:
                    break
                time.sleep(0.01)
            time.sleep(rng.uniform(0.0, 0.3))
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
                kills += 1
        proc.wait(timeout=120)
        if proc.returncode == 0:
            break
    assert kills >= 1, "the run finished before any kill landed"
    assert proc.returncode == 0, proc.stderr.read().decode()
    assert _payload(killed) == reference


@pytest.mark.slow
def test_eval_scripted_policy_is_reproducible(capsys):
    outs = []
    for _ in range(2):
        assert main(["eval", "--policy", "heuristic", "--episodes", "64", "--seed", "5", "--json"]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0] == outs[1]
    assert set(outs[0]) >= {"success_rate", "ci95", "episodes", "outcomes", "mean_time_s"}
    lo, hi = outs[0]["ci95"]
    assert lo <= outs[0]["success_rate"] <= hi and outs[0]["episodes"] == 64


@pytest.mark.slow
def test_eval_checkpoint_both_modes(tmp_path, capsys):
    train(make_config("fast", **TINY), tmp_path / "run", progress=False)
    assert main(["eval", "--checkpoint", str(tmp_path / "run"), "--episodes", "16", "--scenario", "swarm", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res["modes"]) == {"greedy", "sampled"} and res["groups"] == 3
    assert sum(res["outcomes"].values()) == 16


def test_train_cli_bad_input(tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "r"), "--param", "lr=-1"]) == 2
    assert "lr = -1.0 is out of range; allowed: a number > 0" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "r"), "--param", "warp=1"]) == 2
    assert "training parameter 'warp' is not known" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "r"), "--param", "num_minibatches=7"]) == 2
    assert "num_minibatches = 7 is out of range" in capsys.readouterr().err


def test_low_pass_and_training_plot(tmp_path):
    from PIL import Image

    from packhunt.viz.training import low_pass, plot_training_curves

    # y0 = 0; y1 = 0.5 * 0 + 0.5 * 10 = 5; y2 = 0.5 * 5 + 0.5 * 10 = 7.5; a NaN holds the last value
    np.testing.assert_allclose(low_pass([0.0, 10.0, float("nan"), 10.0], alpha=0.5), [0.0, 5.0, 5.0, 7.5])
    csv_path = tmp_path / "metrics.csv"
    csv_path.write_text("seed,env_steps,wall_s,success_rate\n0,1000,1.0,0.1\n0,2000,2.0,0.5\n0,3000,3.0,0.9\n")
    plot_training_curves({"bio": csv_path}, tmp_path / "curve.png")
    img = np.asarray(Image.open(tmp_path / "curve.png").convert("RGB"), float)
    assert img.shape[0] > 200 and img.std() > 10


def test_wilson_interval_by_hand():
    from packhunt.core.evaluate import wilson_interval

    # p = 0.5, n = 100, z = 1.96: centre 0.5, half = 1.96 * sqrt(0.0025 + 0.000096) / 1.038416 = 0.096168
    lo, hi = wilson_interval(50, 100)
    np.testing.assert_allclose([lo, hi], [0.403832, 0.596168], atol=1e-5)
    # 0 of 1000: [0, z^2 / (n + z^2)] = [0, 0.003827]
    lo, hi = wilson_interval(0, 1000)
    assert lo == 0.0 and abs(hi - 0.0038268) < 1e-6
    assert wilson_interval(1000, 1000)[1] == 1.0


@pytest.mark.slow
def test_dagger_warm_start_learns_to_intercept(tmp_path):
    # A learning test that must beat a threshold: half a minute of DAgger of the formation teacher
    # (5 rounds of 32 envs x 256 steps, each rollout a whole episode), no PPO, then the greedy actor on
    # 128 held-out episodes. constant:approach gets about 41% and the heuristic about 51%
    # (docs/baselines); the clone must beat both (it reaches 87.5% at its fifth round).
    config = make_config("fast", num_envs=32, clone_rounds=5, clone_rollout=256, clone_steps=300, clone_batch=2048,
                         clone_beta_rounds=2, eval_episodes=128, total_steps=32 * 32)
    res = train(config, tmp_path / "clone", progress=False, max_chunks=0)
    clone_rows = [r for r in res["rows"] if r["phase"] == "clone"]
    assert len(clone_rows) == 5 and clone_rows[-1]["chunk"] == -1
    assert res["best_eval_success"][0] >= 0.6, res["best_eval_success"]
    assert (tmp_path / "clone" / "ckpt-00000000.ckpt").exists()  # the cloned actor, before any PPO
    assert (tmp_path / "clone" / "clone.ckpt").read_bytes() == (tmp_path / "clone" / "ckpt-00000000.ckpt").read_bytes()


@pytest.mark.parametrize("space", ["bio", "original"])
@pytest.mark.slow
def test_shipped_checkpoints_evaluate_on_a_fresh_clone(space, capsys):
    # checkpoints/<space> is committed: eval reads its best.ckpt without any training. 1000 episodes give
    # >= 99.9% (bio) and 100% (original) greedy (docs/training.md); 64 here must give at least 62.
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "checkpoints" / space
    assert main(["eval", "--checkpoint", str(folder), "--episodes", "64", "--mode", "greedy", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["action_space"] == space and res["outcomes"]["success"] >= 62, res


@pytest.mark.slow
def test_enemy_acceleration_spread_over_the_envs(tmp_path):
    # enemy_accel_max = 0.9 with 8 envs: a_max = 0.45 + k * (0.45 / 7), k = 0..7, one per env;
    # the held-out evaluation keeps the paper's 0.45.
    config = make_config("fast", **dict(TINY, enemy_accel_max=0.9))
    trainer = Trainer(config)
    np.testing.assert_allclose(trainer.rollout_params.enemy_max_accel, 0.45 + np.arange(8) * 0.45 / 7, rtol=1e-6)
    assert float(trainer.env_params.enemy_max_accel) == pytest.approx(0.45)
    res = train(config, tmp_path / "dr", progress=False)
    assert [r["phase"] for r in res["rows"]][-1] == "ppo"
    with pytest.raises(ConfigError, match="enemy_accel_max = 0.3 is out of range"):
        make_config("fast", enemy_accel_max=0.3)


@pytest.mark.slow
def test_mixed_layout_and_swarm_evaluation(tmp_path):
    # layout=mixed trains in the 3-group swarm's 175 m field with half the episodes in the pursuit layout;
    # eval_scenario=swarm with two a_max scores best.ckpt on the swarm of 12 at both.
    config = make_config("fast", **dict(TINY, layout="mixed", eval_scenario="swarm", eval_accels="0.45,0.9"))
    trainer = Trainer(config)
    assert float(trainer.env_params.field_length) == pytest.approx(175.0)
    assert float(trainer.env_params.pursuit_prob) == 0.5
    assert trainer.eval_env.n_uavs == 12
    np.testing.assert_allclose(trainer.eval_params.enemy_max_accel, [0.45, 0.9])
    _, state = jax.vmap(trainer.env.reset, in_axes=(0, trainer.params_axes))(
        jax.random.split(jax.random.PRNGKey(0), 64), trainer.rollout_params)
    moving = np.linalg.norm(np.asarray(state.enemy_vel), axis=1) > 0  # the pursuit layout's enemy starts moving
    assert 12 < moving.sum() < 52
    for bad, needle in ((dict(layout="random"), "layout"), (dict(eval_accels="0.45,x"), "eval_accels"),
                        (dict(eval_scenario="zone"), "eval_scenario")):
        with pytest.raises(ConfigError, match=needle):
            make_config("fast", **bad)


def test_sparse_reward_keeps_only_the_success_term():
    # reward=sparse: eq. (48) with omega_d = omega_e = omega_b = omega_t = 0, so a running step pays 0 and only the
    # end pays +-omega_s = +-10; the dense default keeps the paper's weights 2, 3, 3, 1.
    sparse, dense = Trainer(make_config("fast", **dict(TINY, reward="sparse"))), Trainer(make_config("fast", **TINY))
    assert [float(getattr(sparse.env_params, f"weight_{t}")) for t in ("suc", "dis", "encircle", "base", "time")] == \
        [10.0, 0.0, 0.0, 0.0, 0.0]
    assert float(dense.env_params.weight_encircle) == 3.0
    terms = {t: np.array([0.5, -1.0]) for t in ("dis", "encircle", "base", "time")} | {"suc": np.array([0.0, -1.0])}
    np.testing.assert_array_equal(np.asarray(total_reward(terms, sparse.env_params)), [0.0, -10.0])
    with pytest.raises(ConfigError, match="reward"):
        make_config("fast", reward="shaped")


@pytest.mark.slow
def test_direct_training_on_a_swarm_without_grouping(tmp_path):
    # groups=2: one policy on all 8 UAVs at once (the ablation of grouping). The critic reads both groups'
    # states (2 x 23 = 46 inputs) and gives 8 values; the held-out evaluation is the same swarm without grouping.
    config = make_config("fast", **dict(TINY, groups=2, teacher="none"))
    assert config.batch_size == 8 * 16 * 8
    res = train(config, tmp_path / "direct", progress=False)
    trainer = res["trainer"]
    assert trainer.env.n_uavs == 8 and not trainer.env.config.grouping
    assert trainer.eval_env.n_uavs == 8 and not trainer.eval_env.config.grouping
    critic = res["runner"].params["critic"]["params"]
    assert critic["Dense_0"]["kernel"].shape[1:] == (46, 16) and critic["Dense_2"]["kernel"].shape[1:] == (16, 8)
    assert [r["phase"] for r in res["rows"]][-1] == "ppo"
    with pytest.raises(ConfigError, match="groups"):
        make_config("fast", groups=2, layout="mixed")
