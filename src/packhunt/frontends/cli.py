"""The ``packhunt`` command line. Bad input exits with code 2 and a one-line message, no traceback."""

from __future__ import annotations

import argparse
import io
import json
import math
import shlex
import sys
import time
from datetime import timedelta
from pathlib import Path

import jax
import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from packhunt.app import results, trained
from packhunt.core.env import make
from packhunt.core.evaluate import evaluate_grid, replay_episode, simulate
from packhunt.frontends.export import export_checkpoint
from packhunt.io import atomic_write_bytes
from packhunt.params import (ACTION_SPACES, MODES, SCENARIOS, STATIC_FIELDS, ConfigError, EnvConfig, EnvParams,
                             default_params, field_docs, param_names)
from packhunt.core.scripted import get_policy
from packhunt.frontends.report import ReportConfig, build_report
from packhunt.app.results import parse_values
from packhunt.assignments import parse_assignments
from packhunt.sim.layout import load_layout
from packhunt.sim.outcome import OUTCOME_NAMES
from packhunt.frontends.sweep import load_config, print_table, run_sweep
from packhunt.train import checkpoint
from packhunt.train.config import PRESETS, help_text, make_config, training_overrides
from packhunt.train.interrupt import EXIT_CODE
from packhunt.train.runner import train
from packhunt.viz.animate import animate_trajectory
from packhunt.viz.html import write_episode_html
from packhunt.viz.plots import plot_state_curves, plot_trajectory


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own exit code is 2 as well; keep its usage line
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _param_help() -> str:
    """``--param``'s fields with the defaults of the code (``default_params``, ``EnvConfig``): the group's, and how a
    swarm's differs where it does."""
    docs = {**field_docs(EnvParams), **field_docs(EnvConfig)}
    swarm_groups = make("swarm")[0].n_groups  # the swarm's default size
    lines = [f"  {name} (default {_scenario_default(name, swarm_groups)}): {docs.get(name, '')}"
             for name in param_names()]
    config = EnvConfig()
    lines += [f"  {name} (default {getattr(config, name):g}): {docs.get(name, '')}" for name in STATIC_FIELDS]
    return ("parameters for --param NAME=VALUE (defaults of the group of 4, and of the swarm where they differ):\n"
            + "\n".join(lines))


def _scenario_default(name: str, swarm_groups: int) -> str:
    """The default of EnvParams field ``name`` in each scenario, from ``default_params``: e.g. ``100 for the group;
    the swarm's depends on its groups: 58.33 a group, 175 for 3``."""
    group = getattr(default_params("group", 1), name)
    one, default = (getattr(default_params("swarm", g), name) for g in (1, swarm_groups))
    if group == one == default:
        return f"{group:g}"
    if one == default:
        return f"{group:g} for the group, {one:g} for the swarm"
    per = f"{one:.4g} a group" if math.isclose(default, swarm_groups * one) else f"{one:.4g} for 1 group"
    return f"{group:g} for the group; the swarm's depends on its groups: {per}, {default:g} for {swarm_groups}"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="packhunt", description="UAV-swarm attack-defense confrontation (Wang et al. 2023) in JAX.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (_add_simulate, _add_train, _add_eval, _add_reproduce, _add_sweep, _add_export):
        add(sub)
    return parser


def _add_simulate(sub) -> None:
    sim = sub.add_parser(
        "simulate",
        help="run one episode with a scripted policy",
        description="Run one episode with a scripted policy; print its outcome, optionally save, plot and animate it.",
        epilog=_param_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    swarm_groups, enemy_accel = make("swarm")[0].n_groups, EnvParams().enemy_max_accel
    sim.add_argument("--scenario", choices=SCENARIOS, default="group",
                     help="one group of 4, or a swarm of groups in zones (its field_length follows --groups)")
    sim.add_argument("--groups", type=int, default=None, help=f"number of groups of 4 (swarm; default {swarm_groups})")
    sim.add_argument("--action-space", choices=ACTION_SPACES, default="bio", help="bio-inspired (9) or original (5) actions")
    sim.add_argument("--policy", default="heuristic", help="formation, heuristic, random, or constant:<action> (default heuristic)")
    sim.add_argument("--enemy-accel", type=float, default=enemy_accel,
                     help=f"enemy's maximum acceleration [m/s^2] (default {enemy_accel:g})")
    sim.add_argument("--seed", type=int, default=0, help="PRNG seed of the layout and the policy (default 0)")
    sim.add_argument("--init", metavar="FILE.json", help="start from the bodies in this JSON file instead of a seeded layout")
    sim.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a parameter by name (repeatable; see below)")
    sim.add_argument("--steps", type=int, default=None, help="stop after N steps (default: until the episode ends)")
    sim.add_argument("--trajectory", metavar="OUT.npz", help="save the per-step arrays")
    sim.add_argument("--plot", metavar="OUT.png", help="draw the trajectories (like Figures 20/22)")
    sim.add_argument("--curves", metavar="OUT.png", help="draw speeds and distances over time (like Figures 21/23)")
    sim.add_argument("--animate", metavar="OUT.gif", help="animate the episode (like Videos S1/S2)")
    sim.add_argument("--html", metavar="OUT.html", help="a self-contained page that plays the episode in a browser, offline")
    sim.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    sim.set_defaults(func=cmd_simulate)


def _add_train(sub) -> None:
    tr = sub.add_parser(
        "train",
        help="train a MAPPO policy on one group of 4 (or, --param groups=G, on a whole swarm)",
        description="Train MAPPO (shared actor on local observations, centralised critic) on one group of 4, or with "
                    "--param groups=G directly on a swarm of 4G UAVs without grouping (the ablation of §3.2).",
        epilog="training parameters for --param GROUP.NAME=VALUE (or the flat name given; none = off):\n" + help_text()
               + "\n\nthe world: --param env.NAME=VALUE (or NAME=VALUE) for any EnvParams field of `packhunt simulate "
               "--help` but enemy_max_accel (the training field above), stored in the checkpoint as its world",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    tr.add_argument("--preset", choices=list(PRESETS), default="fast", help="fast (2-core CPU), flagship (the stacked policy of Tables 4-5), scratch (no teacher: a curriculum on the enemy) or paper (Table 2)")
    tr.add_argument("--action-space", choices=ACTION_SPACES, default="bio", help="bio-inspired (9) or original (5)")
    tr.add_argument("--enemy-accel", type=float, default=None,
                    help="enemy's maximum acceleration [m/s^2] (default: the preset's, 0.45; the curriculum's end with one)")
    tr.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    tr.add_argument("--out", required=True, metavar="runs/NAME", help="run folder: metrics.csv, tb/, checkpoints")
    tr.add_argument("--resume", action="store_true",
                    help="continue the run in --out from its latest valid checkpoint, with the options it was started "
                         "with; a larger --total-steps extends it (see run.total_steps below)")
    tr.add_argument("--total-steps", type=int, default=None,
                    help="PPO env-steps to train for, rounded up to whole chunks; the warm start's (warm_start.rounds) come "
                         "on top; the run says its total before it starts")
    tr.add_argument("--param", action="append", metavar="NAME=VALUE",
                    help="override a training parameter by its group.name (e.g. ppo.lr=1e-3, curriculum.start=none), "
                         "or set the world's EnvParams field env.NAME (the fields of `packhunt simulate --help`), e.g. "
                         "env.weight_encircle=5 (repeatable; see below)")
    tr.add_argument("--no-progress", action="store_true",
                    help="one plain line per DAgger round and PPO chunk instead of the bars (also when stdout is not a "
                         "terminal)")
    tr.set_defaults(func=cmd_train)


def _add_eval(sub) -> None:
    ev = sub.add_parser(
        "eval",
        help="evaluate a checkpoint or a scripted policy over many episodes",
        description="Evaluate a learned or scripted policy over fresh episodes. A cell is one (groups, enemy a_max, "
                    "mode) of the grid: its episodes run as one vmapped program, the cells one after another, each "
                    "reported as it ends.",
        epilog=_param_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    who = ev.add_mutually_exclusive_group(required=True)
    who.add_argument("--checkpoint", metavar="PATH",
                     help="a checkpoint file, or a run folder: its best.ckpt (each seed's best greedy policy on its "
                          "held-out episodes), else its latest valid checkpoint; the output names the file read")
    who.add_argument("--policy", help="a scripted policy: formation, heuristic, random, constant:<action>")
    ev.add_argument("--action-space", choices=ACTION_SPACES, default="bio", help="for --policy (default bio)")
    ev.add_argument("--scenario", choices=SCENARIOS, default=None,
                    help="one group of 4, or a swarm (default: group for 1 group, swarm for more)")
    ev.add_argument("--groups", default=None, metavar="G[,G...]",
                    help="number of groups of 4, or a list (e.g. 1,3,6); default 1 (group) or 3 (swarm)")
    ev.add_argument("--enemy-accel", default="0.45", metavar="A | A,B,... | START:STOP:STEP",
                    help="enemy's maximum acceleration [m/s^2]: a value, a list, or an inclusive range (a cell each)")
    ev.add_argument("--out", metavar="DIR", help="write eval.csv, eval.json and eval.md of every cell to DIR")
    ev.add_argument("--episodes", type=int, default=1000, help="fresh episodes a cell (default 1000)")
    ev.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes (default 0)")
    ev.add_argument("--mode", choices=[*MODES, "both"], default="both", help="action selection of a checkpoint")
    ev.add_argument("--seed-index", type=int, default=0, help="which of a multi-seed run's policies (default 0)")
    ev.add_argument("--param", action="append", metavar="NAME=VALUE", help="override an environment parameter")
    ev.add_argument("--json", action="store_true", help="print one JSON object (the progress goes to stderr)")
    ev.add_argument("--no-progress", action="store_true",
                    help="one plain line per cell instead of the progress bar (also when the output is not a terminal)")
    ev.add_argument("--html", metavar="OUT.html",
                    help="a self-contained page that plays episode --html-episode of the grid's one cell, offline")
    ev.add_argument("--html-episode", type=int, default=None, metavar="N",
                    help="which episode --html plays: 0 to --episodes - 1 (default 0)")
    ev.set_defaults(func=cmd_eval)


def _add_reproduce(sub) -> None:
    rp = sub.add_parser(
        "reproduce",
        help="write results/REPORT.md: Tables 3-5 and Figures 17-23, ours beside the paper's",
        description="Evaluate the shipped checkpoints (or retrain them with --train) and write the reproduction report; "
                    "--checkpoint adds your own runs to Tables 3-5.",
    )
    rp.add_argument("--out", default="results", help="folder of REPORT.md and its images (default results)")
    rp.add_argument("--episodes", type=int, default=1000, help="episodes per cell of Tables 3-5 (default 1000)")
    rp.add_argument("--scale-episodes", type=int, default=100, help="episodes per cell of the scale study (default 100)")
    rp.add_argument("--seed", type=int, default=0, help="PRNG seed of the evaluation episodes (default 0)")
    rp.add_argument("--train", action="store_true",
                    help="retrain Table 3's ours first: one seed of each action space from scratch (the scratch preset, "
                         "seed 0), into OUT/train/bio-scratch and OUT/train/original-scratch; the report then uses them")
    rp.add_argument("--train-flagship", action="store_true",
                    help="retrain the flagship of both action spaces first (one seed each, the flagship preset; "
                         "about 25 min each on 2 cores); the eq. (40) and 0.45-only rows stay the shipped checkpoints")
    rp.add_argument("--train-steps", type=int, default=None,
                    help="env-steps (decisions) of each run that --train or --train-flagship trains (default: each "
                         "preset's own)")
    rp.add_argument("--checkpoint", action="append", dest="checkpoints", metavar="PATH",
                    help="your run (a checkpoint file, or a run folder: its best.ckpt) as rows of Tables 3-5 beside the "
                         "paper's and the shipped ones: the same episodes, sampled (compared with the paper) and greedy, "
                         "in the paper's world; a run trained in another world is labelled with the fields that differ "
                         "and gets no margin to the paper (repeatable)")
    rp.add_argument("--seed-index", type=int, default=None,
                    help="with --checkpoint: the seed of each of your runs to show (default: every seed)")
    rp.add_argument("--tables-only", action="store_true",
                    help="Tables 3-5 and Figures 17-19 only: no demonstrations, run stages, off-table cells, scale "
                         "study or backup ablation")
    rp.set_defaults(func=cmd_reproduce)


def _add_sweep(sub) -> None:
    sw = sub.add_parser(
        "sweep",
        help="train and evaluate a grid of runs (seeds x action spaces x enemy accelerations x presets)",
        description="Run a sweep.toml grid of training runs, then each run's evaluation grid: in-process (local) or as "
                    "Ray tasks on a cluster (ray; docs/cluster.md). Each run writes DIR/<run-name>/ (the name holds the "
                    "[env] overrides); a finished run of the file's config is skipped, a larger total_steps extends "
                    "it, another config is refused naming the fields; a run that dies is retried from its last "
                    "checkpoint; DIR/sweep.json sums up.",
    )
    sw.add_argument("--config", required=True, metavar="sweep.toml", help="the grid (see examples/sweep.toml)")
    sw.add_argument("--out", required=True, metavar="DIR", help="folder of the runs' folders and sweep.json")
    sw.add_argument("--backend", choices=["local", "ray"], default="local", help="local (default) or ray")
    sw.add_argument("--address", default=None, metavar="auto|HOST:PORT",
                    help="Ray cluster to join (default: start a local one); needs --backend ray")
    sw.set_defaults(func=cmd_sweep)


def _add_export(sub) -> None:
    xp = sub.add_parser(
        "export",
        help="write a checkpoint's actor as an ONNX model (obs [batch, 12 k] -> logits, action)",
        description="Write the trained actor of a checkpoint as an ONNX model: input obs float32 [batch, 12 k] "
                    "(the checkpoint's obs_stack k observations of eq. 40, newest first, raw metres and m/s), outputs "
                    "logits [batch, n_actions] and the greedy action int64 [batch].",
    )
    xp.add_argument("--checkpoint", required=True, metavar="PATH", help="a checkpoint file, or a run folder (its best.ckpt)")
    xp.add_argument("--out", required=True, metavar="OUT.onnx", help="the ONNX file to write (atomically)")
    xp.add_argument("--seed-index", type=int, default=0, help="which of a multi-seed run's policies (default 0)")
    xp.set_defaults(func=cmd_export)


def _warner(command: str):
    """A ``warn(message)`` that prints ``packhunt COMMAND: warning: ...`` on stderr."""
    return lambda message: print(f"packhunt {command}: warning: {message}", file=sys.stderr, flush=True)


def cmd_export(args) -> int:
    info = export_checkpoint(args.checkpoint, args.out, args.seed_index, _warner("export"))
    print(f"wrote {info['path']} ({info['bytes']} bytes): {info['action_space']} actor of {info['checkpoint']} "
          f"seed index {info['seed_index']}, obs [batch, {info['obs_size']}] (obs_stack {info['obs_stack']}), "
          f"{info['n_actions']} actions, hidden layers {info['hidden']}")
    return 0


def cmd_train(args) -> int:
    overrides = training_overrides(parse_assignments(args.param))
    overrides.update(action_space=args.action_space, seed=args.seed)
    if args.enemy_accel is not None:  # else the preset's (or --param enemy_max_accel=...)
        overrides["enemy_max_accel"] = args.enemy_accel
    if args.total_steps is not None:
        overrides["total_steps"] = args.total_steps
    config = make_config(args.preset, **overrides)
    result = train(config, args.out, resume=args.resume, progress="lines" if args.no_progress else True,
                   warn=_warner("train"))
    return _report_run(args, config, result)


def _resume_command(args) -> str:
    """The command line of this run with ``--resume`` (added if it was not given)."""
    argv = ["packhunt", *args.argv]
    return shlex.join(argv if "--resume" in argv else [*argv, "--resume"])


def _report_run(args, config, result) -> int:
    """What a training run says at its end; 130 after a Ctrl-C."""
    status = result["result"]
    if status.status == "interrupted":
        if status.phase == "warm start":
            print(f"interrupted during the warm start after {status.env_steps:,} env-steps: no checkpoint written (the "
                  f"warm start restarts on resume); resume with: {_resume_command(args)}", flush=True)
        else:
            print(f"interrupted after PPO chunk {status.chunk} of {config.num_chunks} ({status.env_steps:,} env-steps): "
                  f"saved {result['checkpoint']}; resume with: {_resume_command(args)}", flush=True)
        return EXIT_CODE
    if status.status == "already finished":
        print(f"already finished: {config.num_chunks} of {config.num_chunks} PPO chunks ({status.env_steps:,} env-steps); "
              f"its final checkpoint is {result['checkpoint']}; a larger --total-steps with --resume extends it")
        return 0
    last = [r for r in result["rows"] if int(r["chunk"]) == int(result["rows"][-1]["chunk"])] if result["rows"] else []
    for row in last:
        rate = float(row["success_rate"])
        success = f"success {rate:.1%} over the last {row['episodes']} training episodes" if rate == rate else \
            "no training episode ended in the last chunk"
        print(f"seed {row['seed']}: {int(float(row['env_steps'])):,} env-steps, {success}; checkpoint {result['checkpoint']}")
    if result.get("best"):
        scores = ", ".join(f"{s:.1%}" for s in result["best_eval_success"])
        print(f"best {config.evaluation.mode} policy per seed: {result['best']} (held-out success {scores}); "
              f"packhunt eval --checkpoint {args.out} reads it")
    return 0


def _eval_grids(args, learned, accels, groups, space, modes):
    """``[(scenario, env, params, {mode: policy})]`` of every swarm size, all built (and so checked) before
    anything compiles: the policies of the trained policy ``learned``, or of ``args.policy`` if it is None."""
    grids = []
    for g in groups:
        scenario = args.scenario or ("group" if g == 1 else "swarm")
        env, params = _eval_world(args, learned, scenario, g, space, accels[0])
        if learned is None:
            policies = {m: get_policy(args.policy, env) for m in modes}
        else:  # it plays in the env of its checkpoint's obs_stack (env itself for 1)
            env = learned.wrap(env)
            policies = {m: learned.policy(env, m) for m in modes}
        grids.append((scenario, env, params, policies))
    return grids


def _eval_world(args, learned, scenario: str, groups: int, space: str, enemy_max_accel: float):
    """The plain env and the params of one swarm size: the one place eval builds its world: the scenario's
    defaults, a checkpoint's own world (``learned``: the EnvParams overrides it was trained with; a swarm keeps its
    own field_length, with a warning) and ``--param`` over them."""
    world = {} if learned is None else learned.world_for(scenario, _warner("eval"))
    overrides = {**world, "enemy_max_accel": enemy_max_accel, **parse_assignments(args.param)}
    return make(scenario, groups=groups, action_space=space, **overrides)


def _world_note(args, learned) -> str | None:
    """What eval says of a checkpoint's world: the overrides it plays with, and those a ``--param`` replaces."""
    if learned is None or not learned.world:
        return None
    given = parse_assignments(args.param)
    stored = ", ".join(f"{name} = {value:g}" for name, value in learned.world.items())
    replaced = [f"{name} = {given[name]} (trained with {value:g})" for name, value in learned.world.items() if name in given]
    note = f"eval: the checkpoint's world: {stored}"
    return note + (f"; --param overrides it: {', '.join(replaced)}" if replaced else "")


def _check_html_flags(args, accels, groups) -> None:
    """``--html`` plays one episode of one cell: :class:`ConfigError` naming the flags otherwise (before anything runs)."""
    if args.html is None:
        if args.html_episode is not None:
            raise ConfigError("--html-episode needs --html OUT.html")
        return
    n_modes = 2 if args.checkpoint and args.mode == "both" else 1
    why = [f"{flag} gives {n}" for flag, n in (("--enemy-accel", len(accels)), ("--groups", len(groups)),
                                                 ("--mode both", n_modes)) if n > 1]
    if why:
        raise ConfigError(f"--html plays an episode of one cell, and this grid has {len(accels) * len(groups) * n_modes} "
                          f"({', '.join(why)}); allowed: one value of --enemy-accel and --groups, one --mode")
    episode = 0 if args.html_episode is None else args.html_episode
    if not 0 <= episode < args.episodes:
        raise ConfigError(f"--html-episode {episode} is out of range; allowed: 0 to {args.episodes - 1} (--episodes "
                          f"{args.episodes})")


def _write_eval_html(args, grid, mode: str, label: str) -> None:
    """The page of episode ``--html-episode`` of the one cell ``grid`` (its start and keys are the evaluation's)."""
    scenario, env, params, policies = grid
    episode = args.html_episode or 0
    traj, state = replay_episode(env, params, policies[mode], jax.random.PRNGKey(args.seed), episode)
    title = (f"packhunt eval: {label} [{mode}], {scenario} of {env.n_uavs} UAVs, a_max^enemy "
             f"{float(params.enemy_max_accel):g} m/s\u00b2, episode {episode} of seed {args.seed}: "
             f"{OUTCOME_NAMES[traj.outcome]} after {int(traj.step[-1]) * env.config.dt:.1f} s")
    size = write_episode_html(traj, env, params, args.html, base=np.asarray(env.core_state(state).base), title=title)
    print(f"wrote {args.html} ({size} bytes): episode {episode}, {OUTCOME_NAMES[traj.outcome]}", file=sys.stderr)


class _EvalProgress:
    """eval's progress, cell by cell: a rich bar on a terminal, else (``--no-progress``, a pipe, a log) one plain line
    per cell. It writes on stdout, or with ``--json`` on stderr (stdout then holds the JSON alone)."""

    def __init__(self, args, total: int):
        self.stream = sys.stderr if args.json else sys.stdout
        self.bars = not args.no_progress and self.stream.isatty()
        self.total, self.done, self.started, self.bar = total, 0, time.perf_counter(), None

    def say(self, line: str) -> None:
        if self.bar is not None:
            self.bar.console.print(escape(line), soft_wrap=True, highlight=False)
        else:
            print(line, file=self.stream, flush=True)

    def __enter__(self):
        self.started = time.perf_counter()
        if self.bars:
            self.bar = Progress(TextColumn("[bold]eval"), BarColumn(), MofNCompleteColumn(), TextColumn("cells"),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                console=Console(file=self.stream))
            self.task = self.bar.add_task("eval", total=self.total)
            self.bar.start()
        return self

    def cell(self, cell: dict) -> None:
        """Cell ``cell`` (labelled with its mode) has ended."""
        self.done += 1
        elapsed = time.perf_counter() - self.started
        eta = timedelta(seconds=round(elapsed / self.done * (self.total - self.done)))
        self.say(f"cell {self.done}/{self.total}: {results.cell_line(cell)}; {elapsed:.1f} s in all, ETA {eta}")
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done)

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _eval_axes(args) -> tuple[list, list]:
    """The grid's enemy a_max values and swarm sizes: :class:`ConfigError` naming the flag and its range if bad."""
    if args.episodes < 1:
        raise ConfigError(f"--episodes {args.episodes} is out of range; allowed: >= 1")
    accels = parse_values(args.enemy_accel, "--enemy-accel")
    default_groups = "3" if args.scenario == "swarm" else "1"
    groups = parse_values(args.groups or default_groups, "--groups", int, low=1)
    if args.scenario == "group" and any(g != 1 for g in groups):
        raise ConfigError(f"--groups {args.groups} is out of range for the group scenario; allowed: 1")
    return accels, groups


def _eval_header(args, learned, source, space: str, n_cells: int) -> str:
    """What is evaluated, said before it starts: the checkpoint file read (its full path) or the scripted policy."""
    if learned is None:
        who = f"scripted policy {args.policy} ({space} actions)"
    else:
        folder = Path(args.checkpoint)
        which = "best.ckpt" if Path(source).name == checkpoint.BEST else "latest valid checkpoint"
        how = f" (the {which} of run folder {folder})" if folder.is_dir() else ""
        who = f"checkpoint {source}{how}, seed index {learned.seed_index}, {space} actions"
    return f"eval: {who}; {n_cells} cell{'s' if n_cells != 1 else ''} x {args.episodes} episodes, seed {args.seed}"


def _run_eval_cells(args, grids, modes, accels, progress, labels: dict) -> list[dict]:
    """Every cell of the grid in order (swarm size, then mode, then enemy a_max), each reported as it ends."""
    cells = []
    for scenario, env, params, policies in grids:
        for mode in modes:
            tag = {"policy": labels["policy"], "mode": mode, "scenario": scenario, **labels}

            def ended(cell, tag=tag):
                progress.cell(dict(cell, **tag))

            cells += results.labelled(
                evaluate_grid(env, params, policies[mode], args.seed, args.episodes, accels, on_cell=ended), **tag)
    return cells


def _print_eval(args, cells, modes, title: str) -> None:
    """The table, or with ``--json`` one object: a one-cell grid's summary (all modes under "modes"), else the cells."""
    if not args.json:
        results.print_cells(cells, title)
    elif len(cells) == len(modes):
        summary = dict(cells[0])
        if len(modes) > 1:
            summary["modes"] = {c["mode"]: c for c in cells}
        print(json.dumps(summary))
    else:
        print(json.dumps({"cells": cells}))


def cmd_eval(args) -> int:
    accels, groups = _eval_axes(args)
    _check_html_flags(args, accels, groups)
    learned = trained.load(args.checkpoint, args.seed_index, _warner("eval")) if args.checkpoint else None
    if learned is not None:
        space, label, source = learned.config.action_space, str(args.checkpoint), str(Path(learned.source).resolve())
        modes = list(MODES) if args.mode == "both" else [args.mode]
    else:
        space, label, source, modes = args.action_space, args.policy, None, ["scripted"]
    grids = _eval_grids(args, learned, accels, groups, space, modes)
    progress = _EvalProgress(args, len(grids) * len(modes) * len(accels))
    progress.say(_eval_header(args, learned, source, space, progress.total))
    note = _world_note(args, learned)
    if note:
        progress.say(note)
    labels = dict(policy=label, action_space=space, **({"checkpoint": source} if source else {}))
    with progress:
        cells = _run_eval_cells(args, grids, modes, accels, progress, labels)
    if args.html:
        _write_eval_html(args, grids[0], modes[0], label)
    if args.out:
        results.write_cells(args.out, cells, f"packhunt eval {' '.join(sys.argv[2:])}".strip())
    _print_eval(args, cells, modes, f"{source or label}: {args.episodes} episodes a cell, seed {args.seed}")
    return 0


def cmd_sweep(args) -> int:
    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address is for --backend ray")
    config = load_config(args.config)
    summary = run_sweep(config, args.out, backend=args.backend, address=args.address,
                        echo=lambda m: print(m, flush=True), warn=_warner("sweep"))
    print_table(summary)
    print(f"wrote {args.out}/sweep.json ({summary['wall_s']:.0f} s)")
    if summary["failed"]:
        print(f"packhunt sweep: error: {len(summary['failed'])} of {len(summary['info'])} runs failed: "
              + "; ".join(f"{n} ({m})" for n, m in summary["failed"].items()), file=sys.stderr)
        return 1
    return 0


# What ``reproduce --train`` / ``--train-flagship`` retrain: (flag, preset, ReportConfig field of each action space).
RETRAIN = (("train", "scratch", {"bio": "bio_scratch", "original": "original_scratch"}),
           ("train_flagship", "flagship", {"bio": "bio", "original": "original"}))


def cmd_reproduce(args) -> int:
    for name in ("episodes", "scale_episodes", "train_steps"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ConfigError(f"--{name.replace('_', '-')} {value} is out of range; allowed: >= 1")
    if args.seed_index is not None and not args.checkpoints:
        raise ConfigError("--seed-index picks a seed of each --checkpoint; give --checkpoint PATH too")
    yours = dict(runs=tuple(args.checkpoints or ()), run_seed_index=args.seed_index, tables_only=args.tables_only)
    ReportConfig(**yours).validate()  # your runs are checked before anything trains
    folders = {}
    for flag, preset, fields in RETRAIN:
        if not getattr(args, flag):
            continue
        for space, field in fields.items():
            folder = Path(args.out) / "train" / f"{space}-{preset}"
            steps = {} if args.train_steps is None else dict(total_steps=args.train_steps)
            config = make_config(preset, action_space=space, num_seeds=1, seed=0, **steps)
            print(f"training {space} (the {preset} preset, seed 0, {config.run.total_steps} env-steps) into {folder}",
                  flush=True)
            train(config, folder, resume=True, progress=False)  # a second --train continues (or reuses) the run
            folders[field] = str(folder)
    cfg = ReportConfig(out=args.out, episodes=args.episodes, scale_episodes=args.scale_episodes, seed=args.seed,
                       **folders, **yours)
    command = (f"packhunt reproduce --out {args.out} --episodes {args.episodes} --scale-episodes {args.scale_episodes} "
               f"--seed {args.seed}" + "".join(f" --{flag.replace('_', '-')}" for flag, _, _ in RETRAIN if getattr(args, flag))
               + (f" --train-steps {args.train_steps}" if args.train_steps is not None else "")
               + "".join(f" --checkpoint {path}" for path in cfg.runs)
               + (f" --seed-index {args.seed_index}" if args.seed_index is not None else "")
               + (" --tables-only" if args.tables_only else ""))
    build_report(cfg, echo=lambda m: print(m, flush=True), command=command)
    return 0


def cmd_simulate(args) -> int:
    overrides = {"enemy_max_accel": args.enemy_accel, **parse_assignments(args.param)}
    if args.groups is not None and args.scenario == "group" and args.groups != 1:
        raise ConfigError(f"--groups {args.groups} is out of range for the group scenario; allowed: 1")
    env, params = make(args.scenario, groups=args.groups, action_space=args.action_space, **overrides)
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps {args.steps} is out of range; allowed: >= 1")
    scripted = get_policy(args.policy, env)
    key_layout, key_run = jax.random.split(jax.random.PRNGKey(args.seed))
    if args.init:
        _, state = env.reset_to(load_layout(args.init, env.n_uavs, params), params)
    else:
        _, state = env.reset(key_layout, params)
    n_steps = env.max_steps if args.steps is None else min(args.steps, env.max_steps)
    traj = simulate(env, params, scripted, key_run, state, n_steps)
    _write_episode_files(args, traj, state, env, params)
    summary = _episode_summary(args, traj, env, params)
    if args.json:
        print(json.dumps(summary))
    else:
        results.console().print(
            f"[bold]{summary['outcome']}[/bold] after {traj.steps} steps ({summary['time_s']:.1f} s): "
            f"{args.scenario} of {env.n_uavs} UAVs, policy {args.policy}, enemy a_max {summary['enemy_max_accel']:g} m/s², seed {args.seed}"
        )
    return 0


def _write_episode_files(args, traj, state, env, params) -> None:
    """What ``simulate`` was asked to write: the arrays, the trajectory plot, the curves, the GIF, the page."""
    dt, base = env.config.dt, np.asarray(env.core_state(state).base)
    if args.trajectory:
        _save_trajectory(args.trajectory, traj, base, dt)
    run = dict(policy=args.policy, seed=args.seed)  # the titles name them and the enemy's a_max
    if args.plot:
        plot_trajectory(traj, params, env.n_groups, args.plot, dt=dt, base=base, **run)
    if args.curves:
        plot_state_curves(traj, env.n_groups, args.curves, dt=dt, attack_range=float(params.attack_range),
                          enemy_max_accel=float(params.enemy_max_accel), **run)
    if args.animate:
        animate_trajectory(traj, params, env.n_groups, args.animate, dt=dt, base=base, **run)
    if args.html:
        write_episode_html(traj, env, params, args.html, base=base,
                           title=f"packhunt simulate: {args.scenario} of {env.n_uavs} UAVs, policy {args.policy}, "
                                 f"a_max^enemy {float(params.enemy_max_accel):g} m/s\u00b2, seed {args.seed}")


def _episode_summary(args, traj, env, params) -> dict:
    return {
        "outcome": OUTCOME_NAMES[traj.outcome],
        "steps": traj.steps,
        "time_s": round(traj.steps * env.config.dt, 6),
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


def _save_trajectory(path, traj, base, dt):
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
        base=base,
        dt=np.float64(dt),
        outcome=np.int32(traj.outcome),
    )
    atomic_write_bytes(path, buf.getvalue())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:  # outside a run's own handling (start-up, compilation, another command)
        print(f"packhunt {args.command}: interrupted", file=sys.stderr)
        return EXIT_CODE
    except ConfigError as err:
        print(f"packhunt {args.command}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"packhunt {args.command}: error: {err.strerror or err}: {err.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
