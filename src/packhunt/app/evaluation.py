"""``packhunt eval``'s grid: its worlds and policies, its cells run one after another, and the text it says of them.

A cell is one (swarm size, mode, enemy a_max) of the grid. :func:`plan` builds every world and policy of the grid,
and so checks them, before anything compiles; :meth:`EvalPlan.run` runs the cells in order (swarm size, then mode,
then enemy a_max), calling ``on_cell(cell)`` as each one ends:

    grid = plan(policy="heuristic", groups=[1, 3], accels=[0.45, 0.6], episodes=100)
    print(grid.header())
    cells = grid.run(on_cell=lambda cell: print(results.cell_line(cell)))

A checkpoint's policy plays in its own world (:meth:`packhunt.app.trained.TrainedPolicy.play_env`: the EnvParams
overrides it was trained with, a swarm keeping its own field_length), a scripted one in the world of
:func:`packhunt.core.factory.make`; the ``overrides`` (``--param``) go on top of either (:func:`eval_world`).
"""

from __future__ import annotations

import dataclasses
import json
import time
from datetime import timedelta
from pathlib import Path
from typing import Any, NamedTuple

import jax
import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from packhunt.app import results, trained
from packhunt.core.factory import make
from packhunt.core.evaluate import episode_start, evaluate_grid, replay_episode
from packhunt.core.sensed_view import sensed_enemy
from packhunt.core.scripted import get_policy
from packhunt.params import MODES, scenario_of, value_text
from packhunt.sim.outcome import OUTCOME_NAMES
from packhunt.train import checkpoint
from packhunt.viz.html import write_episode_html


class Grid(NamedTuple):
    """One swarm size of the grid: its scenario, the env the policy plays in, its params, its policy of each mode."""

    scenario: str
    env: Any
    params: Any
    policies: dict


def eval_world(learned: trained.TrainedPolicy | None, scenario: str, groups: int, space: str,
               overrides: dict[str, Any], warn=None):
    """``(env, params)`` of one swarm size, the one place eval builds its world: for a checkpoint's policy
    ``learned``, the env it plays in, in its own world (a swarm keeps its own field_length, ``warn`` says so); for a
    scripted one (None), ``make``'s plain env of action space ``space``; ``overrides`` on top of either."""
    if learned is None:
        return make(scenario, groups=groups, action_space=space, **overrides)
    return learned.play_env(scenario, groups, "own", warn, **overrides)


@dataclasses.dataclass(frozen=True)
class EvalPlan:
    """A grid of ``packhunt eval``, every world and policy built: who plays, where, and how many episodes a cell."""

    label: str
    """the policy as given: the checkpoint's path (a file or a run folder), or the scripted policy's name."""
    space: str
    """the action space."""
    learned: trained.TrainedPolicy | None
    """the checkpoint's policy (None: a scripted one)."""
    modes: tuple[str, ...]
    accels: tuple[float, ...]
    grids: tuple[Grid, ...]
    seed: int
    episodes: int
    overrides: dict = dataclasses.field(default_factory=dict)
    """the ``--param`` overrides, as given."""

    @property
    def source(self) -> str | None:
        """the checkpoint file read, its full path (None for a scripted policy)."""
        return None if self.learned is None else str(Path(self.learned.source).resolve())

    @property
    def n_cells(self) -> int:
        return len(self.grids) * len(self.modes) * len(self.accels)

    @property
    def title(self) -> str:
        """The table's title: the checkpoint file read (or the policy), the episodes a cell and the seed."""
        return f"{self.source or self.label}: {self.episodes} episodes a cell, seed {self.seed}"

    def header(self) -> str:
        """What is evaluated, said before it starts: the checkpoint file read (its full path) or the scripted policy."""
        if self.learned is None:
            who = f"scripted policy {self.label} ({self.space} actions)"
        else:
            folder = Path(self.label)
            which = "best.ckpt" if Path(self.source).name == checkpoint.BEST else "latest valid checkpoint"
            how = f" (the {which} of run folder {folder})" if folder.is_dir() else ""
            who = f"checkpoint {self.source}{how}, seed index {self.learned.seed_index}, {self.space} actions"
        n = self.n_cells
        return f"eval: {who}; {n} cell{'s' if n != 1 else ''} x {self.episodes} episodes, seed {self.seed}"

    def world_note(self) -> str | None:
        """What eval says of a checkpoint's world: the overrides it plays with, and those a ``--param`` replaces."""
        if self.learned is None or not self.learned.world:
            return None
        world, given = self.learned.world, self.overrides
        stored = ", ".join(f"{name} = {value_text(value)}" for name, value in world.items())
        replaced = [f"{name} = {given[name]} (trained with {value_text(value)})" for name, value in world.items()
                    if name in given]
        note = f"eval: the checkpoint's world: {stored}"
        return note + (f"; --param overrides it: {', '.join(replaced)}" if replaced else "")

    def labels(self) -> dict:
        """What labels each cell besides its mode and scenario: the policy, the action space, the checkpoint file."""
        return dict(policy=self.label, action_space=self.space, **({"checkpoint": self.source} if self.source else {}))

    def run(self, on_cell=None) -> list[dict]:
        """Every cell of the grid in order (swarm size, then mode, then enemy a_max), labelled; ``on_cell(cell)`` as
        each one ends."""
        cells, labels = [], self.labels()
        for grid in self.grids:
            for mode in self.modes:
                tag = {"policy": labels["policy"], "mode": mode, "scenario": grid.scenario, **labels}

                def ended(cell, tag=tag):
                    if on_cell is not None:
                        on_cell(dict(cell, **tag))

                cells += results.labelled(evaluate_grid(grid.env, grid.params, grid.policies[mode], self.seed,
                                                        self.episodes, self.accels, on_cell=ended), **tag)
        return cells

    def write_page(self, path, episode: int = 0) -> tuple[int, str]:
        """The page that plays ``episode`` of the grid's first cell offline (its start and keys are the
        evaluation's): ``(bytes written, its outcome)``."""
        grid, mode = self.grids[0], self.modes[0]
        env, params = grid.env, grid.params
        key, policy = jax.random.PRNGKey(self.seed), grid.policies[mode]
        traj, state = replay_episode(env, params, policy, key, episode)
        start, policy_key = episode_start(env, params, key, episode)
        ghost = sensed_enemy(env, params, policy, policy_key, start, by_step=True)  # None unless it senses
        outcome = OUTCOME_NAMES[traj.outcome]
        title = (f"packhunt eval: {self.label} [{mode}], {grid.scenario} of {env.n_uavs} UAVs, a_max^enemy "
                 f"{float(params.enemy_max_accel):g} m/s\u00b2, episode {episode} of seed {self.seed}: "
                 f"{outcome} after {int(traj.step[-1]) * env.config.dt:.1f} s")
        base = np.asarray(env.core_state(state).base)
        return write_episode_html(traj, env, params, path, base=base, title=title, ghost=ghost), outcome


def plan(checkpoint_path=None, policy: str | None = None, *, action_space: str = "bio", scenario: str | None = None,
         groups=(1,), accels=(0.45,), mode: str = "both", seed: int = 0, episodes: int = 1000, seed_index: int = 0,
         overrides: dict | None = None, warn=None) -> EvalPlan:
    """The grid of a checkpoint's policy (a file or run folder, seed ``seed_index``; ``mode`` greedy, sampled or
    both) or of the scripted ``policy`` (in ``action_space``), over the swarm sizes ``groups`` (``scenario``: default
    group for 1, swarm for more) and the enemy a_max ``accels``, every world and policy built before anything
    compiles (:class:`ConfigError` if one is bad); ``warn(message)`` says what a checkpoint's world changes."""
    overrides = dict(overrides or {})
    learned = trained.load(checkpoint_path, seed_index, warn) if checkpoint_path else None
    if learned is not None:
        label, space = str(checkpoint_path), learned.config.action_space
        modes = tuple(MODES) if mode == "both" else (mode,)
    else:
        label, space, modes = policy, action_space, ("scripted",)
    grids = []
    for g in groups:
        where = scenario or scenario_of(g)
        env, params = eval_world(learned, where, g, space, {"enemy_max_accel": accels[0], **overrides}, warn)
        if learned is None:
            policies = {m: get_policy(policy, env) for m in modes}
        else:
            policies = {m: learned.policy(env, m) for m in modes}
        grids.append(Grid(where, env, params, policies))
    return EvalPlan(label, space, learned, modes, tuple(accels), tuple(grids), seed, episodes, overrides)


def progress_line(done: int, total: int, cell: dict, elapsed: float) -> str:
    """The line of cell ``done`` of ``total`` as it ends, ``elapsed`` seconds after the first began, with an ETA."""
    eta = timedelta(seconds=round(elapsed / done * (total - done)))
    return f"cell {done}/{total}: {results.cell_line(cell)}; {elapsed:.1f} s in all, ETA {eta}"


def json_text(cells: list[dict], modes) -> str:
    """What ``--json`` prints: a one-cell grid's summary (all ``modes`` under "modes" if more than one), else the
    cells."""
    if len(cells) != len(modes):
        return json.dumps({"cells": cells})
    summary = dict(cells[0])
    if len(modes) > 1:
        summary["modes"] = {c["mode"]: c for c in cells}
    return json.dumps(summary)


class EvalProgress:
    """eval's progress, cell by cell, on ``stream``: with ``bars`` a rich bar (for a terminal), else one plain line per
    cell (:func:`progress_line`); :meth:`say` writes a line either way, above the bar."""

    def __init__(self, total: int, stream, bars: bool):
        self.stream, self.bars = stream, bars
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
        self.say(progress_line(self.done, self.total, cell, time.perf_counter() - self.started))
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done)

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
