"""What each term of eq. (48) pays per step under a good and a bad policy, and what that makes the best episode length.

For each scripted policy (``formation``: a good one, about 100% success at a_max 0.45; ``constant:approach`` and
``random``: bad ones) ``--episodes`` group episodes at a_max 0.45 run to their end. The table gives, per policy:
the success rate, the mean episode length, each weighted term's mean per step (ω · term, the running steps and the
final one together), the per-step sum without the final success term, the undiscounted episode return, and the
discounted return from the first step at ``--gamma``.

The last column answers "is living punished or paid?": the value of one more step at the policy's mean per-step
reward against the success bonus ω_s. If the dense terms pay ``p`` a step, a policy that never ends collects about
``p / (1 - γ)``, which beats ω_s = 10 once ``p > 10 (1 - γ)`` (0.1 at γ = 0.99): then the shortest episode is not the
best, and a greedy return maximiser prefers to hover near the enemy rather than capture it.

    .venv/bin/python benchmarks/reward_terms.py [--episodes 256] [--gamma 0.99] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

import packhunt
from packhunt.core.scripted import get_policy
from packhunt.sim.reward import TERMS

POLICIES = ("formation", "constant:approach", "random", "constant:cohesion")


def weights(params) -> dict[str, float]:
    return {t: float(getattr(params, f"weight_{t}")) for t in TERMS}


def rollout(env, params, policy, key, episodes: int):
    """Every episode to its end (at most t_max / dt steps): weighted terms ``{t: [T, n]}``, alive ``[T, n]``,
    outcomes ``[n]``."""
    keys = jax.random.split(key, episodes)
    _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    w = weights(params)

    def step(carry, t):
        states, alive = carry
        k = jax.vmap(lambda s: jax.random.fold_in(jax.random.PRNGKey(7), s.step))(states)
        actions = jax.vmap(policy, in_axes=(0, 0, None))(k, states, params)
        _, nxt, _, term, trunc, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(k, states, actions, params)
        paid = {name: w[name] * info["reward_terms"][name].mean(axis=-1) * alive for name in TERMS}
        done = term | trunc
        nxt = jax.tree_util.tree_map(lambda a, b: jnp.where(jnp.reshape(alive, (-1,) + (1,) * (a.ndim - 1)), a, b),
                                     nxt, states)
        return (nxt, alive & ~done), (paid, alive)

    (final, _), (paid, alive) = jax.lax.scan(step, (states, jnp.ones(episodes, bool)), jnp.arange(env.max_steps))
    return paid, alive, final.outcome


def summarize(name, paid, alive, outcome, gamma: float, weight_suc: float) -> dict:
    alive = np.asarray(alive, float)  # [T, n]
    steps = alive.sum()
    per_step = {t: float(np.asarray(paid[t]).sum() / steps) for t in TERMS}
    dense = sum(v for t, v in per_step.items() if t != "suc")
    total = sum(np.asarray(paid[t]) for t in TERMS)  # [T, n]
    discount = gamma ** np.arange(total.shape[0])[:, None]
    return {"policy": name, "success": float(np.mean(outcome == packhunt.Outcome.SUCCESS)),
            "mean_length": float(alive.sum(0).mean()), "per_step": per_step, "dense_per_step": dense,
            "return": float(total.sum(0).mean()), "discounted_return": float((discount * total).sum(0).mean()),
            "hover_value": dense / (1 - gamma), "success_bonus": weight_suc}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=256)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--enemy-accel", type=float, default=0.45)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    env, params = packhunt.make("group", enemy_max_accel=args.enemy_accel)
    rows = []
    for i, name in enumerate(POLICIES):
        paid, alive, outcome = jax.jit(lambda k, p=get_policy(name, env): rollout(env, params, p, k, args.episodes))(
            jax.random.PRNGKey(i))
        rows.append(summarize(name, paid, alive, np.asarray(outcome), args.gamma, float(params.weight_suc)))
    head = " | ".join(f"ω·{t}/step" for t in TERMS)
    print(f"group, a_max {args.enemy_accel}, {args.episodes} episodes a policy, γ = {args.gamma}")
    print(f"| policy | success | length [steps] | {head} | dense/step | return | discounted | dense/(1-γ) |")
    print("|---|---:|---:|" + "---:|" * (len(TERMS) + 4))
    for r in rows:
        terms = " | ".join(f"{r['per_step'][t]:+.3f}" for t in TERMS)
        print(f"| {r['policy']} | {r['success']:.1%} | {r['mean_length']:.0f} | {terms} | {r['dense_per_step']:+.3f} | "
              f"{r['return']:+.1f} | {r['discounted_return']:+.1f} | {r['hover_value']:+.1f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
