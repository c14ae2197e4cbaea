"""Environment throughput: packhunt's group env against JaxMARL's MPE simple_tag, and against itself as a JaxMARL env.

Both environments run under one harness: ``jax.jit`` of a ``jax.lax.scan`` over steps of a
``jax.vmap`` over the batch; every step draws uniformly random actions inside the scan, steps
the env (auto-resetting finished episodes) and folds the rewards and observations into a
per-env checksum so XLA cannot drop any of the step's work.

* packhunt: ``packhunt.make("group")`` (4 UAVs, bio-inspired actions) wrapped in
  :class:`packhunt.AutoResetWrapper`; actions int ``[4]`` uniform in ``[0, n_actions)``.
* JaxMARL: ``jaxmarl.make("MPE_simple_tag_v3", num_adversaries=4, num_good_agents=1)`` with
  its other defaults (its ``step`` auto-resets); actions a dict of one ``Discrete`` sample per
  agent (5 agents).
* packhunt-sensing: the same group env sensing the robustness report's combined setting (delay 0.6 s, noise 2 m and
  0.2 m/s, message loss 0.3; ``EnvConfig.sensing`` on): what the world the paper assumed away costs a step.
* packhunt-jaxmarl: the same group env as a JaxMARL ``MultiAgentEnv``
  (:func:`packhunt.wrappers.jaxmarl.jaxmarl_env`) inside JaxMARL's ``LogWrapper``, as JaxMARL's baselines run an env
  (its ``step`` auto-resets); the same actions as packhunt's, one dict entry per agent. Its agent-steps/s over
  packhunt's is the wrapper's cost (issue 36's target: at least 80% at batch 4096).

Agent-steps = batch x steps x agents (4 for packhunt, 5 for simple_tag). For every (env, batch)
the rollout is traced and compiled once (reported separately, not in the throughput): a
``lax.scan`` of a fixed length (256 steps at small batches, 8 at big ones) repeated by a
``fori_loop`` whose trip count is an argument, so one program times any number of steps. It is
warmed up, a few runs estimate the time per step, then a fixed number of steps chosen to take
about ``--seconds`` is timed ``--repeats`` times with ``block_until_ready``; the best is kept.

    python benchmarks/env_throughput.py [--batches 1,64,1024,4096,16384] [--repeats 3]
                                        [--seconds 1.5] [--envs packhunt,jaxmarl,packhunt-jaxmarl] [--json OUT]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp

import packhunt
from packhunt.params import COMBINED


# -- the harness ------------------------------------------------------------------------------
def _checksum(tree):
    """A scalar that depends on every leaf, so nothing the step computes is dead code."""
    leaves = jax.tree_util.tree_leaves(tree)
    return sum(jnp.sum(jnp.asarray(x, jnp.float32)) for x in leaves)


def scan_length(batch: int) -> int:
    """Steps per ``lax.scan``: long at small batches, 8 at big ones (a chunk stays well under 1 s)."""
    return int(max(8, min(256, 2**15 // batch)))


def make_rollout(reset_fn, step_fn, sample_fn, chunk: int):
    """``(keys [B, 2], n_chunks) -> checksum [B]``: reset, then ``n_chunks * chunk`` random steps.

    The steps run in a ``lax.scan`` of ``chunk`` steps, repeated ``n_chunks`` times by a
    ``fori_loop`` whose trip count is a traced argument, so one compiled program times any number
    of steps. ``reset_fn(key) -> (obs, state)``, ``step_fn(key, state, actions) -> (obs, state,
    reward, ...)`` and ``sample_fn(key) -> actions`` act on a single env; they are vmapped here.
    """
    v_reset = jax.vmap(reset_fn)
    v_step = jax.vmap(step_fn)
    v_sample = jax.vmap(sample_fn)
    v_split = jax.vmap(lambda k: jax.random.split(k, 3))
    v_checksum = jax.vmap(_checksum)

    def body(carry, _):
        keys, state, acc = carry
        k = v_split(keys)
        actions = v_sample(k[:, 1])  # uniformly random actions, drawn inside the scan
        out = v_step(k[:, 2], state, actions)  # auto-resets finished episodes
        obs, state, reward = out[0], out[1], out[2]
        return (k[:, 0], state, acc + v_checksum(reward) + v_checksum(obs)), None

    def rollout(keys, n_chunks):
        k = v_split(keys)
        _, state = v_reset(k[:, 1])
        carry = (k[:, 0], state, jnp.zeros(keys.shape[0], jnp.float32))
        carry = jax.lax.fori_loop(
            0, n_chunks, lambda _, c: jax.lax.scan(body, c, None, length=chunk)[0], carry
        )
        return carry[2]

    return jax.jit(rollout)


def _run(compiled, keys, n_chunks):
    n = jnp.asarray(n_chunks, jnp.int32)
    t0 = time.perf_counter()
    compiled(keys, n).block_until_ready()
    return time.perf_counter() - t0


def prepare(name, reset_fn, step_fn, sample_fn, n_agents, batch, seconds, seed=0):
    """Compile (timed), warm up and calibrate one (env, batch); returns a dict to time with."""
    keys = jax.random.split(jax.random.PRNGKey(seed), batch)
    chunk = scan_length(batch)

    # 1. Trace and compile once (timed and reported; excluded from the throughput).
    t0 = time.perf_counter()
    compiled = make_rollout(reset_fn, step_fn, sample_fn, chunk).lower(keys, jnp.int32(1)).compile()
    compile_s = time.perf_counter() - t0

    # 2. Warm up and estimate the time of one chunk: double the chunks until a run takes 0.2 s,
    #    then keep the faster of two runs of that size (load elsewhere only ever slows a run).
    _run(compiled, keys, 1)
    n, t = 1, _run(compiled, keys, 1)
    while t < 0.2 and n < 2**20:
        n *= 2
        t = _run(compiled, keys, n)
    t = min(t, _run(compiled, keys, n))
    n_chunks = max(1, round(seconds / (t / n)))
    return {
        "env": name,
        "batch": batch,
        "agents": n_agents,
        "scan_length": chunk,
        "steps": n_chunks * chunk,
        "compile_s": compile_s,
        "times_s": [],
        "_compiled": compiled,
        "_keys": keys,
        "_n_chunks": n_chunks,
    }


def time_once(prep):
    """One timed run of the fixed number of steps; appends its time."""
    prep["times_s"].append(_run(prep["_compiled"], prep["_keys"], prep["_n_chunks"]))


def finish(prep):
    """The public result of a prepared, timed (env, batch): best repeat and rates."""
    r = {k: v for k, v in prep.items() if not k.startswith("_")}
    r["best_s"] = min(r["times_s"])
    env_steps = r["batch"] * r["steps"]
    r["env_steps_per_s"] = env_steps / r["best_s"]
    r["agent_steps_per_s"] = env_steps * r["agents"] / r["best_s"]
    return r


# -- the two environments ---------------------------------------------------------------------


def packhunt_fns(**world):
    env, params = packhunt.make("group", action_space="bio", **world)
    wrapped = packhunt.AutoResetWrapper(env)
    n_uavs, n_actions = env.n_uavs, env.n_actions

    def reset_fn(key):
        return wrapped.reset(key, params)

    def step_fn(key, state, actions):
        return wrapped.step(key, state, actions, params)

    def sample_fn(key):
        return jax.random.randint(key, (n_uavs,), 0, n_actions)

    return reset_fn, step_fn, sample_fn, n_uavs


@contextlib.contextmanager
def _quiet_stdout():
    """Send file descriptor 1 to /dev/null for the block (when stdout has one)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def jaxmarl_fns():
    """``None`` (with the reason) when jaxmarl can't be imported or made."""
    try:
        with _quiet_stdout():  # jaxmarl prints on import (and resets sys.stdout, hence the fd)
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


def packhunt_jaxmarl_fns():
    """packhunt's group as a JaxMARL env in JaxMARL's ``LogWrapper``; ``None`` (with the reason) without jaxmarl."""
    try:
        with _quiet_stdout():  # jaxmarl prints on import
            from jaxmarl.wrappers.baselines import LogWrapper

            from packhunt.wrappers.jaxmarl import jaxmarl_env

            env = LogWrapper(jaxmarl_env("group", action_space="bio"))
    except Exception as err:  # ImportError: no jaxmarl
        return None, f"{type(err).__name__}: {err}"
    agents, n_actions = list(env.agents), env.action_space(env.agents[0]).n

    def sample_fn(key):  # packhunt's draw, one entry per agent
        ids = jax.random.randint(key, (len(agents),), 0, n_actions)
        return {agent: ids[i] for i, agent in enumerate(agents)}

    return (env.reset, env.step, sample_fn, len(agents)), None


ENVS = {"packhunt": lambda: (packhunt_fns(), None), "jaxmarl": jaxmarl_fns, "packhunt-jaxmarl": packhunt_jaxmarl_fns,
        "packhunt-sensing": lambda: (packhunt_fns(**COMBINED), None)}
WRAPPER_TARGET = 0.8  # the JaxMARL wrapper's agent-steps/s over packhunt's own at batch 4096 (issue 36)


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


def wrapper_report(rows) -> list[str]:
    """The JaxMARL wrapper's agent-steps/s beside packhunt's own, batch by batch, and its ratio at 4096."""
    by = {(r["env"], r["batch"]): r["agent_steps_per_s"] for r in rows}
    batches = sorted(b for env, b in by if env == "packhunt-jaxmarl" and ("packhunt", b) in by)
    if not batches:
        return []
    lines = ["", "| batch | packhunt agent-steps/s | as a JaxMARL env in LogWrapper | ratio (wrapper/packhunt) |",
             "|---:|---:|---:|---:|"]
    for b in batches:
        own, wrapped = by[("packhunt", b)], by[("packhunt-jaxmarl", b)]
        lines.append(f"| {b} | {_fmt(own)} | {_fmt(wrapped)} | {wrapped / own:.0%} |")
    if 4096 in batches:
        ratio = by[("packhunt-jaxmarl", 4096)] / by[("packhunt", 4096)]
        verdict = "meets" if ratio >= WRAPPER_TARGET else "misses"
        lines += ["", f"At batch 4096 the JaxMARL wrapper ran at {ratio:.0%} of packhunt's agent-steps/s ({verdict} "
                      f"the target of {WRAPPER_TARGET:.0%})."]
    return lines


def sensing_report(rows) -> list[str]:
    """The step sensing the combined setting against the plain one, at each batch both ran."""
    by = {(r["env"], r["batch"]): r["agent_steps_per_s"] for r in rows}
    batches = sorted(b for env, b in by if env == "packhunt-sensing" and ("packhunt", b) in by)
    if not batches:
        return []
    head = "Sensing the combined setting (packhunt-sensing) against the paper's world (packhunt), agent-steps/s:"
    return ["", head] + [
        f"- batch {b}: {_fmt(by[('packhunt-sensing', b)])} against {_fmt(by[('packhunt', b)])}, "
        f"{by[('packhunt-sensing', b)] / by[('packhunt', b)]:.0%}" for b in batches]


def report(rows, jaxmarl_note):
    by = {(r["env"], r["batch"]): r for r in rows}
    batches = sorted({r["batch"] for r in rows if r["env"] != "packhunt-jaxmarl"})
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
        "| env | batch | scan length | timed steps | trace+compile s | best s | all repeats s |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in sorted(rows, key=lambda r: (list(ENVS).index(r["env"]), r["batch"])):
        reps = ", ".join(f"{t:.3f}" for t in r["times_s"])
        lines.append(
            f"| {r['env']} | {r['batch']} | {r['scan_length']} | {r['steps']} "
            f"| {r['compile_s']:.2f} | {r['best_s']:.3f} | {reps} |"
        )
    lines += wrapper_report(rows) + sensing_report(rows)
    if jaxmarl_note:
        lines += ["", f"JaxMARL not measured: {jaxmarl_note}"]
    return "\n".join(lines)


def _loadavg():
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", default="1,64,1024,4096,16384", help="comma-separated batch sizes")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats per measurement (best kept)")
    parser.add_argument("--seconds", type=float, default=1.5, help="target seconds per timed measurement")
    parser.add_argument("--envs", default=",".join(ENVS), help=f"comma-separated, of {', '.join(ENVS)}")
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

    names = [name.strip() for name in args.envs.split(",") if name.strip()]
    if not names or set(names) - set(ENVS):
        parser.error(f"--envs {args.envs!r}: expected some of {', '.join(ENVS)}")
    envs, jaxmarl_note = {}, None
    for name in [n for n in ENVS if n in names]:
        fns, note = ENVS[name]()
        if fns is None:
            jaxmarl_note = note
            print(f"{name}: jaxmarl is not importable ({note}); not measured.", file=sys.stderr)
            print("Install it with: pip install 'packhunt[jaxmarl]' (jaxmarl==0.2.0)", file=sys.stderr)
        else:
            envs[name] = fns

    cpu_count = os.cpu_count()
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cpu_count
    header = (
        f"jax {jax.__version__} | backend {jax.default_backend()} ({jax.devices()[0].device_kind}) | "
        f"CPUs {affinity} usable / {cpu_count} | Python {platform.python_version()} | {platform.machine()}"
    )
    print(header, flush=True)
    load_before = _loadavg()

    rows = []
    t_start = time.perf_counter()
    for b in batches:
        preps = [prepare(name, *fns, b, args.seconds) for name, fns in envs.items()]
        # Repeats alternate between the envs, so a burst of load elsewhere hits both alike.
        for _ in range(args.repeats):
            for prep in preps:
                time_once(prep)
        for prep in preps:
            r = finish(prep)
            rows.append(r)
            print(
                f"  {r['env']:16s} batch {b:6d}: {r['steps']:7d} steps in {r['best_s']:.3f} s -> "
                f"{_fmt(r['agent_steps_per_s'])} agent-steps/s (compile {r['compile_s']:.2f} s)",
                file=sys.stderr,
                flush=True,
            )
        del preps
    total = time.perf_counter() - t_start
    print()
    print(report(rows, jaxmarl_note))
    load_after = _loadavg()
    print(
        f"\n{header}\nTotal wall time {total:.1f} s; 1-min load average {load_before} before, "
        f"{load_after} after (other processes on the machine skew the figures)."
    )

    if args.json:
        payload = {
            "jax_version": jax.__version__,
            "backend": jax.default_backend(),
            "cpu_count": cpu_count,
            "cpus_usable": affinity,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "jaxmarl": "MPE_simple_tag_v3(num_adversaries=4, num_good_agents=1)" if "jaxmarl" in envs else None,
            "packhunt-jaxmarl": "LogWrapper(jaxmarl_env('group'))" if "packhunt-jaxmarl" in envs else None,
            "jaxmarl_note": jaxmarl_note,
            "args": vars(args),
            "results": rows,
            "total_wall_s": total,
            "loadavg_1min_before": load_before,
            "loadavg_1min_after": load_after,
        }
        with open(args.json, "w") as fh:
            json.dump(payload, fh, indent=2)
        print(f"Wrote {args.json}")


if __name__ == "__main__":
    main()
