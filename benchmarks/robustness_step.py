"""What a step of the robustness report's envs costs (``make robustness``, docs/performance.md): ms per step of dt
of a vmapped ``lax.scan`` over ``--lanes`` lanes, every lane live, at the combined setting (the env senses, the ring
at 1.0 s), for the scripted policies, the learned run folders (seed index 0, sampled; a held policy's decision
every ``decision_period`` steps, its ms divided by them) and every action 0 (the env alone).

    .venv/bin/python benchmarks/robustness_step.py --scenario swarm --lanes 688,1376,2752

1376 lanes is what the report runs (an eighth of a policy's 11 rows x 1000 episodes). Best of 3 scans.
"""

from __future__ import annotations

import argparse
import json
import sys

import jax
import jax.numpy as jnp

from packhunt.app.robustness import learned_player, player_env, scripted_player
from packhunt.core.env import actor_env
from packhunt.core.evaluate import actor_policy
from packhunt.core.scripted import get_policy
from packhunt.params import COMBINED
from report_rows import scan_ms  # a sibling benchmark: the timed scan of a vmapped step

GROUPS = {"group": 1, "swarm": 3}


def step_ms(env, params, policy, lanes: int, iterations: int) -> float:
    """ms of one step of ``env`` (one call of its ``step``) under ``policy`` over ``lanes`` lanes
    (:func:`report_rows.scan_ms`)."""
    keys = jax.random.split(jax.random.PRNGKey(1), lanes)
    _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    return scan_ms(env, policy, states, keys, params, None, iterations)


def at_combined(params, accel: float):
    """``params`` at the combined setting and enemy a_max ``accel``."""
    return params.replace(**{k: jnp.float32(v) for k, v in COMBINED.items()}, enemy_max_accel=jnp.float32(accel))


def rows(name: str, scenario: str, accel: float):
    """``[(label, env, params, policy, steps of dt a step)]`` of a scripted name or a run folder (and, for a scripted
    one, every action 0 in the same env)."""
    groups = GROUPS[scenario]
    if "/" not in name:
        env, params = player_env(scripted_player(name), scenario, groups)
        params = at_combined(params, accel)
        zeros = jnp.zeros(env.n_uavs, jnp.int32)
        every_0 = ("every action 0", env, params, lambda k, s, p: zeros, 1)
        return [(name, env, params, get_policy(name, env), 1), every_0]
    player = learned_player(name, "sampled")
    env, params = player_env(player, scenario, groups)
    params = at_combined(params, accel)
    spec = player.learned.spec
    held = actor_env(env, spec.obs_stack, spec.decision_period)
    policy = actor_policy(spec.network().apply, player.learned.actor_params, held, "sampled")
    return [(name, held, params, policy, spec.decision_period)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=sorted(GROUPS), default="swarm")
    parser.add_argument("--policies", default="formation,checkpoints/bio-robust,checkpoints/bio",
                        help="comma-separated scripted names and run folders")
    parser.add_argument("--lanes", default="1376", help="comma-separated lane counts")
    parser.add_argument("--enemy-accel", type=float, default=0.75, help="enemy a_max [m/s^2]")
    parser.add_argument("--iterations", type=int, default=50, help="steps of each scan")
    args = parser.parse_args(argv)
    try:
        lanes = [int(x) for x in args.lanes.split(",")]
    except ValueError:
        lanes = [0]
    if min(lanes) < 1 or args.iterations < 1 or args.enemy_accel <= 0:
        print("robustness_step: --lanes (integers >= 1), --iterations (>= 1) or --enemy-accel (> 0) is out of range",
              file=sys.stderr)
        return 2
    for name in filter(None, args.policies.split(",")):
        for label, env, params, policy, period in rows(name, args.scenario, args.enemy_accel):
            for n in lanes:
                ms = step_ms(env, params, policy, n, args.iterations) / period
                print(json.dumps(dict(policy=label, scenario=args.scenario, lanes=n, ms_per_dt=round(ms, 3),
                                      us_per_lane_dt=round(1e3 * ms / n, 2))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
