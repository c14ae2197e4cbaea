"""Agent-steps per second of the PettingZoo wrapper against the batched Gymnasium env, as a learner sees them.

Both are driven from the host, as a learner that speaks numpy drives them: random actions drawn with numpy on the
host every step, and every step's observations read back as numpy arrays.

* PettingZoo: one ``packhunt.wrappers.pettingzoo.parallel_env(scenario)``, a dict of actions per step, ``reset()`` when the
  episode ends (inside the timing). Its agent-steps count every agent it hands out: 4 in the group, 12 in the
  swarm of 12 (there the 8 backups' actions are ignored, but they are counted).
* Batched: ``packhunt.wrappers.vector.make_vector_env(scenario, num_worlds=N)`` (default N = 256), ``step`` with
  ``[num_envs]`` actions, autoreset inside. Its agent-steps are its sub-envs: 4 per world in both scenarios
  (the acting UAVs).

Each env is first warmed up (compilation excluded), then stepped for about ``--seconds`` ``--repeats`` times; the
best repeat is kept. The ratio is batched / PettingZoo agent-steps per second. In the swarm the table also gives the
ratio per acting UAV (PettingZoo's agent-steps counted as the 4 attack-group UAVs whose actions count, as the batched
env counts them): that is the ratio of world-steps per second, the same work done.

    python benchmarks/vector_throughput.py [--worlds 256] [--scenarios group,swarm] [--repeats 3] [--seconds 1.0]
                                           [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import jax
import numpy as np

from packhunt.wrappers import parallel_env
from packhunt.wrappers import make_vector_env


def time_pettingzoo(scenario: str, seconds: float, rng) -> tuple[float, int]:
    """``(agent-steps/s, steps)`` of one repeat of the PettingZoo wrapper (already warm)."""
    env = parallel_env(scenario)
    env.reset(seed=int(rng.integers(2**31)))
    n_actions = env.action_space(env.possible_agents[0]).n
    agent_steps = steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        draws = rng.integers(0, n_actions, len(env.agents))
        env.step({agent: int(a) for agent, a in zip(env.agents, draws)})
        agent_steps += len(env.possible_agents)
        steps += 1
        if not env.agents:
            env.reset()
    return agent_steps / (time.perf_counter() - start), steps


def time_vector(env, seconds: float, rng) -> tuple[float, int]:
    """``(agent-steps/s, steps)`` of one repeat of the batched env (already warm)."""
    env.reset(seed=int(rng.integers(2**31)))
    n_actions = int(env.single_action_space.n)
    steps = 0
    checksum = 0.0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        obs, reward, *_ = env.step(rng.integers(0, n_actions, env.num_envs))
        checksum += float(obs[0, 0])  # the observations are on the host: read them
        steps += 1
    return env.num_envs * steps / (time.perf_counter() - start), steps


def warm_up(scenario: str, worlds: int, rng):
    """Compile every program both envs run (a PettingZoo episode's reset and step; the batched reset, step and
    the refill of its queued starts), outside the timing; returns the batched env."""
    start = time.perf_counter()
    time_pettingzoo(scenario, 0.2, rng)
    compile_pz = time.perf_counter() - start
    start = time.perf_counter()
    env = make_vector_env(scenario, worlds)
    time_vector(env, 0.2, rng)
    env._refill()  # noqa: SLF001 - the refill program, compiled here rather than inside a timed repeat
    return env, compile_pz, time.perf_counter() - start


def measure(scenario: str, worlds: int, repeats: int, seconds: float, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    env, compile_pz, compile_vec = warm_up(scenario, worlds, rng)
    pz, vec = [], []
    for _ in range(repeats):  # alternate, so that the machine's load falls on both alike
        pz.append(time_pettingzoo(scenario, seconds, rng)[0])
        vec.append(time_vector(env, seconds, rng)[0])
    acting = env.agents_per_world / env.core.n_uavs  # the share of PettingZoo's agents whose actions count
    return {"scenario": scenario, "uavs": env.core.n_uavs, "worlds": worlds, "sub_envs": env.num_envs,
            "pettingzoo_agent_steps_per_s": max(pz), "vector_agent_steps_per_s": max(vec),
            "ratio": max(vec) / max(pz), "ratio_per_acting_uav": max(vec) / (max(pz) * acting), "vector_world_steps_per_s": max(vec) / env.num_envs * worlds,
            "pettingzoo_repeats": pz, "vector_repeats": vec,
            "warm_up_s": {"pettingzoo": compile_pz, "vector": compile_vec}}


def fmt(value: float) -> str:
    for unit, scale in (("M", 1e6), ("k", 1e3)):
        if value >= scale:
            return f"{value / scale:.2f} {unit}"
    return f"{value:.0f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=256)
    parser.add_argument("--scenarios", default="group,swarm")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    rows = [measure(s, args.worlds, args.repeats, args.seconds, args.seed) for s in args.scenarios.split(",")]
    print(f"jax {jax.__version__} on {jax.default_backend()}, {platform.processor() or platform.machine()}; "
          f"best of {args.repeats}, about {args.seconds:g} s each, compilation excluded")
    print("| scenario | UAVs | PettingZoo agent-steps/s | batched agent-steps/s (N worlds, sub-envs) | ratio "
          "| ratio per acting UAV |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['scenario']} | {r['uavs']} | {fmt(r['pettingzoo_agent_steps_per_s'])} | "
              f"{fmt(r['vector_agent_steps_per_s'])} ({r['worlds']}, {r['sub_envs']}) | {r['ratio']:.0f}x "
              f"| {r['ratio_per_acting_uav']:.0f}x |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
