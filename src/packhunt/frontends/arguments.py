"""The ``packhunt`` command line's parser: every command's flags, their help and defaults, built when the command is
named (:class:`LazyParser`), so that ``packhunt --help``, a mistyped command or flag and every command's refusals of
its flags load no jax (the parsers read the world's fields from :mod:`packhunt.param_fields` and the presets' names
from :mod:`packhunt.train.presets`, plain Python); ``packhunt train --help`` does (its epilog is the training
parameters'). :mod:`packhunt.frontends.cli` runs what it parses."""

from __future__ import annotations

import argparse
import math
import sys

from packhunt.choices import ACTION_SPACES, MODES, SCENARIOS, SWARM_GROUPS
from packhunt.fields import Rule

AT_LEAST_ONE = Rule(int, ge=1, terse=True)
"""the range of a count flag: ``--episodes``, ``--steps``, ``--scale-episodes``, ``--train-steps``."""


class LazyParser(argparse.ArgumentParser):
    """argparse's parser, built when first used: a command's ``arguments(parser)`` are added when it parses or shows
    its usage, its ``epilog()`` is written when it shows its help, so that a command not named loads nothing. An
    error exits with code 2 (argparse's own) under the usage line."""

    def __init__(self, *args, arguments=None, epilog=None, **kwargs):
        self._late_epilog = epilog if callable(epilog) else None
        super().__init__(*args, epilog=None if callable(epilog) else epilog, **kwargs)
        self._pending_arguments = arguments

    def _built(self) -> None:
        arguments, self._pending_arguments = self._pending_arguments, None
        if arguments is not None:
            arguments(self)

    def parse_known_args(self, args=None, namespace=None):
        self._built()
        return super().parse_known_args(args, namespace)

    def format_usage(self) -> str:
        self._built()
        return super().format_usage()

    def format_help(self) -> str:
        self._built()
        if self._late_epilog is not None:
            self.epilog, self._late_epilog = self._late_epilog(), None
        return super().format_help()

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _param_help() -> str:
    """``--param``'s fields with the defaults of the code (``default_params``, ``EnvConfig``): the group's, and how a
    swarm's differs where it does."""
    from packhunt.fields import field_docs
    from packhunt.param_fields import STATIC_FIELDS, EnvConfig, EnvParamFields, param_names

    docs = {**field_docs(EnvParamFields), **field_docs(EnvConfig)}
    lines = [f"  {name} (default {_scenario_default(name, SWARM_GROUPS)}): {docs.get(name, '')}"
             for name in param_names()]
    config = EnvConfig()
    lines += [f"  {name} (default {getattr(config, name):g}): {docs.get(name, '')}" for name in STATIC_FIELDS]
    return ("parameters for --param NAME=VALUE (defaults of the group of 4, and of the swarm where they differ):\n"
            + "\n".join(lines))


def _scenario_default(name: str, swarm_groups: int) -> str:
    """The default of EnvParams field ``name`` in each scenario, as ``params.default_params`` makes it: e.g. ``100 for
    the group; the swarm's depends on its groups: 58.33 a group, 175 for 3``."""
    from packhunt.param_fields import EnvParamFields, scenario_defaults

    def default_in(scenario: str, groups: int) -> float:
        return getattr(EnvParamFields(**scenario_defaults(scenario, groups)), name)

    group, one, default = default_in("group", 1), default_in("swarm", 1), default_in("swarm", swarm_groups)
    if group == one == default:
        return f"{group:g}"
    if one == default:
        return f"{group:g} for the group, {one:g} for the swarm"
    per = f"{one:.4g} a group" if math.isclose(default, swarm_groups * one) else f"{one:.4g} for 1 group"
    return f"{group:g} for the group; the swarm's depends on its groups: {per}, {default:g} for {swarm_groups}"


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; a command's own arguments are added when it is named (:class:`LazyParser`)."""
    parser = LazyParser(prog="packhunt", description="UAV-swarm attack-defense confrontation (Wang et al. 2023) in JAX.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=LazyParser)
    raw = argparse.RawDescriptionHelpFormatter
    sub.add_parser(
        "simulate", arguments=_simulate_arguments, epilog=_param_help, formatter_class=raw,
        help="run one episode with a scripted policy",
        description="Run one episode with a scripted policy; print its outcome, optionally save, plot and animate it.")
    sub.add_parser(
        "train", arguments=_train_arguments, epilog=_train_epilog, formatter_class=raw,
        help="train a MAPPO policy on one group of 4 (or, --param groups=G, on a whole swarm)",
        description="Train MAPPO (shared actor on local observations, centralised critic) on one group of 4, or with "
                    "--param groups=G directly on a swarm of 4G UAVs without grouping (the ablation of §3.2).")
    sub.add_parser(
        "eval", arguments=_eval_arguments, epilog=_param_help, formatter_class=raw,
        help="evaluate a checkpoint or a scripted policy over many episodes",
        description="Evaluate a learned or scripted policy over fresh episodes. A cell is one (groups, enemy a_max, "
                    "mode) of the grid: its episodes run as one vmapped program, the cells one after another, each "
                    "reported as it ends.")
    sub.add_parser(
        "reproduce", arguments=_reproduce_arguments,
        help="write results/REPORT.md: Tables 3-5 and Figures 17-23, ours beside the paper's",
        description="Evaluate the shipped checkpoints (or retrain them with --train) and write the reproduction report; "
                    "--checkpoint adds your own runs to Tables 3-5.")
    sub.add_parser(
        "robustness", arguments=_robustness_arguments,
        help="write results/ROBUSTNESS.md: the shipped policies against sensing delay, noise and lost messages",
        description="Evaluate the flagship, seed 0 of each space from scratch and the scripted formation in the group "
                    "and the swarm of 12 at a_max 0.45 and 0.75, one sensing factor at a time and combined, and write "
                    "ROBUSTNESS.md, robustness.json and a figure per factor (no training).")
    sub.add_parser(
        "sweep", arguments=_sweep_arguments,
        help="train and evaluate a grid of runs (seeds x action spaces x enemy accelerations x presets)",
        description="Run a sweep.toml grid of training runs, then each run's evaluation grid: in-process (local) or as "
                    "Ray tasks on a cluster (ray; docs/cluster.md). Each run writes DIR/<run-name>/ (the name holds the "
                    "[env] overrides); a finished run of the file's config is skipped, a larger total_steps extends "
                    "it, another config is refused naming the fields; a run that dies is retried from its last "
                    "checkpoint; DIR/sweep.json sums up.")
    sub.add_parser(
        "export", arguments=_export_arguments,
        help="write a checkpoint's actor as an ONNX model (obs [batch, 12 k] -> logits, action)",
        description="Write the trained actor of a checkpoint as an ONNX model: input obs float32 [batch, 12 k] "
                    "(the checkpoint's obs_stack k observations of eq. 40, newest first, raw metres and m/s), outputs "
                    "logits [batch, n_actions] and the greedy action int64 [batch].")
    return parser


def _simulate_arguments(sim) -> None:
    from packhunt.param_fields import EnvParamFields  # the world's a_max, in plain Python

    enemy_accel = EnvParamFields().enemy_max_accel
    sim.add_argument("--scenario", choices=SCENARIOS, default="group",
                     help="one group of 4, or a swarm of groups in zones (its field_length follows --groups)")
    sim.add_argument("--groups", type=int, default=None, help=f"number of groups of 4 (swarm; default {SWARM_GROUPS})")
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


def _train_epilog() -> str:
    from packhunt.train.config import help_text

    return ("training parameters for --param GROUP.NAME=VALUE (or the flat name given; none = off):\n" + help_text()
            + "\n\nthe world: --param env.NAME=VALUE (or NAME=VALUE) for any EnvParams field of `packhunt simulate "
            "--help` but enemy_max_accel (the training field above), stored in the checkpoint as its world")


def _train_arguments(tr) -> None:
    from packhunt.train.presets import PRESETS  # the presets' names, plain data

    tr.add_argument("--preset", choices=list(PRESETS), default=None,
                    help="fast (2-core CPU; the default of a new run), flagship (the stacked policy of Tables 4-5), "
                         "scratch (no teacher: a curriculum on the enemy) or paper (Table 2)")
    tr.add_argument("--action-space", choices=ACTION_SPACES, default=None,
                    help="bio-inspired (9) or original (5) (default of a new run: bio)")
    tr.add_argument("--enemy-accel", type=float, default=None,
                    help="enemy's maximum acceleration [m/s^2] (default: the preset's, 0.45; the curriculum's end with one)")
    tr.add_argument("--seed", type=int, default=None, help="PRNG seed (default of a new run: 0)")
    tr.add_argument("--out", required=True, metavar="runs/NAME", help="run folder: metrics.csv, tb/, checkpoints")
    tr.add_argument("--resume", action="store_true",
                    help="continue the run in --out from its latest valid checkpoint, with the options it was started "
                         "with (an option left out is the run's own; one given must be the same); a larger "
                         "--total-steps extends it (see run.total_steps below)")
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


def _eval_arguments(ev) -> None:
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
    ev.add_argument("--mode", choices=[*MODES, "both"], default="both", help="action selection of a checkpoint: greedy (argmax), sampled, or both (the default: a cell each)")
    ev.add_argument("--seed-index", type=int, default=0, help="which of a multi-seed run's policies (default 0)")
    ev.add_argument("--param", action="append", metavar="NAME=VALUE", help="override an environment parameter")
    ev.add_argument("--json", action="store_true", help="print one JSON object (the progress goes to stderr)")
    ev.add_argument("--no-progress", action="store_true",
                    help="one plain line per cell instead of the progress bar (also when the output is not a terminal)")
    ev.add_argument("--html", metavar="OUT.html",
                    help="a self-contained page that plays episode --html-episode of the grid's one cell, offline")
    ev.add_argument("--html-episode", type=int, default=None, metavar="N",
                    help="which episode --html plays: 0 to --episodes - 1 (default 0)")


def _reproduce_arguments(rp) -> None:
    rp.add_argument("--out", default=None,
                    help="folder of REPORT.md and its images (default results; with --quick, results-quick)")
    rp.add_argument("--episodes", type=int, default=None,
                    help="episodes per cell of Tables 3-5 (default 1000; with --quick, 100)")
    rp.add_argument("--quick", action="store_true",
                    help="a preview: the whole report (GIFs, the scale study and ROBUSTNESS.md included) with 100 episodes a cell, into "
                         "results-quick/ unless --out says otherwise; its header says it is a preview")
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


def _robustness_arguments(rb) -> None:
    rb.add_argument("--out", default=None,
                    help="folder of ROBUSTNESS.md, robustness.json and its figures (default results; with --quick, "
                         "results-quick)")
    rb.add_argument("--episodes", type=int, default=None, help="episodes per cell (default 1000; with --quick, 100)")
    rb.add_argument("--quick", action="store_true", help="a preview with 100 episodes a cell, into results-quick/")
    rb.add_argument("--seed", type=int, default=0, help="PRNG seed of the episodes (default 0)")


def _sweep_arguments(sw) -> None:
    sw.add_argument("--config", required=True, metavar="sweep.toml", help="the grid (see examples/sweep.toml)")
    sw.add_argument("--out", required=True, metavar="DIR", help="folder of the runs' folders and sweep.json")
    sw.add_argument("--backend", choices=["local", "ray"], default="local", help="local (default) or ray")
    sw.add_argument("--address", default=None, metavar="auto|HOST:PORT",
                    help="Ray cluster to join (default: start a local one); needs --backend ray")


def _export_arguments(xp) -> None:
    xp.add_argument("--checkpoint", required=True, metavar="PATH", help="a checkpoint file, or a run folder (its best.ckpt)")
    xp.add_argument("--out", required=True, metavar="OUT.onnx", help="the ONNX file to write (atomically)")
    xp.add_argument("--seed-index", type=int, default=0, help="which of a multi-seed run's policies (default 0)")


def refuse_unknown(parser, args, unknown: list[str]) -> None:
    """Exit 2 under the command's own usage, naming the arguments it does not know and the closest flag of each."""
    import difflib

    command = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[args.command]
    flags = [s for action in command._actions for s in action.option_strings]
    hints = []
    for word in (w.split("=", 1)[0] for w in unknown if w.startswith("-")):
        close = difflib.get_close_matches(word, flags, n=1)
        if close:
            hints.append(f"{word}: did you mean {close[0]}?")
    command.error(f"unrecognized arguments: {' '.join(unknown)}" + ("; " + "; ".join(hints) if hints else ""))
