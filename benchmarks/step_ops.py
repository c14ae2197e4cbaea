"""Count the ops of the jitted, vmapped env step: StableHLO ops as lowered and HLO instructions as XLA compiled it.

    .venv/bin/python benchmarks/step_ops.py                           # this tree's src
    PYTHONPATH=OTHER/src .venv/bin/python benchmarks/step_ops.py      # another tree (git archive COMMIT src)

Two trees whose step has the same counts run the same amount of work a step; a count that grew is a cost to time
(``make bench-env``). The sensing fields at 0 are the paper's world (docs/performance.md).
"""

from __future__ import annotations

import argparse
import re

import jax
import jax.numpy as jnp

import packhunt


def step_ops(scenario: str, batch: int) -> tuple[int, int]:
    """``(StableHLO ops, compiled HLO instructions)`` of ``vmap(env.step)`` over ``batch`` envs of ``scenario``."""
    env, params = packhunt.make(scenario)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    actions = jnp.zeros((batch, env.n_uavs), jnp.int32)
    lowered = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None))).lower(keys, states, actions, params)
    stablehlo = len(re.findall(r"\bstablehlo\.[a-z_]+", lowered.as_text()))
    compiled = len(re.findall(r"^\s+(?:ROOT )?%\S+ = ", lowered.compile().as_text(), flags=re.M))
    return stablehlo, compiled


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--scenarios", default="group,swarm")
    args = ap.parse_args(argv)
    print(f"packhunt from {packhunt.__file__}, batch {args.batch}")
    for scenario in args.scenarios.split(","):
        stablehlo, compiled = step_ops(scenario, args.batch)
        print(f"{scenario}: {stablehlo} StableHLO ops, {compiled} compiled HLO instructions")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
