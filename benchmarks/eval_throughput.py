"""Evaluation against the machine's limit: one row of Table 4 and one of Table 5 as the report runs them, set against
a bare vmapped env-plus-actor step at the same lane count.

    .venv/bin/python benchmarks/eval_throughput.py                        # make bench-eval
    .venv/bin/python benchmarks/eval_throughput.py --checkpoint checkpoints/bio-scratch --modes sampled
    .venv/bin/python benchmarks/eval_throughput.py --seeds-only   # the seeds and modes: one program or one by one

For each scenario (the group of 4: a row of Table 4; the swarm of 12: a row of Table 5) and each mode, the report's
program (:meth:`packhunt.app.trained.TrainedPolicy.grid`: ``--episodes`` episodes at each a_max of the paper's
table, all cells' episodes in one queue of lanes) is compiled, then run ``--repeats`` times.
It prints and writes (``--json``):

- ``live_steps_per_s``: the env-steps (of dt) of the episodes themselves per second of the program;
- ``idle_share``: the share of the env-steps the program ran that belong to no live episode (a lane once the queue
  is empty), each lane-decision counted as ``decision_period`` env-steps (a held step scans them all);
- ``compile_s``;
- ``bare_steps_per_s``: a ``lax.scan`` of the same vmapped actor and held env step, every lane live, at the same
  lane count;
- ``ratio``: ``live_steps_per_s / bare_steps_per_s``, the evaluation's share of the machine's limit.

With ``--seeds`` it also times every seed of the checkpoint's folder in every mode as the report plays them: one
program of all the seeds and modes (:func:`packhunt.app.trained.actor_seeds_grid`, each one's queue of lanes beside
the others', one compile) against them one after another (:func:`packhunt.app.trained.actor_episode_grid` run once
a seed and mode, a compile a mode), alternated:
``compile_s`` and ``run_s`` (best of ``--repeats``) of each, and how many episodes differ (0: the same outcomes
and steps). A third variant runs them one after another as the report does, the mode an argument of one compiled
program (:func:`packhunt.app.trained.actor_either_grid`).

The lane-decisions run are counted on the host by replaying the queue's rule (a lane whose episode ends takes the
next one, in lane order, at the end of the decision) on the episode lengths the program returned.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.app import trained
from packhunt.app.paper import PAPER_ACCELS
from packhunt.core.evaluate import default_lanes
from packhunt.io import atomic_write_text


def queue_iterations(decisions: np.ndarray, lanes: int) -> int:
    """The loop iterations of one cell's queue: ``lanes`` lanes take the episodes in order, a lane whose episode ends
    taking the next one (lane order) from the next iteration, until every episode is done (``decisions``: each
    episode's decisions). A lane's episodes run back to back, so this is the longest lane's total."""
    busy = np.asarray(decisions[:lanes], np.int64)
    queue, elapsed = min(lanes, len(decisions)), 0
    while np.any(busy > 0):
        jump = int(busy[busy > 0].min())  # to the next iteration at which a lane's episode ends
        elapsed += jump
        busy = np.where(busy > 0, busy - jump, 0)
        for lane in np.flatnonzero(busy == 0):
            if queue < len(decisions):
                busy[lane], queue = decisions[queue], queue + 1
    return elapsed


def report_program(learned, scenario: str, groups: int, mode: str, episodes: int, repeats: int) -> dict:
    """Time the report's program of one row: ``compile_s``, ``run_s`` (best of ``repeats``), the episodes' steps."""
    env, params = learned.plain_env(scenario, groups=groups, world="paper")
    accels = jnp.asarray(PAPER_ACCELS, jnp.float32)
    args = (params, jax.random.PRNGKey(0), learned.actor_params, accels)
    static = dict(env=env, actor_spec=learned.spec, mode=mode, n_episodes=episodes, lanes=None)
    t0 = time.perf_counter()
    compiled = trained.actor_episode_grid.lower(*args, **static).compile()
    compile_s = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - t0)
    return dict(env=env, params=params, compile_s=compile_s, run_s=min(runs), steps=np.asarray(result.steps))


def bare_rate(learned, env, params, mode: str, lanes: int, iterations: int, repeats: int) -> float:
    """Env-steps (of dt) per second of a ``lax.scan`` of the vmapped actor and held env step over ``lanes`` lanes,
    every lane live (the same env, actor and a_max grid as the report's program)."""
    actor_env = learned.wrap(env)
    policy = learned.policy(env, mode)
    per_cell = lanes // len(PAPER_ACCELS)
    grid = params.replace(enemy_max_accel=jnp.repeat(jnp.asarray(PAPER_ACCELS, jnp.float32), per_cell))
    axes = params.replace(**{f: (0 if f == "enemy_max_accel" else None) for f in params.__dataclass_fields__})
    keys = jax.random.split(jax.random.PRNGKey(1), lanes)
    _, states = jax.vmap(actor_env.reset, in_axes=(0, axes))(keys, grid)

    def one(state, key, p):
        return actor_env.step(key, state, policy(key, state, p), p)[1]

    @jax.jit
    def run(states):
        def body(s, t):
            return jax.vmap(one, in_axes=(0, 0, axes))(s, jax.vmap(lambda k: jax.random.fold_in(k, t))(keys), grid), None
        return jax.lax.scan(body, states, jnp.arange(iterations))[0]

    jax.block_until_ready(run(states))
    best = min(_timed(run, states) for _ in range(repeats))
    return lanes * env_period(actor_env) * iterations / best


def _timed(fn, *args) -> float:
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - t0


def env_period(actor_env) -> int:
    return getattr(actor_env, "decision_period", 1)


def measure(learned, scenario: str, groups: int, mode: str, episodes: int, repeats: int, iterations: int) -> dict:
    prog = report_program(learned, scenario, groups, mode, episodes, repeats)
    period = learned.config.actor.decision_period
    cells = len(PAPER_ACCELS)
    lanes = cells * default_lanes(episodes)  # the grid's default: each cell's lanes, in one queue
    decisions = -(-prog["steps"] // period)  # [cells, episodes]
    queued = decisions.T.reshape(-1)  # the queue's order: episode 0 of every cell, episode 1 of every cell, ...
    iterations_run = queue_iterations(queued, lanes)
    ran = iterations_run * lanes * period
    live = int(prog["steps"].sum())
    live_rate = live / prog["run_s"]
    bare = bare_rate(learned, prog["env"], prog["params"], mode, lanes, iterations, repeats)
    return dict(scenario=scenario, groups=groups, mode=mode, episodes=episodes, lanes=lanes,
                compile_s=round(prog["compile_s"], 2), run_s=round(prog["run_s"], 3), live_steps=live,
                ran_steps=int(ran), idle_share=round(1 - live / ran, 4), queue_iterations=iterations_run,
                live_steps_per_s=round(live_rate), bare_steps_per_s=round(bare), ratio=round(live_rate / bare, 4))


def seeds_program(folder: str, scenario: str, groups: int, modes, episodes: int, repeats: int) -> dict:
    """The seeds of ``folder`` in ``modes``, one by one against one program of them all, alternated (see the module's
    text)."""
    seeds = trained.load_seeds(folder)
    env, params = seeds[0].plain_env(scenario, groups=groups, world="paper")
    pairs = [(mode, i) for mode in modes for i in range(len(seeds))]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[seeds[i].actor_params for _, i in pairs])
    greedy = jnp.asarray([mode == "greedy" for mode, _ in pairs])
    key, accels = jax.random.PRNGKey(0), jnp.asarray(PAPER_ACCELS, jnp.float32)
    static = dict(env=env, actor_spec=seeds[0].spec, n_episodes=episodes, lanes=None)
    start = time.perf_counter()
    alone = {m: trained.actor_episode_grid.lower(params, key, seeds[0].actor_params, accels, mode=m, **static).compile()
             for m in modes}
    compiled = time.perf_counter()
    together = trained.actor_seeds_grid.lower(params, key, stacked, greedy, accels, **static).compile()
    either_at = time.perf_counter()
    either = trained.actor_either_grid.lower(params, key, seeds[0].actor_params, greedy[0], accels, **static).compile()
    compile_s = {"one_by_one": compiled - start, "one_program": either_at - compiled,
                 "mode_argument": time.perf_counter() - either_at}
    runs, got = {name: [] for name in compile_s}, {}
    programs = {"one_by_one": lambda: [alone[m](params, key, seeds[i].actor_params, accels) for m, i in pairs],
                "one_program": lambda: together(params, key, stacked, greedy, accels),
                "mode_argument": lambda: [either(params, key, seeds[i].actor_params, greedy[j], accels)
                                          for j, (_, i) in enumerate(pairs)]}
    for _ in range(repeats):
        for name, program in programs.items():
            t0 = time.perf_counter()
            got[name] = jax.block_until_ready(program())
            runs[name].append(time.perf_counter() - t0)
    both, each = got["one_program"], got["one_by_one"]
    differ = {name: sum(int(np.sum((np.asarray(r.outcome) != np.asarray(other[i].outcome))
                                   | (np.asarray(r.steps) != np.asarray(other[i].steps)))) for i, r in enumerate(each))
              for name, other in (("one_program", [jax.tree_util.tree_map(lambda x: x[i], both) for i in
                                                   range(len(pairs))]), ("mode_argument", got["mode_argument"]))}
    return dict(folder=folder, seeds=len(seeds), scenario=scenario, modes=list(modes), episodes=episodes,
                compiles=dict(one_by_one=len(modes), one_program=1, mode_argument=1),
                **{f"compile_{k}_s": round(v, 2) for k, v in compile_s.items()},
                **{f"run_{k}_s": round(min(v), 3) for k, v in runs.items()}, episodes_differing=differ)


def seeds_row(args, scenario: str, groups: int) -> dict:
    """:func:`seeds_program` of one row, printed as it ends."""
    r = seeds_program(args.checkpoint, scenario, groups, args.modes.split(","), args.episodes, args.repeats)
    print(f"{scenario} {'+'.join(r['modes'])}, {r['seeds']} seeds, run (compile) s: one by one "
          f"{r['run_one_by_one_s']} ({r['compiles']['one_by_one']} compiles, {r['compile_one_by_one_s']}); one program "
          f"{r['run_one_program_s']} (1, {r['compile_one_program_s']}); the mode an argument {r['run_mode_argument_s']} "
          f"(1, {r['compile_mode_argument_s']}); episodes differing from one by one: {r['episodes_differing']}", flush=True)
    return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/bio-scratch")
    ap.add_argument("--seed-index", type=int, default=0)
    ap.add_argument("--modes", default="sampled,greedy")
    ap.add_argument("--episodes", type=int, default=1000, help="episodes a cell (the report's)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=200, help="decisions of the bare scan")
    ap.add_argument("--json", default=None)
    ap.add_argument("--seeds", action="store_true", help="also time the folder's seeds in one program against one by one")
    ap.add_argument("--seeds-only", action="store_true", help="--seeds, without the rows against the bare step")
    ap.add_argument("--scenarios", default="group,swarm", help="the rows: group (Table 4), swarm (Table 5)")
    args = ap.parse_args(argv)
    learned = trained.load(args.checkpoint, args.seed_index)
    rows = []
    scenarios = [(name, {"group": 1, "swarm": 3}[name]) for name in args.scenarios.split(",")]
    for scenario, groups in () if args.seeds_only else scenarios:
        for mode in args.modes.split(","):
            rows.append(measure(learned, scenario, groups, mode, args.episodes, args.repeats, args.iterations))
            r = rows[-1]
            print(f"{scenario} {mode}: live {r['live_steps_per_s']:,} env-steps/s ({r['live_steps']:,} in "
                  f"{r['run_s']} s), idle {r['idle_share']:.0%} of {r['ran_steps']:,} run, compile {r['compile_s']} s; "
                  f"bare {r['bare_steps_per_s']:,} env-steps/s at {r['lanes']} lanes: ratio {r['ratio']:.0%}",
                  flush=True)
    seeds = [seeds_row(args, scenario, groups) for scenario, groups in scenarios] if args.seeds or args.seeds_only else []
    if args.json:
        atomic_write_text(args.json, json.dumps(dict(checkpoint=args.checkpoint, rows=rows, seeds=seeds), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
