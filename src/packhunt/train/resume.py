"""Where a run starts: fresh, or from the newest valid checkpoint of its folder, whose configuration must be the
run's (:func:`check_resume`) but for a larger ``total_steps`` (an extension), with the learning rate's segments
(:func:`lr_segments`) carried on."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from packhunt.io import read_csv_rows
from packhunt.params import ConfigError
from packhunt.train import checkpoint
from packhunt.train.config import TrainConfig, flat_table, from_dict
from packhunt.train.from_checkpoint import check_start, started_from
from packhunt.train.mappo import RunnerState, Trainer
from packhunt.train.metrics import EPISODES, METRICS


class RunStart(NamedTuple):
    """Where a run starts: its runner, first chunk, wall-clock so far and metrics rows so far."""

    runner: RunnerState
    chunk: int
    elapsed: float
    rows: list[dict]
    resumed: bool  # from a checkpoint of the run folder
    episodes: list[dict]  # the episodes.csv rows so far
    path: Path | None  # the checkpoint it resumes (None: a fresh run)


def trainer_and_start(config: TrainConfig, out: Path, resume: bool, warn) -> tuple[Trainer, RunStart]:
    """The trainer of ``config`` and where its run starts: with ``resume``, the newest valid checkpoint of ``out``
    (its config checked against ``config``; an extension with ``anneal_restart`` anneals on from its rate)."""
    existing = checkpoint.list_checkpoints(out)
    if existing and not resume:
        raise ConfigError(f"--out {out} already holds checkpoints; pass --resume to continue it, or pick a new folder")
    if resume and not existing:
        raise ConfigError(checkpoint.nothing_to_resume(out))
    path = checkpoint.latest_valid(out, warn) if resume else None
    meta = checkpoint.read_header(path)[0] if path else {}
    if path:
        check_resume(path, meta, config)
    source = check_start(config) if config.warm_start.checkpoint is not None and not path else None
    trainer = Trainer(config, lr_segments=lr_segments(config, meta))
    return trainer, _start(trainer, out, path, source)


def lr_segments(config: TrainConfig, meta: dict) -> tuple:
    """The learning rate's linear segments ``((first optimiser count, rate there, count where it reaches 0), ...)``
    with ``anneal_lr``: one over the whole run, plus one each time ``anneal_restart`` extended it (from the count
    and rate of the checkpoint it resumed, header ``meta``); () without annealing."""
    if not config.ppo.anneal_lr:
        return ()
    per_chunk = config.run.updates_per_chunk * config.ppo.num_epochs * config.ppo.num_minibatches
    total = config.num_chunks * per_chunk
    if not meta:
        return ((0, config.ppo.lr, total),)
    saved = tuple(tuple(s) for s in meta.get("lr_segments", ()))
    if not saved:  # a checkpoint from before segments were stored: one segment over its own total
        saved = ((0, config.ppo.lr, from_dict(meta["config"]).num_chunks * per_chunk),)
    if saved[-1][2] == total:
        return saved
    count = int(meta["chunk"]) * per_chunk
    first, rate, end = saved[-1]
    return saved + ((count, rate * max(0.0, 1.0 - (count - first) / (end - first)), total),)


def _start(trainer: Trainer, out: Path, path: Path | None, source: Path | None) -> RunStart:
    """A fresh runner (from the policies of checkpoint ``source``, ``warm_start.checkpoint``, if given), or the
    runner of checkpoint ``path`` and the metrics rows of the chunks before it. Temporary files of a write killed
    midway are removed."""
    runner = started_from(trainer, source) if source is not None else trainer.init(trainer.seed_keys())
    start = RunStart(runner, 0, 0.0, [], False, [], None)
    if path is not None:
        runner, meta = checkpoint.restore(path, runner)
        chunk = int(meta["chunk"])
        rows = [r for r in read_csv_rows(out / METRICS, missing_ok=True) if int(r["chunk"]) < chunk]
        episodes = [r for r in read_csv_rows(out / EPISODES, missing_ok=True) if int(r["chunk"]) < chunk]
        start = RunStart(runner, chunk, float(meta.get("wall_s", 0.0)), rows, True, episodes, path)
    for stale in out.glob(".ckpt-*"):  # temporary files of a run killed while writing
        stale.unlink(missing_ok=True)
    return start


RESUME_OPTIONS = ("run.anneal_restart",)
"""config fields that say how to resume, not what the run is: never compared with the checkpoint's."""


def check_resume(path: Path, meta: dict, config: TrainConfig) -> None:
    """Resume only with the configuration a checkpoint was made with (its legacy field names mapped, fields added
    to TrainConfig since at their defaults), but for a larger ``total_steps``: an extension (with ``anneal_lr``
    only with ``anneal_restart``). A refusal names every field that differs, with both values."""
    try:
        saved = flat_table(from_dict(meta.get("config", {})))
    except (TypeError, ConfigError) as err:  # a field this version does not know, or one given twice
        raise ConfigError(f"checkpoint {path}: its configuration is not readable by this version ({err})") from None
    given = flat_table(config)
    differ = {k: (saved.get(k), v) for k, v in given.items() if k not in RESUME_OPTIONS and saved.get(k) != v}
    total = differ.pop("run.total_steps", None)
    if differ:
        fields = "".join(f"\n  {k} = {old!r} there, {new!r} here" for k, (old, new) in differ.items())
        raise ConfigError(f"checkpoint {path}: was made with another configuration; resume with its values (or leave "
                          f"the option out):{fields}")
    if total is None:
        return
    old, new = total
    if new < old:
        raise ConfigError(f"total_steps = {new} is below checkpoint {path}'s {old}; allowed: >= {old} (a resume "
                          "extends a run, never shortens it)")
    if config.ppo.anneal_lr and not config.run.anneal_restart:
        raise ConfigError(f"total_steps = {new} differs from checkpoint {path}'s {old} with anneal_lr = True (the "
                          f"rate reaches 0 at {old}); allowed: total_steps {old}, or --param anneal_restart=true to "
                          "anneal the rest linearly from the current rate (then not bit-identical to a run given "
                          f"{new} from the start), or anneal_lr = False")
