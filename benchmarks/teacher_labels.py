"""What limits the cloning of the formation teacher: how often its label depends on more than eq. (40).

Rolls out the teacher itself in the beyond-the-paper training distribution (``layout=mixed``, the enemy's a_max
spread over [0.45, 0.9]) and counts its actions. Attack and retreat aim at the enemy's absolute velocity
(eq. 29), alignment at the mates' velocities (eq. 32): none of them is in a UAV's observation, so an actor on
eq. (40) can copy those labels only as far as the velocities can be guessed from positions. Then compares the
teacher with ``formation-local`` (the same controller without those three actions) in the swarm of 12.

    .venv/bin/python benchmarks/teacher_labels.py
"""

from __future__ import annotations

import argparse
import json

import jax
import numpy as np

from packhunt.sim.actions import BIO_ACTIONS
from packhunt import make
from packhunt import evaluate_grid
from packhunt.core.scripted import UNOBSERVABLE_ACTIONS, get_policy
from packhunt.train.config import make_config
from packhunt.train.mappo import Trainer


def label_frequencies(num_envs: int, steps: int, seed: int) -> np.ndarray:
    trainer = Trainer(make_config("fast", layout="mixed", enemy_max_accel_high=0.9, num_envs=num_envs))
    env, params, axes = trainer.env, trainer.rollout_params, trainer.params_axes

    @jax.jit
    def labels(key):
        obs, state = jax.vmap(env.reset, in_axes=(0, axes))(jax.random.split(key, num_envs), params)

        def step(state, key):
            k_teacher, k_env = jax.random.split(key)
            action = jax.vmap(trainer.teacher, in_axes=(None, 0, axes))(k_teacher, state, params)
            _, state, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, axes))(jax.random.split(k_env, num_envs), state, action, params)
            return state, action

        return jax.lax.scan(step, state, jax.random.split(key, steps))[1]

    actions = np.asarray(labels(jax.random.PRNGKey(seed))).ravel()
    return np.bincount(actions, minlength=len(BIO_ACTIONS)) / actions.size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=512)
    ap.add_argument("--steps", type=int, default=256)
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    freq = label_frequencies(args.envs, args.steps, args.seed)
    print(f"teacher labels over {args.envs} envs x {args.steps} steps (x 4 UAVs):")
    for name, f in zip(BIO_ACTIONS, freq):
        print(f"  {name:<11} {f:6.1%}")
    print(f"  needing more than eq. (40): {freq[list(UNOBSERVABLE_ACTIONS)].sum():.1%}")
    env, params = make("swarm")
    accels = [0.45, 0.6, 0.75, 0.9]
    rows = {}
    for name in ("formation", "formation-local"):
        cells = evaluate_grid(env, params, get_policy(name, env), args.seed, args.episodes, accels)
        rows[name] = [round(c["success_rate"], 4) for c in cells]
        print(f"swarm of 12, {name}: " + ", ".join(f"a_max {a:g}: {c['success_rate']:.1%}" for a, c in zip(accels, cells)))
    print(json.dumps(dict(labels=dict(zip(BIO_ACTIONS, freq.round(4).tolist())), swarm=rows, accels=accels)))


if __name__ == "__main__":
    main()
