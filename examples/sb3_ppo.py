"""Stable-Baselines3 PPO on the batched env, from scratch, deciding every 1 s; then `packhunt eval`'s episodes.

The group of 4 against the enemy, one policy shared by the four UAVs (each UAV is one SB3 env of
:class:`packhunt.wrappers.sb3.PackHuntSB3VecEnv` over ``make_vector_env("group", 512, decision_period=5)``). Deciding every
step of 0.2 s, this example got 7.4% greedy at a_max 0.45 after 15 min (the README's earlier figure), below
`constant:approach` (41.2%). What is used now, packhunt's own ``scratch`` recipe read in SB3's terms:

* a decision every ``--decision-period`` (5) steps of dt = 0.2 s, i.e. every 1 s (decision T19): one SB3 step holds
  the four UAVs' actions for up to 5 steps (``packhunt.core.env.hold``, ending where the episode ends) and sums their
  rewards. SB3's ``gamma`` (0.99), ``n_steps`` and ``num_timesteps`` then count decisions: an interception at 0.45
  is about 38 decisions instead of 190, so its +10 is worth 10 * 0.99^38 = 6.8 at the start instead of 1.5, and a
  fresh policy's sampled actions explore for 1 s at a time instead of jittering;
* a curriculum on the enemy's a_max, as the ``scratch`` preset does it (decisions T17, T18): every world starts at
  ``--start-accel`` (0.15: our UAVs are then twice as fast); every ``--check-every`` (10) seconds the *sampled*
  policy plays 256 fresh episodes at the level, each to its end, and when it wins ``--threshold`` (0.8) of them the
  level rises by ``--accel-step`` (0.05) toward ``--top-accel`` (0.6, past the 0.45 it is scored at: training past
  it lifted packhunt's policies at 0.45 and 0.55), the worlds' a_max spread over [level - ``--spread`` (0.15),
  level] from level ``--spread-from`` (0.6) on (``set_enemy_max_accel``, no recompilation). ``--signal rolling``
  raises it on the rolling training success instead (over ``--window`` episodes; the early-ending episodes fool it);
* PPO as the ``scratch`` preset's: 512 worlds (2048 sub-envs) x ``--n-steps`` 32 decisions = 65,536 samples an
  update, 4 epochs of 8,192-sample minibatches (32 gradient steps an update), learning rate 3e-4 throughout
  (``--first-lr`` until the first rise, ``--lr`` after), no value clipping (SB3's default), entropy 0.01, GAE 0.95;
  MlpPolicy 64 x 64 tanh, narrower than the preset's 128: at 128 SB3's update took 2.5x the CPU (measured: 2.8 s
  against 7.0 s for three updates), so 64 buys about twice the decisions in the 15 min (the critic sees the UAV's
  own observation, not the group's state as packhunt's does);
* reward: eq. (48)'s potential form (``--reward potential``, the batched env's ``reward_form``: its success term plus
  its dense terms as gamma Phi(s') - Phi(s), as packhunt's ``scratch`` preset pays it; ``--reward dense`` is eq. (48)
  as printed, which pays a stand-off round the enemy, decision T24; ``--weight-suc`` 10), scaled by SB3's ``VecNormalize`` (a running estimate of the
  return's spread, with the same gamma), which also normalises the observations; torch on one thread; SB3's ``seed``;
* model selection on the *sampled* policy (decision T23): every ``--eval-every`` (30) seconds the sampled policy
  plays 256 held-out episodes at a_max 0.45 (their own seed, not the final one's), the greedy policy the same
  episodes beside it; the policy with the best sampled success is kept.

When the ``--minutes`` of training are spent, the best policy is exported into a jax.numpy actor
(:func:`packhunt.wrappers.sb3.sb3_policy`) and plays ``packhunt eval``'s episodes in the env it was trained in (held for 5
steps: ``PackHuntSB3VecEnv.wrap``, as ``packhunt eval`` plays a checkpoint): ``evaluate_grid`` with episode seed 0,
``--episodes`` (1000) episodes at a_max 0.45, 0.5, 0.55 and 0.6, sampled (the headline, as the report compares
policies with the paper) and greedy, beside `constant:approach` on the same episodes (docs/baselines/baselines.md).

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
from packhunt.core.evaluate import actor_policy, run_episodes
from packhunt import evaluate_grid
from packhunt.wrappers import PackHuntSB3VecEnv, sb3_actor, sb3_policy
from packhunt.wrappers import make_vector_env

TARGET_ACCEL = 0.45  # the paper's a_max, where the model selection and the headline are scored
REPORT_ACCELS = (0.45, 0.5, 0.55, 0.6)
# constant:approach on the group, 1000 episodes a cell, episode seed 0 (docs/baselines/baselines.md)
APPROACH = {0.45: 0.412, 0.5: 0.308, 0.55: 0.284, 0.6: 0.218}
HELD_OUT_SEED = 1_000_003  # the held-out episodes of the model selection; the final evaluation uses seed 0
HELD_OUT_EPISODES = 256
CHECK_SEED = 3_000_017  # the curriculum checks' episodes (one key each), apart from the held-out ones


class Curriculum(BaseCallback):
    """Raises the enemy's a_max as the sampled policy wins, keeps the best held-out policy, stops at the budget."""

    def __init__(self, args, vector, normalizer, success):
        super().__init__()
        self.args, self.vector, self.normalizer, self.success = args, vector, normalizer, success
        self.last_check, self.checks = time.time(), 0
        self.accel = args.start_accel
        self.level_start = 0  # the decisions at which the current level began
        self.results: list[bool] = []
        self.start = self.last_eval = time.time()
        self.best = (-1.0, None, None)  # (sampled held-out success, policy state, observation statistics)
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
        key = jax.random.PRNGKey(CHECK_SEED + self.checks)
        success = float(self.success["sampled"](actor, jnp.float32(self.accel), key))
        self.record("check", check_success=success)
        return success >= self.args.threshold

    def _on_rollout_end(self) -> None:
        settled = self.num_timesteps - self.level_start >= self.args.min_level_steps
        if settled and self.accel < self.args.top_accel and self.passed():
            self.accel = min(self.args.top_accel, round(self.accel + self.args.accel_step, 4))
            self.level_start = self.num_timesteps
            self.model.lr_schedule = lambda _: self.args.lr
            self.model.target_kl = self.args.target_kl
            self.vector.set_enemy_max_accel(accel_spread(self.accel, self.args, self.vector.num_worlds))
            self.results.clear()
            self.record("raised")
        if time.time() - self.last_eval >= self.args.eval_every:
            self.evaluate()

    def evaluate(self) -> None:
        """The sampled and the greedy policy on the held-out episodes at 0.45; keeps the best sampled one."""
        self.last_eval = time.time()
        _, actor = sb3_actor(self.model, self.normalizer)
        key, accel = jax.random.PRNGKey(HELD_OUT_SEED), jnp.float32(TARGET_ACCEL)
        sampled, greedy = (float(self.success[mode](actor, accel, key)) for mode in ("sampled", "greedy"))
        if sampled > self.best[0]:
            self.best = (sampled, copy.deepcopy(self.model.policy.state_dict()), copy.deepcopy(self.normalizer.obs_rms))
        self.record("eval", held_out_sampled=sampled, held_out_greedy=greedy)

    def record(self, event: str, **extra) -> None:
        recent = self.results[-self.args.window:]
        row = {"event": event, "t": round(time.time() - self.start, 1), "decisions": self.num_timesteps,
               "enemy_accel": self.accel, "train_success": round(float(np.mean(recent)), 3) if recent else None,
               "best": self.best[0], **extra}
        self.log.append(row)
        print(json.dumps(row), flush=True)


def accel_spread(level: float, args, num_worlds: int) -> np.ndarray:
    """The worlds' enemy a_max at curriculum ``level``: ``level`` below ``--spread-from``, then spread evenly over
    ``[level - --spread, level]`` (not below ``--start-accel``), so that the easier levels keep being played while
    the hardest is learned."""
    low = max(args.start_accel, level - args.spread) if level >= args.spread_from else level
    return np.linspace(low, level, num_worlds).astype(np.float32)


def success_programs(env, params, model, normalizer) -> dict:
    """Per mode, a jitted ``(actor, a_max, key) -> success rate`` of ``HELD_OUT_EPISODES`` episodes of ``env`` (the
    held env the model trains in), each run to its end; compiled once, the actor's arrays its argument."""
    logits_fn, _ = sb3_actor(model, normalizer)

    def program(mode):
        @jax.jit
        def success(actor, accel, key):
            policy = actor_policy(logits_fn, actor, env, mode)
            outcome = run_episodes(env, params.replace(enemy_max_accel=accel), policy, key, HELD_OUT_EPISODES).outcome
            return (outcome == packhunt.Outcome.SUCCESS).mean()

        return success

    return {mode: program(mode) for mode in ("sampled", "greedy")}


def train(args):
    """PPO under the curriculum for ``--minutes``; the best held-out policy loaded back into the model."""
    torch.set_num_threads(1)
    vector = make_vector_env("group", args.worlds, enemy_accel_limit=max(args.top_accel, TARGET_ACCEL),
                             decision_period=args.decision_period, reward_form=args.reward, gamma=args.gamma,
                             weight_suc=args.weight_suc, weight_time=args.weight_time)
    vector.set_enemy_max_accel(accel_spread(args.start_accel, args, args.worlds))
    sb3_env = PackHuntSB3VecEnv(vector)
    normalizer = VecNormalize(VecMonitor(sb3_env), gamma=args.gamma)
    model = PPO("MlpPolicy", normalizer, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.epochs,
                learning_rate=args.first_lr, gamma=args.gamma, gae_lambda=args.gae_lambda, ent_coef=args.ent_coef,
                policy_kwargs={"net_arch": [args.hidden, args.hidden]}, seed=args.seed, verbose=0)
    core, params = packhunt.make("group")
    env = sb3_env.wrap(core)  # the episodes of the checks and the model selection: held as in training
    callback = Curriculum(args, vector, normalizer, success_programs(env, params, model, normalizer))
    model.learn(total_timesteps=10**12, callback=callback)
    callback.evaluate()
    _, state, obs_rms = callback.best
    model.policy.load_state_dict(state)
    normalizer.obs_rms = obs_rms
    return model, normalizer, callback, sb3_env


def final_cells(model, normalizer, sb3_env, episodes: int) -> dict:
    """``packhunt eval``'s episodes (seed 0) at :data:`REPORT_ACCELS`, in the held env: one cell list per mode."""
    core, params = packhunt.make("group")
    env = sb3_env.wrap(core)
    return {mode: evaluate_grid(env, params, sb3_policy(model, env, normalizer, mode), seed=0, n_episodes=episodes,
                                enemy_max_accels=REPORT_ACCELS)
            for mode in ("sampled", "greedy")}


def report(args, cells: dict, callback, model, trained: float, total: float) -> None:
    """The result as one JSON line, then a table beside `constant:approach`."""
    head = {mode: cells[mode][0] for mode in cells}
    print(json.dumps({
        "sampled_success": head["sampled"]["success_rate"], "sampled_ci95": head["sampled"]["ci95"],
        "greedy_success": head["greedy"]["success_rate"], "greedy_ci95": head["greedy"]["ci95"],
        "episodes": head["sampled"]["episodes"], "enemy_max_accel": TARGET_ACCEL, "seed": 0,
        "by_accel": {f"{a:g}": {"sampled": s["success_rate"], "greedy": g["success_rate"], "approach": APPROACH[a]}
                     for a, s, g in zip(REPORT_ACCELS, cells["sampled"], cells["greedy"])},
        "beats_approach": {mode: all(c["success_rate"] > APPROACH[a] for a, c in zip(REPORT_ACCELS, cells[mode]))
                           for mode in cells},
        "decision_period": args.decision_period, "best_held_out_sampled": callback.best[0],
        "final_curriculum_accel": callback.accel, "decisions": model.num_timesteps,
        "train_wall_s": round(trained, 1), "total_wall_s": round(total, 1)}))
    print(f"success over {head['sampled']['episodes']} episodes (seed 0), a decision every "
          f"{args.decision_period} steps; {model.num_timesteps:,} decisions in {trained / 60:.1f} min of training, "
          f"{total / 60:.1f} min in all")
    print("a_max   sampled   greedy   constant:approach")
    for accel, s, g in zip(REPORT_ACCELS, cells["sampled"], cells["greedy"]):
        print(f"{accel:<7g} {s['success_rate']:>7.1%}  {g['success_rate']:>7.1%}   {APPROACH[accel]:>7.1%}")


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--minutes", type=float, default=15.0, help="wall-clock budget of the training")
    add("--decision-period", type=int, default=5, help="steps of dt = 0.2 s each action is held for (1: every step)")
    add("--worlds", type=int, default=512, help="worlds of the batched env (4 SB3 envs each)")
    add("--seed", type=int, default=0)
    add("--start-accel", type=float, default=0.15)
    add("--accel-step", type=float, default=0.05)
    add("--top-accel", type=float, default=0.6, help="the curriculum's last level")
    add("--spread", type=float, default=0.15, help="width of the worlds' a_max below the level")
    add("--spread-from", type=float, default=0.6, help="the level from which the worlds' a_max is spread")
    add("--signal", choices=("check", "rolling"), default="check",
        help="what raises a_max: the sampled check on fresh episodes, or the rolling training success")
    add("--check-every", type=float, default=10.0, help="seconds between curriculum checks")
    add("--threshold", type=float, default=0.8, help="success of the signal that raises a_max")
    add("--window", type=int, default=200, help="finished training episodes in the rolling success")
    add("--min-level-steps", type=int, default=0, help="decisions at a level before it may rise")
    add("--weight-suc", type=float, default=10.0, help="omega_s of eq. (48) in training (10: the paper's)")
    add("--weight-time", type=float, default=1.0,
        help="omega_t of eq. (48) in training (1: the paper's; the term grows with t, so < 0 hurries)")
    add("--target-kl", type=float, default=None, help="PPO's early stop of an update once a_max has risen")
    add("--eval-every", type=float, default=30.0, help="seconds between held-out evaluations")
    add("--n-steps", type=int, default=32, help="decisions of each sub-env an update")
    add("--batch-size", type=int, default=8192)
    add("--epochs", type=int, default=4)
    add("--first-lr", type=float, default=3e-4, help="learning rate at the first level")
    add("--lr", type=float, default=3e-4, help="learning rate once a_max has risen")
    add("--gamma", type=float, default=0.99, help="discount per decision")
    add("--reward", choices=("potential", "dense"), default="potential",
        help="eq. (48)'s potential form, as packhunt's scratch preset pays it (decision T24), or 'dense': as printed")
    add("--gae-lambda", type=float, default=0.95)
    add("--ent-coef", type=float, default=0.01)
    add("--hidden", type=int, default=64, help="units of the two hidden layers, actor and critic apart")
    add("--episodes", type=int, default=1000)
    add("--save", default=None, help="write the best model (.zip) and its VecNormalize (.pkl) here")
    args = parser.parse_args(argv)
    check_args(parser, args)
    return args


def check_args(parser, args) -> None:
    """Exits 2 naming the first flag out of its range."""
    if args.decision_period < 1:
        parser.error(f"--decision-period {args.decision_period} is out of range; allowed: an integer >= 1")
    if args.minutes <= 0:
        parser.error(f"--minutes {args.minutes:g} is out of range; allowed: > 0")
    if not 0 < args.start_accel <= args.top_accel:
        parser.error(f"--start-accel {args.start_accel:g} is out of range; allowed: > 0 and <= --top-accel "
                     f"{args.top_accel:g}")
    if (args.worlds * 4 * args.n_steps) % args.batch_size:
        parser.error(f"--batch-size {args.batch_size} is out of range; allowed: a divisor of --worlds x 4 x --n-steps "
                     f"= {args.worlds * 4 * args.n_steps}")


def main(argv=None) -> int:
    args = parse_args(argv)
    start = time.time()
    model, normalizer, callback, sb3_env = train(args)
    trained = time.time() - start
    cells = final_cells(model, normalizer, sb3_env, args.episodes)
    report(args, cells, callback, model, trained, time.time() - start)
    if args.save:
        os.makedirs(os.path.dirname(os.path.abspath(args.save)), exist_ok=True)
        model.save(args.save)
        normalizer.save(args.save.removesuffix(".zip") + ".vecnormalize.pkl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
