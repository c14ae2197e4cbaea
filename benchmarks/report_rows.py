"""What each row of Tables 4 and 5 costs, as the report plays it, and the bare decision it is made of.

    .venv/bin/python benchmarks/report_rows.py --scenario swarm --rows checkpoints/bio-scratch,checkpoints/bio,formation
    .venv/bin/python benchmarks/report_rows.py --scenario swarm --bare checkpoints/bio-scratch --lanes 1250
    .venv/bin/python benchmarks/report_rows.py --scenario swarm --rows checkpoints/bio-scratch --row-lanes 2500
    PYTHONPATH=OLD/src .venv/bin/python benchmarks/report_rows.py ...    # another tree's code on the same rows

A learned row is seed index 0 of a folder in both modes at the paper's 10 a_max, one program
(:func:`packhunt.app.trained.modes_grid`, what Tables 4 and 5 run a seed); a scripted row is
:func:`packhunt.core.evaluate.evaluate_grid` of the named policy. Each is called twice: ``first_s`` (the compile and
a run) and ``run_s`` (the run alone); ``cells_digest`` tells whether two runs' cells (outcome counts and times) are
equal. ``--bare`` times one decision of the actor and its env over ``--lanes`` lanes
(every lane live, a ``lax.scan`` of ``--iterations`` decisions, best of 3): with the actor (``actor_ms``) and with
every action 0 (``env_ms``), so the env's share of a decision shows. The machine is noisy: compare two trees by
alternating them in one session.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import jax
import jax.numpy as jnp

import packhunt
from packhunt.app import trained
from packhunt.app.paper import PAPER_ACCELS
from packhunt.core.evaluate import default_lanes, evaluate_grid
from packhunt.core.scripted import get_policy
from packhunt.io import atomic_write_text

GROUPS = {"group": 1, "swarm": 3}


def row_time(name: str, scenario: str, episodes: int, lanes: int | None = None) -> dict:
    """``first_s`` and ``run_s`` of one row (a folder's seed index 0 in both modes, or a scripted policy) over
    ``lanes`` lanes (None: the report's, :func:`packhunt.core.evaluate.default_lanes`)."""
    groups = GROUPS[scenario]
    if name.startswith("checkpoints") or "/" in name:
        learned = trained.load(name, 0)
        env, params = learned.plain_env(scenario, groups, world="paper")
        call = lambda: trained.modes_grid(learned, env, params, ("sampled", "greedy"), 0, episodes,  # noqa: E731
                                          list(PAPER_ACCELS), lanes)
    else:
        env, params = packhunt.make(scenario, groups=groups, action_space="bio")  # any tree's make
        policy = get_policy(name, env)
        call = lambda: evaluate_grid(env, params, policy, 0, episodes, list(PAPER_ACCELS), lanes)  # noqa: E731
    first = _timed(call)
    start = time.perf_counter()
    cells = call()  # plain Python cells: the run has ended when it returns
    run = time.perf_counter() - start
    ran_lanes = lanes or default_lanes(episodes * len(PAPER_ACCELS))
    return dict(row=name, scenario=scenario, episodes=episodes, lanes=ran_lanes, first_s=round(first, 2),
                run_s=round(run, 2), cells_digest=_digest(cells))


def _digest(cells) -> str:
    """The first 12 hex digits of the SHA-256 of ``cells`` as sorted JSON: two runs' cells are equal iff these are."""
    return hashlib.sha256(json.dumps(cells, sort_keys=True, default=str).encode()).hexdigest()[:12]


def bare_decision(folder: str, scenario: str, lanes: int, iterations: int) -> dict:
    """ms of one decision of seed index 0 of ``folder`` and its env over ``lanes`` lanes, with the actor and with
    every action 0 (sampled; the lanes spread over the paper's a_max)."""
    learned = trained.load(folder, 0)
    env, params = learned.plain_env(scenario, GROUPS[scenario], world="paper")
    actor_env, policy = learned.wrap(env), learned.policy(env, "sampled")
    grid = params.replace(enemy_max_accel=jnp.resize(jnp.asarray(PAPER_ACCELS, jnp.float32), lanes))
    axes = params.replace(**{f: (0 if f == "enemy_max_accel" else None) for f in params.__dataclass_fields__})
    keys = jax.random.split(jax.random.PRNGKey(1), lanes)
    _, states = jax.vmap(actor_env.reset, in_axes=(0, axes))(keys, grid)
    zeros = jnp.zeros(env.n_uavs, jnp.int32)
    out = dict(row=folder, scenario=scenario, lanes=lanes, decision_period=learned.spec.decision_period)
    for name, act in (("actor_ms", policy), ("env_ms", lambda key, state, p: zeros)):
        out[name] = round(scan_ms(actor_env, act, states, keys, grid, axes, iterations), 3)
    return out


def scan_ms(env, policy, states, keys, params, params_axes=None, iterations: int = 100) -> float:
    """ms of one step of ``env`` under ``policy`` over the lanes of ``states`` and ``keys [L]`` (every lane live),
    timed as a jitted ``lax.scan`` of ``iterations`` vmapped steps, best of 3 after a first call; ``params_axes``:
    ``params``' vmap axes (None: one ``params`` for every lane)."""
    def one(state, key, p):
        return env.step(key, state, policy(key, state, p), p)[1]

    @jax.jit
    def run(states):
        def body(s, t):
            step_keys = jax.vmap(lambda k: jax.random.fold_in(k, t))(keys)
            return jax.vmap(one, in_axes=(0, 0, params_axes))(s, step_keys, params), None
        return jax.lax.scan(body, states, jnp.arange(iterations))[0]

    jax.block_until_ready(run(states))
    return 1e3 * min(_timed(lambda: run(states)) for _ in range(3)) / iterations


def _timed(fn) -> float:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=sorted(GROUPS), default="swarm")
    parser.add_argument("--rows", default="", help="comma-separated folders and scripted policy names")
    parser.add_argument("--episodes", type=int, default=1000, help="episodes a cell (the report's: 1000)")
    parser.add_argument("--row-lanes", type=int, default=None,
                        help="lanes of --rows' programs (default: the report's, an eighth of a row's episodes)")
    parser.add_argument("--bare", default="", help="comma-separated folders whose bare decision to time")
    parser.add_argument("--lanes", type=int, default=1250, help="lanes of --bare (the report's at 1000 episodes)")
    parser.add_argument("--iterations", type=int, default=100, help="decisions of --bare's scan")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args(argv)
    if min(args.episodes, args.lanes, args.iterations, 1 if args.row_lanes is None else args.row_lanes) < 1:
        print("report_rows: --episodes, --lanes, --row-lanes and --iterations are out of range; allowed: integers >= 1",
              file=sys.stderr)
        return 2
    results = []
    for name in filter(None, args.rows.split(",")):
        results.append(row_time(name, args.scenario, args.episodes, args.row_lanes))
        print(json.dumps(results[-1]), flush=True)
    for folder in filter(None, args.bare.split(",")):
        results.append(bare_decision(folder, args.scenario, args.lanes, args.iterations))
        print(json.dumps(results[-1]), flush=True)
    if args.json:
        atomic_write_text(args.json, json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
