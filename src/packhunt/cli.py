"""The ``packhunt`` command line. Bad input exits with code 2 and a one-line message, no traceback."""

from __future__ import annotations

import argparse
import io
import json
import sys

import numpy as np

from packhunt.params import ConfigError, EnvParams, field_docs, param_names


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own exit code is 2 as well; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _param_help() -> str:
    docs = field_docs(EnvParams)
    lines = [f"  {name} (default {getattr(EnvParams(), name):g}): {docs.get(name, '')}" for name in param_names()]
    lines += ["  dt (default 0.2): integration step and decision period [s]", "  t_max (default 500): maximum time of the mission [s]"]
    return "parameters for --param NAME=VALUE:\n" + "\n".join(lines)


def _parse_overrides(items: list[str] | None) -> dict[str, str]:
    overrides = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ConfigError(f"--param {item!r} is malformed; expected NAME=VALUE, e.g. lambda_p=0.25")
        overrides[name.strip()] = value.strip()
    return overrides


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="packhunt", description="UAV-swarm attack-defense confrontation (Wang et al. 2023) in JAX.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser(
        "simulate",
        help="run one episode with a scripted policy",
        description="Run one episode with a scripted policy; print its outcome, optionally save, plot and animate it.",
        epilog=_param_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sim.add_argument("--scenario", choices=["group", "swarm"], default="group", help="one group of 4, or a swarm of groups in zones")
    sim.add_argument("--groups", type=int, default=None, help="number of groups of 4 (swarm; default 3)")
    sim.add_argument("--action-space", choices=["bio", "original"], default="bio", help="bio-inspired (9) or original (5) actions")
    sim.add_argument("--policy", default="heuristic", help="heuristic, random, or constant:<action> (default heuristic)")
    sim.add_argument("--enemy-accel", type=float, default=0.45, help="enemy's maximum acceleration [m/s^2] (default 0.45)")
    sim.add_argument("--seed", type=int, default=0, help="PRNG seed of the layout and the policy (default 0)")
    sim.add_argument("--init", metavar="FILE.json", help="start from the bodies in this JSON file instead of a seeded layout")
    sim.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a parameter by name (repeatable; see below)")
    sim.add_argument("--steps", type=int, default=None, help="stop after N steps (default: until the episode ends)")
    sim.add_argument("--trajectory", metavar="OUT.npz", help="save the per-step arrays")
    sim.add_argument("--plot", metavar="OUT.png", help="draw the trajectories (like Figures 20/22)")
    sim.add_argument("--curves", metavar="OUT.png", help="draw speeds and distances over time (like Figures 21/23)")
    sim.add_argument("--animate", metavar="OUT.gif", help="animate the episode (like Videos S1/S2)")
    sim.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    sim.set_defaults(func=cmd_simulate)
    return parser


def cmd_simulate(args) -> int:
    import jax

    from packhunt.env import make
    from packhunt.evaluate import simulate
    from packhunt.policies import get_policy
    from packhunt.sim.layout import load_layout
    from packhunt.sim.outcome import OUTCOME_NAMES

    overrides = {"enemy_max_accel": args.enemy_accel, **_parse_overrides(args.param)}
    if args.groups is not None and args.scenario == "group" and args.groups != 1:
        raise ConfigError(f"--groups {args.groups} is out of range for the group scenario; allowed: 1")
    env, params = make(args.scenario, groups=args.groups, action_space=args.action_space, **overrides)
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps {args.steps} is out of range; allowed: >= 1")
    policy = get_policy(args.policy, env)
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(args.seed))
    if args.init:
        _, state = env.reset_to(load_layout(args.init, env.n_uavs, params), params)
    else:
        _, state = env.reset(key_layout, params)
    n_steps = env.max_steps if args.steps is None else min(args.steps, env.max_steps)
    traj = simulate(env, params, policy, key_run, state, n_steps)
    dt = env.config.dt

    if args.trajectory:
        _save_trajectory(args.trajectory, traj, state, dt)
    if args.plot:
        from packhunt.viz.plots import plot_trajectory

        plot_trajectory(traj, params, env.n_groups, args.plot, dt=dt, base=np.asarray(state.base))
    if args.curves:
        from packhunt.viz.plots import plot_state_curves

        plot_state_curves(traj, env.n_groups, args.curves, dt=dt, attack_range=float(params.attack_range))
    if args.animate:
        from packhunt.viz.animate import animate_trajectory

        animate_trajectory(traj, params, env.n_groups, args.animate, dt=dt, base=np.asarray(state.base))

    summary = {
        "outcome": OUTCOME_NAMES[traj.outcome],
        "steps": traj.steps,
        "time_s": round(traj.steps * dt, 6),
        "scenario": args.scenario,
        "groups": env.n_groups,
        "action_space": args.action_space,
        "policy": args.policy,
        "seed": args.seed,
        "enemy_max_accel": float(params.enemy_max_accel),
        "final": {
            "uav_pos": traj.uav_pos[-1].tolist(),
            "uav_vel": traj.uav_vel[-1].tolist(),
            "enemy_pos": traj.enemy_pos[-1].tolist(),
            "enemy_vel": traj.enemy_vel[-1].tolist(),
        },
    }
    if args.json:
        print(json.dumps(summary))
    else:
        from rich.console import Console

        Console().print(
            f"[bold]{summary['outcome']}[/bold] after {traj.steps} steps ({summary['time_s']:.1f} s): "
            f"{args.scenario} of {env.n_uavs} UAVs, policy {args.policy}, enemy a_max {summary['enemy_max_accel']:g} m/s², seed {args.seed}"
        )
    return 0


def _save_trajectory(path, traj, state, dt):
    from packhunt.io import atomic_path

    buf = io.BytesIO()
    np.savez(
        buf,
        uav_pos=traj.uav_pos,
        uav_vel=traj.uav_vel,
        enemy_pos=traj.enemy_pos,
        enemy_vel=traj.enemy_vel,
        actions=traj.actions,
        reward=traj.reward,
        attack_group=traj.attack_group,
        base=np.asarray(state.base),
        dt=np.float64(dt),
        outcome=np.int32(traj.outcome),
    )
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"packhunt {args.command}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"packhunt {args.command}: error: {err.strerror or err}: {err.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
