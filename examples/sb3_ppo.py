"""Stable-Baselines3 PPO on the batched env, from scratch, then greedy success on `packhunt eval`'s episodes.

The group of 4 against the enemy at a_max 0.45, one policy shared by the four UAVs (each UAV is one SB3 env of
:class:`packhunt.sb3.PackHuntSB3VecEnv` over ``make_vector_env("group", 256)``). Plain PPO at 0.45 from scratch
learns little here (the JAX MAPPO from scratch peaks near 43%, about what `constant:approach` gets alone: 41.2%),
so what is used:

* a curriculum on the enemy's a_max, as packhunt's own ``scratch`` preset does it (issue 14, decision T17): every
  world starts at ``--start-accel`` (0.15: our UAVs are then twice as fast); every ``--check-every`` (20) seconds the
  *sampled* policy plays 256 fresh episodes at the level, each to its end, and when it wins ``--threshold`` (0.8)
  of them the level rises by ``--accel-step`` (0.05) toward 0.45 (``set_enemy_max_accel``, no recompilation;
  ``--spread`` can spread the worlds below the level). A rolling success of the training episodes is fooled by the
  episodes that end first; ``--signal rolling`` keeps that older rule (over ``--window`` episodes);
* learning rate ``--first-lr`` (1e-3) until the first rise, then ``--lr`` (5e-4); ``--target-kl`` off;
* model selection: every ``--eval-every`` (30) seconds the greedy policy plays 256 held-out episodes at 0.45
  (their own seed, not the final one's); the best is kept;
* reward settings: eq. (48) as is (``--weight-suc`` 10), scaled by SB3's ``VecNormalize`` (a running estimate of
  the return's spread), which also normalises the observations; MlpPolicy 64 x 64 tanh; 4 epochs of 4096-sample
  minibatches over 32 steps of the 1024 sub-envs (32 gradient steps an update: the ``scratch`` preset found that more
  gradient steps per sample pass the first level 2.5x sooner); torch on one thread; SB3's ``seed``.

When the ``--minutes`` of training are spent the best policy is exported into a jax.numpy actor
(:func:`packhunt.sb3.sb3_policy`) and plays ``packhunt eval``'s episodes: ``evaluate_grid`` with seed 0, 1000
episodes at a_max 0.45, greedy, as ``packhunt eval --episodes 1000 --enemy-accel 0.45 --seed 0`` plays them.

    .venv-clients/bin/python examples/sb3_ppo.py [--minutes 15] [--seed 0] [--save runs/sb3-ppo/model.zip]

It needs stable-baselines3 and torch beside packhunt (``make test-clients`` builds ``.venv-clients`` with them).
The machine is shared: check ``uptime`` first and run it with ``nice -n 5``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

import packhunt
from packhunt.evaluate import actor_policy, evaluate_grid, run_episodes
from packhunt.sb3 import PackHuntSB3VecEnv, sb3_actor, sb3_policy
from packhunt.vector import make_vector_env

TARGET_ACCEL = 0.45
HELD_OUT_SEED = 1_000_003  # the held-out episodes of the model selection; the final evaluation uses seed 0
HELD_OUT_EPISODES = 256
CHECK_SEED = 3_000_017  # the curriculum checks' episodes (one key each), apart from the held-out ones


class Curriculum(BaseCallback):
    """Raises the enemy's a_max as training episodes succeed, keeps the best held-out policy, stops at the budget."""

    def __init__(self, args, vector, normalizer, held_out, check):
        super().__init__()
        self.args, self.vector, self.normalizer, self.held_out, self.check = args, vector, normalizer, held_out, check
        self.last_check, self.checks = time.time(), 0
        self.accel = args.start_accel
        self.level_start = 0  # the agent-steps at which the current level began
        self.results: list[bool] = []
        self.start = self.last_eval = time.time()
        self.best = (-1.0, None, None)  # (held-out success, policy state, observation statistics)
        self.log: list[dict] = []

    def _on_step(self) -> bool:
        dones, infos = self.locals["dones"], self.locals["infos"]
        per_world = self.vector.agents_per_world
        for i in np.flatnonzero(dones):
            if i % per_world == 0 and "is_success" in infos[i]:  # one result per world's episode
                self.results.append(bool(infos[i]["is_success"]))
        return time.time() - self.start < 60.0 * self.args.minutes

    def passed(self) -> bool:
        """Whether the curriculum's signal says the level is learned (see the module docstring)."""
        if self.args.signal == "rolling":
            window = self.results[-self.args.window:]
            return len(window) == self.args.window and np.mean(window) >= self.args.threshold
        if time.time() - self.last_check < self.args.check_every:
            return False
        self.last_check, self.checks = time.time(), self.checks + 1
        _, actor = sb3_actor(self.model, self.normalizer)
        success = float(self.check(actor, jnp.float32(self.accel), jax.random.PRNGKey(CHECK_SEED + self.checks)))
        self.record("check", check_success=success)
        return success >= self.args.threshold

    def _on_rollout_end(self) -> None:
        settled = self.num_timesteps - self.level_start >= self.args.min_level_steps
        if settled and self.accel < TARGET_ACCEL and self.passed():
            self.accel = min(TARGET_ACCEL, round(self.accel + self.args.accel_step, 4))
            self.level_start = self.num_timesteps
            # Past the first level, the policy has something to lose: smaller, KL-limited updates.
            self.model.lr_schedule = lambda _: self.args.lr
            self.model.target_kl = self.args.target_kl
            self.vector.set_enemy_max_accel(accel_spread(self.accel, self.args, self.vector.num_worlds))
            self.results.clear()
            self.record("raised")
        if time.time() - self.last_eval >= self.args.eval_every:
            self.evaluate()

    def evaluate(self) -> None:
        self.last_eval = time.time()
        _, actor = sb3_actor(self.model, self.normalizer)
        success = float(self.held_out(actor))
        if success > self.best[0]:
            self.best = (success, copy.deepcopy(self.model.policy.state_dict()), copy.deepcopy(self.normalizer.obs_rms))
        self.record("eval", held_out=success)

    def record(self, event: str, **extra) -> None:
        recent = self.results[-self.args.window:]
        row = {"event": event, "t": round(time.time() - self.start, 1), "steps": self.num_timesteps,
               "enemy_accel": self.accel, "train_success": round(float(np.mean(recent)), 3) if recent else None,
               "best": self.best[0], **extra}
        self.log.append(row)
        print(json.dumps(row), flush=True)


def accel_spread(level: float, args, num_worlds: int) -> np.ndarray:
    """The worlds' enemy a_max at curriculum ``level``: spread evenly over ``[level - --spread, level]`` (not below
    ``--start-accel``), so that the easier levels keep being played while the hardest is learned."""
    return np.linspace(max(args.start_accel, level - args.spread), level, num_worlds).astype(np.float32)


def held_out_success(core, params, model, normalizer):
    """A jitted ``actor -> success rate`` on the held-out episodes at a_max 0.45 (compiled once: the actor's
    arrays are its argument)."""
    check = curriculum_check(core, params, model, normalizer, "greedy")
    return lambda actor: check(actor, jnp.float32(TARGET_ACCEL), jax.random.PRNGKey(HELD_OUT_SEED))


def curriculum_check(core, params, model, normalizer, mode: str = "sampled"):
    """A jitted ``(actor, a_max, key) -> success rate`` of ``HELD_OUT_EPISODES`` episodes, each run to its end."""
    logits_fn, _ = sb3_actor(model, normalizer)

    @jax.jit
    def success(actor, accel, key):
        policy = actor_policy(logits_fn, actor, core, mode)
        outcome = run_episodes(core, params.replace(enemy_max_accel=accel), policy, key, HELD_OUT_EPISODES).outcome
        return (outcome == packhunt.Outcome.SUCCESS).mean()

    return success


def train(args):
    torch.set_num_threads(1)
    vector = make_vector_env("group", args.worlds, enemy_accel_limit=TARGET_ACCEL, weight_suc=args.weight_suc,
                             weight_time=args.weight_time)
    vector.set_enemy_max_accel(accel_spread(args.start_accel, args, args.worlds))
    normalizer = VecNormalize(VecMonitor(PackHuntSB3VecEnv(vector)), gamma=args.gamma)
    model = PPO("MlpPolicy", normalizer, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.epochs,
                learning_rate=args.first_lr, gamma=args.gamma, gae_lambda=0.95, ent_coef=args.ent_coef,
                policy_kwargs={"net_arch": [args.hidden, args.hidden]}, seed=args.seed, verbose=0)
    core, params = packhunt.make("group")
    callback = Curriculum(args, vector, normalizer, held_out_success(core, params, model, normalizer),
                          curriculum_check(core, params, model, normalizer))
    model.learn(total_timesteps=10**12, callback=callback)
    callback.evaluate()
    _, state, obs_rms = callback.best
    model.policy.load_state_dict(state)
    normalizer.obs_rms = obs_rms
    return model, normalizer, callback, core, params


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=15.0, help="wall-clock budget of the training")
    parser.add_argument("--worlds", type=int, default=256, help="worlds of the batched env (4 SB3 envs each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--start-accel", type=float, default=0.15)
    parser.add_argument("--accel-step", type=float, default=0.05)
    parser.add_argument("--spread", type=float, default=0.0, help="width of the worlds' a_max below the level")
    parser.add_argument("--signal", choices=("check", "rolling"), default="check",
                        help="what raises a_max: the sampled check on fresh episodes, or the rolling training success")
    parser.add_argument("--check-every", type=float, default=20.0, help="seconds between curriculum checks")
    parser.add_argument("--threshold", type=float, default=0.8, help="success of the signal that raises a_max")
    parser.add_argument("--window", type=int, default=200, help="finished training episodes in the rolling success")
    parser.add_argument("--min-level-steps", type=int, default=0,
                        help="agent-steps at a level before it may rise")
    parser.add_argument("--weight-suc", type=float, default=10.0, help="omega_s of eq. (48) in training (10: the paper's)")
    parser.add_argument("--weight-time", type=float, default=1.0,
                        help="omega_t of eq. (48) in training (1: the paper's; the term grows with t, so < 0 hurries)")
    parser.add_argument("--target-kl", type=float, default=None,
                        help="PPO's early stop of an update once a_max has risen")
    parser.add_argument("--eval-every", type=float, default=30.0, help="seconds between held-out evaluations")
    parser.add_argument("--n-steps", type=int, default=32)
    parser.add_argument("--batch-size", type=int, default=4096)
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument("--first-lr", type=float, default=1e-3, help="learning rate at the first level")
    parser.add_argument("--lr", type=float, default=5e-4, help="learning rate once a_max has risen")
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--ent-coef", type=float, default=0.01)
    parser.add_argument("--hidden", type=int, default=64)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--save", default=None, help="write the best model (.zip) and its VecNormalize (.pkl) here")
    args = parser.parse_args(argv)

    start = time.time()
    model, normalizer, callback, core, params = train(args)
    trained = time.time() - start
    cell = evaluate_grid(core, params, sb3_policy(model, core, normalizer), seed=0, n_episodes=args.episodes,
                         enemy_max_accels=[TARGET_ACCEL])[0]
    print(json.dumps({"greedy_success": cell["success_rate"], "ci95": cell["ci95"], "outcomes": cell["outcomes"],
                      "episodes": cell["episodes"], "enemy_max_accel": TARGET_ACCEL, "seed": 0,
                      "best_held_out": callback.best[0], "final_curriculum_accel": callback.accel,
                      "agent_steps": model.num_timesteps, "train_wall_s": round(trained, 1),
                      "total_wall_s": round(time.time() - start, 1)}))
    print(f"greedy success at a_max {TARGET_ACCEL} over {cell['episodes']} episodes (seed 0): "
          f"{cell['success_rate']:.1%} (constant:approach 41.2%); {model.num_timesteps:,} agent-steps "
          f"in {trained / 60:.1f} min of training, {(time.time() - start) / 60:.1f} min in all")
    if args.save:
        os.makedirs(os.path.dirname(os.path.abspath(args.save)), exist_ok=True)
        model.save(args.save)
        normalizer.save(args.save.removesuffix(".zip") + ".vecnormalize.pkl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
