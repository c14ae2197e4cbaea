"""The ``packhunt`` command line: a ``cmd_*`` function a command that checks its flags and calls the application
layer (:mod:`packhunt.app`) or a front-end, over the parser of :mod:`packhunt.frontends.arguments`. Bad input exits
with code 2 and a one-line message, no traceback.

Each ``cmd_*`` imports what it runs itself, after its flags' checks, so ``packhunt --help``, a mistyped command or
flag, and every command's refusals of its flags (a resume of a folder without a checkpoint, an output path that
cannot be written) load no jax.
"""

from __future__ import annotations

import shlex
import sys

from packhunt.assignments import parse_assignments
from packhunt.choices import ConfigError, default_groups
from packhunt.fields import Rule, check_flag, check_output
from packhunt.frontends.arguments import AT_LEAST_ONE, build_parser, refuse_unknown  # noqa: F401 (build_parser: re-exported)
from packhunt.train.interrupt import EXIT_CODE

def _echo(line: str) -> None:
    """A line of a long command's progress, printed at once."""
    print(line, flush=True)


def _warner(command: str):
    """A ``warn(message)`` that prints ``packhunt COMMAND: warning: ...`` on stderr."""
    return lambda message: print(f"packhunt {command}: warning: {message}", file=sys.stderr, flush=True)


def cmd_export(args) -> int:
    """``packhunt export``: a checkpoint's actor as an ONNX model (:func:`~packhunt.frontends.export.export_checkpoint`)."""
    check_output("--out", args.out)
    from packhunt.frontends.export import export_checkpoint

    info = export_checkpoint(args.checkpoint, args.out, args.seed_index, _warner("export"))
    print(f"wrote {info['path']} ({info['bytes']} bytes): {info['action_space']} actor of {info['checkpoint']} "
          f"seed index {info['seed_index']}, obs [batch, {info['obs_size']}] (obs_stack {info['obs_stack']}), "
          f"{info['n_actions']} actions, hidden layers {info['hidden']}")
    return 0


def cmd_train(args) -> int:
    """``packhunt train``: a run of the preset, the flags and ``--param`` on top (:func:`~packhunt.train.runner.train`)."""
    check_output("--out", args.out, folder=True)
    from packhunt.train.run_folder import list_checkpoints, nothing_to_resume  # no jax: a refusal answers at once

    if args.resume and not list_checkpoints(args.out):
        raise ConfigError(nothing_to_resume(args.out))
    from packhunt.app import training
    from packhunt.train.config import training_overrides
    from packhunt.train.runner import train

    overrides = training_overrides(parse_assignments(args.param))
    given = dict(action_space=args.action_space, seed=args.seed, enemy_max_accel=args.enemy_accel,
                 total_steps=args.total_steps)  # enemy_max_accel left out: the preset's (the curriculum's end)
    overrides.update({name: value for name, value in given.items() if value is not None})
    config = training.run_config(args.out, args.preset, overrides, args.resume, _warner("train"))
    result = train(config, args.out, resume=args.resume, progress="lines" if args.no_progress else True,
                   warn=_warner("train"))
    for line in training.end_lines(result, config, args.out, _resume_command(args)):
        _echo(line)
    return EXIT_CODE if result["result"].status == "interrupted" else 0


def _resume_command(args) -> str:
    """How to go on with this run: ``--resume`` reads every option it was started with from its checkpoint."""
    return shlex.join(["packhunt", "train", "--out", args.out, "--resume"])


def _check_group_scenario(scenario: str | None, groups, given) -> None:
    """A check across flags: ``--scenario group`` plays one group, so ``--groups`` (as ``given``) may only be 1."""
    if scenario == "group" and any(g != 1 for g in groups):
        raise ConfigError(f"--groups {given} is out of range for the group scenario; allowed: 1")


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
    episodes = Rule(int, ge=0, le=args.episodes - 1, allowed=f"0 to {args.episodes - 1} (--episodes {args.episodes})")
    check_flag(episodes, "--html-episode", 0 if args.html_episode is None else args.html_episode)


def _eval_axes(args) -> tuple[list, list]:
    """The grid's enemy a_max values and swarm sizes: :class:`ConfigError` naming the flag and its range if bad."""
    check_flag(AT_LEAST_ONE, "--episodes", args.episodes)
    from packhunt.app.results import parse_values

    accels = parse_values(args.enemy_accel, "--enemy-accel")
    groups = parse_values(args.groups or str(default_groups(args.scenario)), "--groups", int, low=1)
    _check_group_scenario(args.scenario, groups, args.groups)
    return accels, groups


def cmd_eval(args) -> int:
    """``packhunt eval``: the grid of a checkpoint or a scripted policy (:func:`~packhunt.app.evaluation.plan`)."""
    accels, groups = _eval_axes(args)
    _check_html_flags(args, accels, groups)
    check_output("--out", args.out, folder=True)
    check_output("--html", args.html)
    from packhunt.app import evaluation, results

    grid = evaluation.plan(args.checkpoint, args.policy, action_space=args.action_space, scenario=args.scenario,
                           groups=groups, accels=accels, mode=args.mode, seed=args.seed, episodes=args.episodes,
                           seed_index=args.seed_index, overrides=parse_assignments(args.param), warn=_warner("eval"))
    stream = sys.stderr if args.json else sys.stdout  # with --json, stdout holds the JSON alone
    progress = evaluation.EvalProgress(grid.n_cells, stream, bars=not args.no_progress and stream.isatty())
    for line in (grid.header(), grid.world_note()):
        if line:
            progress.say(line)
    with progress:
        cells = grid.run(on_cell=progress.cell)
    if args.html:
        episode = args.html_episode or 0
        size, outcome = grid.write_page(args.html, episode)
        print(f"wrote {args.html} ({size} bytes): episode {episode}, {outcome}", file=sys.stderr)
    if args.out:
        results.write_cells(args.out, cells, shlex.join(["packhunt", *args.argv]))
    if args.json:
        print(evaluation.json_text(cells, grid.modes))
    else:
        results.print_cells(cells, grid.title)
    return 0


def cmd_sweep(args) -> int:
    """``packhunt sweep``: a sweep.toml grid of runs (:func:`packhunt.frontends.sweep.run_sweep`)."""
    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address is for --backend ray")
    check_output("--out", args.out, folder=True)
    from packhunt.frontends.sweep import load_config, print_table, run_sweep

    config = load_config(args.config)
    summary = run_sweep(config, args.out, backend=args.backend, address=args.address,
                        echo=_echo, warn=_warner("sweep"))
    print_table(summary)
    print(f"wrote {args.out}/sweep.json ({summary['wall_s']:.0f} s)")
    if summary["failed"]:
        print(f"packhunt sweep: error: {len(summary['failed'])} of {len(summary['info'])} runs failed: "
              + "; ".join(f"{n} ({m})" for n, m in summary["failed"].items()), file=sys.stderr)
        return 1
    return 0


QUICK_EPISODES = 100
"""episodes a cell of ``reproduce --quick``'s preview."""

RETRAIN_FLAGS = {"train": "scratch", "train_flagship": "flagship"}
"""reproduce's flags that retrain, and the preset each retrains (:data:`packhunt.app.retrain.RETRAINED`)."""


def cmd_reproduce(args) -> int:
    """``packhunt reproduce``: retrain what the flags ask (:func:`~packhunt.app.retrain.retrain`), then the report."""
    if args.out is None:
        args.out = "results-quick" if args.quick else "results"
    if args.episodes is None:
        args.episodes = QUICK_EPISODES if args.quick else 1000
    for name in ("episodes", "scale_episodes", "train_steps"):
        check_flag(AT_LEAST_ONE, f"--{name.replace('_', '-')}", getattr(args, name))
    if args.seed_index is not None and not args.checkpoints:
        raise ConfigError("--seed-index picks a seed of each --checkpoint; give --checkpoint PATH too")
    check_output("--out", args.out, folder=True)
    from packhunt.app.retrain import retrain
    from packhunt.frontends.report import ReportConfig, build_report

    yours = dict(runs=tuple(args.checkpoints or ()), run_seed_index=args.seed_index, tables_only=args.tables_only)
    ReportConfig(**yours).validate()  # your runs are checked before anything trains
    presets = [preset for flag, preset in RETRAIN_FLAGS.items() if getattr(args, flag)]
    folders = retrain(args.out, presets, args.train_steps, echo=_echo)
    if args.quick and not args.tables_only:  # the preview has the robustness report too, before REPORT.md links it
        from packhunt.frontends.robustness import RobustnessConfig, build_robustness

        build_robustness(RobustnessConfig(out=args.out, episodes=args.episodes, seed=args.seed, preview=True),
                         echo=_echo, command=shlex.join(["packhunt", *args.argv]))
    cfg = ReportConfig(out=args.out, episodes=args.episodes, scale_episodes=args.scale_episodes, seed=args.seed,
                       preview=args.quick, **folders, **yours)
    build_report(cfg, echo=_echo, command=shlex.join(["packhunt", *args.argv]))
    return 0


def cmd_simulate(args) -> int:
    """``packhunt simulate``: one episode of a scripted policy (:func:`~packhunt.app.episode.run_scripted`)."""
    if args.groups is not None:
        _check_group_scenario(args.scenario, [args.groups], args.groups)
    check_flag(AT_LEAST_ONE, "--steps", args.steps)
    outputs = {"--trajectory": args.trajectory, "--plot": args.plot, "--curves": args.curves,
               "--animate": args.animate, "--html": args.html}
    for flag, path in outputs.items():
        check_output(flag, path)
    import json

    from packhunt.app import episode, results

    overrides = {"enemy_max_accel": args.enemy_accel, **parse_assignments(args.param)}
    played = episode.run_scripted(args.scenario, args.groups, args.action_space, args.policy, args.seed, args.steps,
                                  args.init, **overrides)
    written = episode.write_files(played, args.trajectory, args.plot, args.curves, args.animate, args.html)
    summary = dict(episode.summary(played), files=written)
    if args.json:
        print(json.dumps(summary))
    else:
        results.console().print(
            f"[bold]{summary['outcome']}[/bold] after {summary['steps']} steps ({summary['time_s']:.1f} s): "
            f"{args.scenario} of {played.env.n_uavs} UAVs, policy {args.policy}, enemy a_max "
            f"{summary['enemy_max_accel']:g} m/s², seed {args.seed}"
        )
        for path in written:
            print(f"wrote {path}")
    return 0


def cmd_robustness(args) -> int:
    """``packhunt robustness``: the shipped policies against sensing delay, noise and lost messages
    (:func:`~packhunt.frontends.robustness.build_robustness`)."""
    if args.out is None:
        args.out = "results-quick" if args.quick else "results"
    if args.episodes is None:
        args.episodes = QUICK_EPISODES if args.quick else 1000
    check_flag(AT_LEAST_ONE, "--episodes", args.episodes)
    check_output("--out", args.out, folder=True)
    from packhunt.frontends.robustness import RobustnessConfig, build_robustness

    cfg = RobustnessConfig(out=args.out, episodes=args.episodes, seed=args.seed, preview=args.quick)
    build_robustness(cfg, echo=_echo, command=shlex.join(["packhunt", *args.argv]))
    return 0


COMMANDS = {"simulate": cmd_simulate, "train": cmd_train, "eval": cmd_eval, "reproduce": cmd_reproduce,
            "sweep": cmd_sweep, "export": cmd_export, "robustness": cmd_robustness}
"""each command's ``cmd_*``."""


def main(argv: list[str] | None = None) -> int:
    """The ``packhunt`` command: parse ``argv`` (default ``sys.argv[1:]``), run its command; the exit code."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        refuse_unknown(parser, args, unknown)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return COMMANDS[args.command](args)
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
