"""Environment throughput: packhunt's group env against JaxMARL's MPE simple_tag, same harness.

Both environments run under one harness: ``jax.jit`` of a ``jax.lax.scan`` over steps of a
``jax.vmap`` over the batch; every step draws uniformly random actions inside the scan, steps
the env (auto-resetting finished episodes) and folds the rewards and observations into a
per-env checksum so XLA cannot drop any of the step's work.

* packhunt: ``packhunt.make("group")`` (4 UAVs, bio-inspired actions) wrapped in
  :class:`packhunt.AutoResetWrapper`; actions int ``[4]`` uniform in ``[0, n_actions)``.
* JaxMARL: ``jaxmarl.make("MPE_simple_tag_v3", num_adversaries=4, num_good_agents=1)`` with
  its other defaults (its ``step`` auto-resets); actions a dict of one ``Discrete`` sample per
  agent (5 agents).

Agent-steps = batch x steps x agents (4 for packhunt, 5 for simple_tag). For every (env, batch),
a short scan is compiled and run to estimate the step time, then a scan of a fixed length chosen
to take about ``--seconds`` is compiled (its compile time is reported separately), run once to
warm up, and timed ``--repeats`` times with ``block_until_ready``; the best repeat is kept.

    python benchmarks/env_throughput.py [--batches 1,64,1024,4096,16384] [--repeats 3]
                                        [--seconds 1.5] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp

import packhunt

CALIBRATION_STEPS = 32
MIN_STEPS = 16
MAX_STEPS = 200_000


# -- the harness ------------------------------------------------------------------------------
def _checksum(tree):
    """A scalar that depends on every leaf, so nothing the step computes is dead code."""
    leaves = jax.tree_util.tree_leaves(tree)
    return sum(jnp.sum(jnp.asarray(x, jnp.float32)) for x in leaves)


def make_rollout(reset_fn, step_fn, sample_fn, batch: int, n_steps: int):
    """``keys [batch, 2] -> checksum [batch]``: reset, then ``n_steps`` random steps in one scan.

    ``reset_fn(key) -> (obs, state)``, ``step_fn(key, state, actions) -> (obs, state, reward, ...)``,
    ``sample_fn(key) -> actions``; all for a single env, vmapped here.
    """
    v_reset = jax.vmap(reset_fn)
    v_step = jax.vmap(step_fn)
    v_sample = jax.vmap(sample_fn)
    v_split = jax.vmap(lambda k: jax.random.split(k, 3))

    def rollout(keys):
        k = v_split(keys)
        _, state = v_reset(k[:, 1])

        def body(carry, _):
            keys, state, acc = carry
            k = v_split(keys)
            actions = v_sample(k[:, 1])
            out = v_step(k[:, 2], state, actions)
            obs, state, reward = out[0], out[1], out[2]
            acc = acc + jax.vmap(_checksum)(reward) + jax.vmap(_checksum)(obs)
            return (k[:, 0], state, acc), None

        acc0 = jnp.zeros(keys.shape[0], jnp.float32)
        (_, _, acc), _ = jax.lax.scan(body, (k[:, 0], state, acc0), None, length=n_steps)
        return acc

    return jax.jit(rollout)


def _compile(reset_fn, step_fn, sample_fn, batch, n_steps, keys):
    t0 = time.perf_counter()
    compiled = make_rollout(reset_fn, step_fn, sample_fn, batch, n_steps).lower(keys).compile()
    return compiled, time.perf_counter() - t0


def _time_once(compiled, keys):
    t0 = time.perf_counter()
    compiled(keys).block_until_ready()
    return time.perf_counter() - t0


def measure(name, reset_fn, step_fn, sample_fn, n_agents, batch, repeats, seconds, seed=0):
    keys = jax.random.split(jax.random.PRNGKey(seed), batch)

    # 1. Estimate the time of one step from a short scan (compiled separately, not reported).
    calib, _ = _compile(reset_fn, step_fn, sample_fn, batch, CALIBRATION_STEPS, keys)
    _time_once(calib, keys)
    t_calib = min(_time_once(calib, keys) for _ in range(2))
    per_step = max(t_calib / CALIBRATION_STEPS, 1e-9)
    n_steps = int(min(MAX_STEPS, max(MIN_STEPS, math.ceil(seconds / per_step))))
    del calib

    # 2. Compile the timed scan (reported), warm it up, keep the best of ``repeats``.
    compiled, compile_s = _compile(reset_fn, step_fn, sample_fn, batch, n_steps, keys)
    _time_once(compiled, keys)
    times = [_time_once(compiled, keys) for _ in range(repeats)]
    best = min(times)
    env_steps = batch * n_steps
    return {
        "env": name,
        "batch": batch,
        "agents": n_agents,
        "steps": n_steps,
        "compile_s": compile_s,
        "times_s": times,
        "best_s": best,
        "env_steps_per_s": env_steps / best,
        "agent_steps_per_s": env_steps * n_agents / best,
    }


# -- the two environments ---------------------------------------------------------------------
def packhunt_fns():
    env, params = packhunt.make("group", action_space="bio")
    wrapped = packhunt.AutoResetWrapper(env)
    n_uavs, n_actions = env.n_uavs, env.n_actions

    def reset_fn(key):
        return wrapped.reset(key, params)

    def step_fn(key, state, actions):
        return wrapped.step(key, state, actions, params)

    def sample_fn(key):
        return jax.random.randint(key, (n_uavs,), 0, n_actions)

    return reset_fn, step_fn, sample_fn, n_uavs


def jaxmarl_fns():
    """``None`` (with the reason) when jaxmarl can't be imported or made."""
    try:
        import contextlib
        import io

        with contextlib.redirect_stdout(io.StringIO()):  # jaxmarl prints on import
            import jaxmarl

            env = jaxmarl.make("MPE_simple_tag_v3", num_adversaries=4, num_good_agents=1)
    except Exception as err:  # ImportError, or a jaxmarl that can't build the env
        return None, f"{type(err).__name__}: {err}"
    agents = list(env.agents)
    spaces = {a: env.action_space(a) for a in agents}

    def reset_fn(key):
        return env.reset(key)

    def step_fn(key, state, actions):
        return env.step(key, state, actions)

    def sample_fn(key):
        ks = jax.random.split(key, len(agents))
        return {a: spaces[a].sample(k) for a, k in zip(agents, ks)}

    return (reset_fn, step_fn, sample_fn, len(agents)), None


# -- reporting --------------------------------------------------------------------------------
def _fmt(x):
    if x is None:
        return "n/a"
    if x >= 1e9:
        return f"{x / 1e9:.2f} G"
    if x >= 1e6:
        return f"{x / 1e6:.2f} M"
    if x >= 1e3:
        return f"{x / 1e3:.1f} k"
    return f"{x:.0f}"


def report(rows, jaxmarl_note):
    by = {(r["env"], r["batch"]): r for r in rows}
    batches = sorted({r["batch"] for r in rows})
    lines = [
        "| batch | packhunt agent-steps/s | JaxMARL agent-steps/s | ratio (packhunt/JaxMARL) "
        "| packhunt env-steps/s | JaxMARL env-steps/s |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for b in batches:
        p, j = by.get(("packhunt", b)), by.get(("jaxmarl", b))
        pa = p["agent_steps_per_s"] if p else None
        ja = j["agent_steps_per_s"] if j else None
        ratio = f"{pa / ja:.2f}x" if pa and ja else "n/a"
        lines.append(
            f"| {b} | {_fmt(pa)} | {_fmt(ja)} | {ratio} "
            f"| {_fmt(p['env_steps_per_s'] if p else None)} | {_fmt(j['env_steps_per_s'] if j else None)} |"
        )
    lines += [
        "",
        "| env | batch | timed steps | compile s | best s | all repeats s |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["env"] != "packhunt", r["batch"])):
        reps = ", ".join(f"{t:.3f}" for t in r["times_s"])
        lines.append(
            f"| {r['env']} | {r['batch']} | {r['steps']} | {r['compile_s']:.2f} | {r['best_s']:.3f} | {reps} |"
        )
    if jaxmarl_note:
        lines += ["", f"JaxMARL not measured: {jaxmarl_note}"]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", default="1,64,1024,4096,16384", help="comma-separated batch sizes")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats per measurement (best kept)")
    parser.add_argument("--seconds", type=float, default=1.5, help="target seconds per timed measurement")
    parser.add_argument("--json", metavar="OUT", help="also write the results as JSON to OUT")
    args = parser.parse_args(argv)
    try:
        batches = [int(b) for b in args.batches.split(",") if b.strip()]
    except ValueError:
        parser.error(f"--batches {args.batches!r}: expected comma-separated integers")
    if not batches or min(batches) < 1:
        parser.error("--batches: need at least one batch size >= 1")
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.seconds <= 0:
        parser.error("--seconds must be > 0")

    envs = {"packhunt": packhunt_fns()}
    jm, jaxmarl_note = jaxmarl_fns()
    if jm is None:
        print(f"jaxmarl is not importable ({jaxmarl_note}); reporting packhunt only.", file=sys.stderr)
        print("Install it with: pip install jaxmarl==0.2.0", file=sys.stderr)
    else:
        envs["jaxmarl"] = jm

    cpu_count = os.cpu_count()
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cpu_count
    header = (
        f"jax {jax.__version__} | backend {jax.default_backend()} ({jax.devices()[0].device_kind}) | "
        f"CPUs {affinity} usable / {cpu_count} | Python {platform.python_version()} | {platform.machine()}"
    )
    print(header, flush=True)

    rows = []
    t_start = time.perf_counter()
    for b in batches:
        for name, (reset_fn, step_fn, sample_fn, n_agents) in envs.items():
            r = measure(name, reset_fn, step_fn, sample_fn, n_agents, b, args.repeats, args.seconds)
            rows.append(r)
            print(
                f"  {name:8s} batch {b:6d}: {r['steps']:7d} steps in {r['best_s']:.3f} s -> "
                f"{_fmt(r['agent_steps_per_s'])} agent-steps/s (compile {r['compile_s']:.2f} s)",
                file=sys.stderr,
                flush=True,
            )
    total = time.perf_counter() - t_start
    print()
    print(report(rows, jaxmarl_note))
    print(f"\nTotal wall time {total:.1f} s.")

    if args.json:
        payload = {
            "jax_version": jax.__version__,
            "backend": jax.default_backend(),
            "cpu_count": cpu_count,
            "cpus_usable": affinity,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "jaxmarl": None if jm is None else "MPE_simple_tag_v3(num_adversaries=4, num_good_agents=1)",
            "jaxmarl_note": jaxmarl_note,
            "args": vars(args),
            "results": rows,
            "total_wall_s": total,
        }
        with open(args.json, "w") as fh:
            json.dump(payload, fh, indent=2)
        print(f"Wrote {args.json}")


if __name__ == "__main__":
    main()
