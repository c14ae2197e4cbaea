"""Training throughput of every shipped preset, one seed against S seeds in one program, with the split of a
chunk's time and how close each part runs to this machine's limit. `make bench-train` writes the table of
docs/performance.md.

    .venv/bin/python benchmarks/train_throughput.py [--presets fast,scratch,flagship,paper] [--seeds 4]
        [--axes vmap] [--budget 140] [--write docs/performance.md]

Each preset runs in a child process with ``--budget`` seconds (a configuration that runs over is reported as
"> N s"). In it: the PPO chunk of one seed and of S seeds is compiled ahead of time, then timed alternated, one
seed, S seeds, one seed again (``--repeats`` rounds, the best of each); the total decisions/s of S seeds is set
against the mean of the two one-seed figures. Then the split of one seed's update, each part its own jitted
program timed alone: the rollout (env, held steps, stack, actor and critic), GAE, the minibatch shuffles, the
loss's forward, its backward and Adam, the held-out evaluation and the curriculum's check. The update's FLOP rate
(the dense layers' products, :func:`update_flops`) is set beside a ``[rows, hidden] @ [hidden, hidden]`` matmul
at the minibatch's rows, and the rollout's decisions/s beside the bare vmapped env step (the same held, stacked,
auto-reset env at the same batch, fixed actions), both measured in the same process. The `flagship` preset's cost
is its DAgger warm start: one round of one seed and of S seeds is timed too. A decision is one env-step of the
actor: ``decision_period`` steps of dt.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

RESULT = "RESULT "
MARK_BEGIN, MARK_END = "<!-- bench-train: begin -->", "<!-- bench-train: end -->"


def timed(fn, *args, repeats: int = 3) -> float:
    """The best of ``repeats`` wall times [s] of ``fn(*args)``, run once first (to compile)."""
    import jax

    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def update_flops(trainer) -> float:
    """FLOPs of one update's minibatch steps: every dense layer's forward product (2 m n k), its weight gradient
    (2 m n k) and, past the first layer, its input gradient (2 m n k), for the actor on every UAV sample and the
    critic on every env-step, over every epoch. Elementwise work is not counted."""
    cfg, env = trainer.config, trainer.env
    actor = [env.obs_size] + [cfg.ppo.hidden] * cfg.ppo.layers + [env.n_actions]
    critic = [env.global_state_size * cfg.groups] + [cfg.ppo.hidden] * cfg.ppo.layers + [4 * cfg.groups]

    def per_sample(widths):
        macs = [a * b for a, b in zip(widths[:-1], widths[1:])]
        return 2 * (2 * sum(macs) + sum(macs[1:]))

    return cfg.ppo.num_epochs * cfg.steps_per_update * (trainer.n_uavs * per_sample(actor) + per_sample(critic))


def matmul_gflops(rows: int, width: int) -> float:
    """GFLOP/s of a jitted float32 ``[rows, width] @ [width, width]``."""
    import jax
    import jax.numpy as jnp

    a, b = jnp.ones((rows, width), jnp.float32), jnp.ones((width, width), jnp.float32)
    return 2 * rows * width * width / timed(jax.jit(jnp.dot), a, b, repeats=10) / 1e9


def split(trainer, runner) -> dict:
    """Seconds per update of each part of one seed's PPO update, each a jitted program of its own, vmapped over the
    runner's seed axis of 1 as the chunk is (XLA picks its products' layouts by that form)."""
    import jax
    import jax.numpy as jnp

    from packhunt.train.losses import ppo_loss

    cfg = trainer.config
    seeds = lambda fn: jax.jit(jax.vmap(fn))  # noqa: E731
    rollout = seeds(trainer._rollout)
    _, (traj, swarm_traj) = rollout(runner)
    batch = seeds(trainer._batch)
    flat = batch(traj, swarm_traj)
    minibatches = jax.tree_util.tree_map(lambda x: x.reshape((x.shape[0], cfg.ppo.num_minibatches, -1) + x.shape[2:]), flat)
    imitation = 0.0 if trainer.teacher is None else cfg.warm_start.pull_coef

    def loss(params, mb):
        return ppo_loss(params, trainer.actor.apply, trainer.critic.apply, mb, cfg.ppo.clip_eps, cfg.ppo.vf_coef,
                        cfg.ppo.ent_coef, 1.0, imitation, cfg.ppo.clip_value)[0]

    def forward(params, mbs):  # one epoch of the loss alone
        return jax.lax.scan(lambda c, mb: (c + loss(params, mb), None), 0.0, mbs)[0]

    def backward(params, mbs):  # one epoch of the loss and its gradient
        def body(acc, mb):
            return jax.tree_util.tree_map(jnp.add, acc, jax.grad(loss)(params, mb)), None
        return jax.lax.scan(body, jax.tree_util.tree_map(jnp.zeros_like, params), mbs)[0]

    def shuffle(key, flat):
        order = jax.random.permutation(key, flat.action.shape[0])
        return jax.tree_util.tree_map(lambda x: x[order], flat)

    learn = seeds(lambda p, o, f, k: trainer._learn(p, o, f, k, False))
    parts = dict(
        rollout=timed(rollout, runner),
        gae=timed(batch, traj, swarm_traj),
        shuffle=cfg.ppo.num_epochs * timed(seeds(shuffle), runner.key, flat),
        forward=cfg.ppo.num_epochs * timed(seeds(forward), runner.params, minibatches),
        learn=timed(learn, runner.params, runner.opt_state, flat, runner.key),
    )
    fwd_bwd = cfg.ppo.num_epochs * timed(seeds(backward), runner.params, minibatches)
    parts["backward"] = fwd_bwd - parts["forward"]
    parts["adam"] = max(parts["learn"] - fwd_bwd - parts["shuffle"], 0.0)
    return parts


def bare_env_decisions_per_s(trainer, runner) -> float:
    """Decisions/s of the rollout's env alone, vmapped over ``num_envs`` (and the seed axis of 1), fixed actions,
    ``rollout_len`` decisions in one ``lax.scan`` (the rollout's limit)."""
    import jax
    import jax.numpy as jnp

    cfg, env = trainer.config, trainer.env
    actions = jnp.zeros((cfg.ppo.num_envs, trainer.n_uavs), jnp.int32)

    def one(state, level, key):
        params, axes = trainer.rollout_params_at(level)

        def body(s, k):
            _, s, r, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, axes))(jax.random.split(k, cfg.ppo.num_envs), s, actions, params)
            return s, r.sum()
        return jax.lax.scan(body, state, jax.random.split(key, cfg.ppo.rollout_len))

    keys = jax.random.split(jax.random.PRNGKey(0), runner.level.shape[0])
    return cfg.ppo.num_envs * cfg.ppo.rollout_len / timed(jax.jit(jax.vmap(one)), runner.env_state, runner.level, keys)


def emit(**row) -> None:
    print(RESULT + json.dumps(row, default=float), flush=True)


def one_preset(preset: str, seed_counts: list[int], axes: list[str], updates: int, repeats: int) -> None:
    """The child's work for one preset: chunk rates alternated, the split and the ratios, DAgger rounds."""
    from packhunt.train.config import make_config
    from packhunt.train.mappo import Trainer

    def build(num_seeds, axis):
        trainer = Trainer(make_config(preset, num_seeds=num_seeds, seed_axis=axis, updates_per_chunk=updates))
        runner = trainer.init(trainer.seed_keys())
        t0 = time.perf_counter()
        chunk = trainer.chunk.lower(runner).compile()
        emit(preset=preset, what="compile", seeds=num_seeds, axis=axis, seconds=time.perf_counter() - t0)
        return trainer, runner, chunk

    single = build(1, "vmap")
    cfg = single[0].config
    decisions = cfg.run.updates_per_chunk * cfg.steps_per_update
    for seeds, axis in ((s, a) for s in seed_counts for a in axes):
        _, runner, chunk = build(seeds, axis)
        ones, many = [], []
        for _ in range(repeats):
            ones.append(timed(single[2], single[1], repeats=1))
            many.append(timed(chunk, runner, repeats=1))
            ones.append(timed(single[2], single[1], repeats=1))
        one_rate = decisions / (sum(ones) / len(ones))
        emit(preset=preset, what="seeds", seeds=seeds, axis=axis, decision_period=cfg.actor.decision_period,
             one_seed_decisions_per_s=one_rate, decisions_per_s=decisions * seeds / min(many),
             ratio=decisions * seeds / min(many) / one_rate, one_seed_chunk_s=min(ones), chunk_s=min(many))
    trainer, runner, _ = single
    parts = split(trainer, runner)
    flops = update_flops(trainer)
    emit(preset=preset, what="split", parts=parts, update_gflops=flops / parts["learn"] / 1e9,
         matmul_gflops=matmul_gflops(cfg.minibatch_size * trainer.n_uavs, cfg.ppo.hidden),
         rollout_decisions_per_s=cfg.steps_per_update / parts["rollout"],
         bare_env_decisions_per_s=bare_env_decisions_per_s(trainer, runner),
         eval_s=timed(trainer.evaluate, runner, trainer.eval_key(), repeats=1),
         curriculum_check_s=(timed(trainer.curriculum_check, runner, trainer.curriculum_key(), repeats=1)
                             if cfg.curriculum.start else None))
    if cfg.warm_start.teacher != "none" and preset == "flagship":
        from dagger_round import time_round  # beside this file

        for num_seeds in (1, max(seed_counts)):
            run_s, compile_s, config = time_round(preset, num_seeds)
            emit(preset=preset, what="dagger", seeds=num_seeds, compile_s=compile_s, seconds=run_s,
                 rounds=config.warm_start.rounds)


def run_child(preset: str, args) -> tuple[list[dict], bool]:
    """Run one preset in a child process under ``args.budget``: its results, and whether it ran over."""
    cmd = [sys.executable, __file__, "--one", preset, "--seeds", args.seeds, "--axes", args.axes,
           "--updates", str(args.updates), "--repeats", str(args.repeats)]
    rows, over = [], False
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    t0 = time.perf_counter()
    try:
        out, _ = proc.communicate(timeout=args.budget)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        over = True
    for line in out.splitlines():
        if line.startswith(RESULT):
            rows.append(json.loads(line[len(RESULT):]))
            print(describe(rows[-1]), flush=True)
    print(f"  {preset}: {time.perf_counter() - t0:.0f} s" + (f", over its budget of {args.budget:.0f} s" if over else ""),
          flush=True)
    return rows, over


def describe(row: dict) -> str:
    what = row["what"]
    if what == "compile":
        return f"  {row['preset']} {row['seeds']} seed(s), {row['axis']}: chunk compiled in {row['seconds']:.1f} s"
    if what == "seeds":
        return (f"  {row['preset']} {row['seeds']} seeds ({row['axis']}): {row['decisions_per_s']:,.0f} decisions/s "
                f"against one seed's {row['one_seed_decisions_per_s']:,.0f}: {row['ratio']:.2f}x")
    if what == "dagger":
        return f"  {row['preset']} {row['seeds']} seed(s): one DAgger round {row['seconds']:.1f} s (compile {row['compile_s']:.1f} s)"
    p = row["parts"]
    return (f"  {row['preset']} split [ms/update]: " + ", ".join(f"{k} {v * 1e3:.0f}" for k, v in p.items())
            + f"; update {row['update_gflops']:.0f} GFLOP/s vs matmul {row['matmul_gflops']:.0f}; rollout "
            f"{row['rollout_decisions_per_s']:,.0f} vs bare env {row['bare_env_decisions_per_s']:,.0f} decisions/s")


def table(results: dict, args, stamp: str) -> str:
    """docs/performance.md's table of the results by preset (``{preset: (rows, over)}``)."""
    lines = [f"Made by `make bench-train` (`{' '.join(['benchmarks/train_throughput.py'] + sys.argv[1:])}`) at {stamp}; "
             f"jax {args.jax}, {args.cpus} CPUs. Decisions/s are of the PPO chunk ({args.updates} updates), seeds "
             "in one program against one seed alternated; the split is of one seed's update, each part alone.", "",
             "| preset | seeds | decisions/s (steps of dt/s) | vs one seed | rollout / GAE / shuffle / forward / backward / "
             "Adam [ms an update] | update vs matmul [GFLOP/s] | rollout vs bare env [decisions/s] | held-out eval, "
             "curriculum check [s] |", "|---|---|---|---|---|---|---|---|"]
    for preset, (rows, over) in results.items():
        s = next((r for r in rows if r["what"] == "split"), None)
        seeds = [r for r in rows if r["what"] == "seeds"] or [None]
        for i, r in enumerate(seeds):
            cells = [preset if i == 0 else ""]
            if r is None:
                cells += [f"1 / {args.seeds}", f"> {args.budget:.0f} s", ""]
            else:
                k = r["decision_period"]
                cells += [f"1 / {r['seeds']} ({r['axis']})",
                          f"{r['one_seed_decisions_per_s']:,.0f} ({r['one_seed_decisions_per_s'] * k:,.0f}) / "
                          f"{r['decisions_per_s']:,.0f} ({r['decisions_per_s'] * k:,.0f})", f"{r['ratio']:.2f}x"]
            if s and i == 0:
                p = s["parts"]
                cells += [" / ".join(f"{p[k] * 1e3:.0f}" for k in ("rollout", "gae", "shuffle", "forward", "backward", "adam")),
                          f"{s['update_gflops']:.0f} vs {s['matmul_gflops']:.0f} ({s['update_gflops'] / s['matmul_gflops']:.0%})",
                          f"{s['rollout_decisions_per_s']:,.0f} vs {s['bare_env_decisions_per_s']:,.0f} "
                          f"({s['rollout_decisions_per_s'] / s['bare_env_decisions_per_s']:.0%})",
                          f"{s['eval_s']:.2f}" + (f", {s['curriculum_check_s']:.2f}" if s.get("curriculum_check_s") else "")]
            else:
                cells += [f"> {args.budget:.0f} s" if over and i == 0 else ""] * 4
            lines.append("| " + " | ".join(cells) + " |")
    if "flagship" in results:
        measured = {r["seeds"]: r for r in results["flagship"][0] if r["what"] == "dagger"}
        counts = (1, max(int(x) for x in args.seeds.split(",")))
        lines += ["", "One DAgger round of the `flagship` preset (it runs 12 before its one PPO chunk): " + "; ".join(
            f"{n} seed(s) {measured[n]['seconds']:.1f} s (compile {measured[n]['compile_s']:.1f} s)" if n in measured
            else f"{n} seed(s) > the preset's budget of {args.budget:.0f} s" for n in counts) + "."]
    return "\n".join(lines)


def stamp() -> str:
    """The commit the figures come from, '+dirty' with uncommitted changes."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout
        return f"commit {head}" + ("+dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "an unknown commit"


def write_table(path: Path, text: str) -> None:
    """Replace the block between the bench-train marks of ``path`` (atomically)."""
    from packhunt.io import atomic_write_text

    doc = path.read_text()
    if MARK_BEGIN not in doc or MARK_END not in doc:
        raise SystemExit(f"{path}: no {MARK_BEGIN} ... {MARK_END} block to fill")
    head, rest = doc.split(MARK_BEGIN, 1)
    _, tail = rest.split(MARK_END, 1)
    atomic_write_text(path, f"{head}{MARK_BEGIN}\n{text}\n{MARK_END}{tail}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="fast,scratch,flagship,paper")
    ap.add_argument("--seeds", default="4", help="seed counts of the multi-seed programs, each against one seed (e.g. 2,3,4)")
    ap.add_argument("--axes", default="vmap", help="seed axes to time: vmap, map or vmap,map")
    ap.add_argument("--updates", type=int, default=2, help="updates in each timed chunk")
    ap.add_argument("--repeats", type=int, default=2, help="alternated rounds of one seed, S seeds, one seed")
    ap.add_argument("--budget", type=float, default=145.0, help="seconds a preset may take (its child is then stopped)")
    ap.add_argument("--write", default=None, help="fill the bench-train block of this Markdown file")
    ap.add_argument("--json", default=None, help="also write every result here")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        one_preset(args.one, [int(s) for s in args.seeds.split(",")], args.axes.split(","), args.updates, args.repeats)
        return
    import jax

    args.jax, args.cpus = jax.__version__, len(os.sched_getaffinity(0))
    print(f"jax {args.jax} | {jax.default_backend()} | CPUs {args.cpus}", flush=True)
    results = {preset: run_child(preset, args) for preset in args.presets.split(",")}
    text = table(results, args, stamp())
    print("\n" + text)
    if args.write:
        write_table(Path(args.write), text)
    if args.json:
        from packhunt.io import atomic_write_text

        atomic_write_text(args.json, json.dumps({p: rows for p, (rows, _) in results.items()}, indent=1, default=float))


if __name__ == "__main__":
    main()
