"""One run of a sweep in its own folder ``DIR/<run-name>/``: it trains (resuming from its latest valid checkpoint),
then plays its best policy over the eval grid, and writes ``metrics.csv``, ``eval.json``, ``result.json`` and, last,
``DONE``. A finished run is read back, not trained again, if its checkpoint's config is the spec's; a larger
``total_steps`` extends it, any other difference is refused. ``attempts.json`` logs every attempt."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from pathlib import Path
from typing import Callable

import jax
from jax.experimental.compilation_cache import compilation_cache as cc

from packhunt.app import results, trained
from packhunt.core.factory import make
from packhunt.fields import to_table
from packhunt.frontends.sweep.config import RunSpec
from packhunt.io import atomic_write_text
from packhunt.params import scenario_of
from packhunt.train import checkpoint
from packhunt.train.config import TrainConfig, config_table, from_dict
from packhunt.train.resume import check_resume
from packhunt.train.runner import train

DONE = "DONE"
RESULT = "result.json"
ATTEMPTS = "attempts.json"
SPEC = "spec.json"


@contextlib.contextmanager
def compile_cache(path: str | None):
    """A persistent JAX compilation cache at ``path`` for the block (nothing if None); the old settings after."""
    if not path:
        yield
        return
    names = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs",
             "jax_persistent_cache_min_entry_size_bytes")
    old = {name: getattr(jax.config, name) for name in names}
    Path(path).mkdir(parents=True, exist_ok=True)
    new = dict(zip(names, (str(path), 0.0, 0)))
    if old == new:
        yield
        return
    for name, value in new.items():
        jax.config.update(name, value)
    cc.reset_cache()
    try:
        yield
    finally:
        for name, value in old.items():
            jax.config.update(name, value)
        cc.reset_cache()


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def read_done(folder) -> dict | None:
    """The result of a finished run folder (``DONE`` and a readable ``result.json``), else None."""
    folder = Path(folder)
    if not (folder / DONE).exists():
        return None
    return _read_json(folder / RESULT)



def attempts_made(folder) -> int:
    """How many attempts ``folder/attempts.json`` logs (0 if it is missing or unreadable)."""
    return len(_read_json(Path(folder) / ATTEMPTS) or [])


def _log_attempt(folder: Path, entry: dict, update: bool = False) -> int:
    """Append (or update the last) entry of ``attempts.json``; returns the attempt's number (1 = first)."""
    attempts = _read_json(folder / ATTEMPTS) or []
    if update and attempts:
        attempts[-1] = dict(attempts[-1], **entry)
    else:
        attempts.append(dict(entry, attempt=len(attempts) + 1))
    atomic_write_text(folder / ATTEMPTS, json.dumps(attempts, indent=1))
    return len(attempts)


def write_outputs(folder, result: dict) -> None:
    """``eval.csv/json/md`` and ``result.json`` of a run, then the ``DONE`` marker (each file atomic)."""
    folder = Path(folder)
    results.write_cells(folder, result["cells"], f"packhunt sweep (run {result['name']})")
    atomic_write_text(folder / RESULT, json.dumps(result, indent=1))
    atomic_write_text(folder / DONE, f"{result['name']}\n")


def run_one(spec: RunSpec, out_dir, warn: Callable[[str], None] | None = None) -> dict:
    """Train ``spec`` into ``out_dir/<name>`` (resuming from its latest valid checkpoint if it holds any), then
    evaluate its best policy over the eval grid; returns the run's result (no wall-clock values in it).

    A folder whose ``DONE`` exists is not trained again if its checkpoint was made with the spec's config: its
    result is read back; a larger ``total_steps`` extends it; any other difference raises :class:`ConfigError`.
    """
    folder = Path(out_dir) / spec.name
    config = spec.train_config()
    done = done_result(folder, config)
    if done is not None:
        return done
    warn = warn or (lambda msg: None)
    folder.mkdir(parents=True, exist_ok=True)
    resumed = None
    if checkpoint.list_checkpoints(folder):
        try:
            path = checkpoint.latest_valid(folder)
            resumed = {"checkpoint": path.name, "chunk": int(checkpoint.read_header(path)[0]["chunk"])}
        except checkpoint.CheckpointError:
            resumed = {"checkpoint": None, "chunk": None}
    t0 = time.perf_counter()
    _log_attempt(folder, dict(host=socket.gethostname(), pid=os.getpid(), started=time.time(), resumed_from=resumed,
                              status="running"))
    atomic_write_text(folder / SPEC, json.dumps(
        dict(name=spec.name, train_config=config_table(config), eval=to_table(spec.eval)), indent=1))
    cache = spec.compile_cache
    if cache and not Path(cache).is_absolute():
        cache = str(Path(out_dir) / cache)
    try:
        with compile_cache(cache):
            train(config, folder, resume=resumed is not None, progress=False, warn=lambda m: warn(f"{spec.name}: {m}"))
            result = _evaluate(spec, config, folder, warn)
    except BaseException as err:
        _log_attempt(folder, dict(status=f"failed: {type(err).__name__}: {err}",
                                  wall_s=round(time.perf_counter() - t0, 3)), update=True)
        raise
    _log_attempt(folder, dict(status="done", wall_s=round(time.perf_counter() - t0, 3)), update=True)
    write_outputs(folder, result)  # DONE last
    return result


def done_result(folder: Path, config: TrainConfig) -> dict | None:
    """The result of the finished run in ``folder`` if it was made with ``config``; None if it is not finished, or
    if ``config`` extends it (a larger ``total_steps``: its ``DONE`` is removed). A finished run of another config
    raises :class:`ConfigError` naming each field that differs."""
    done = read_done(folder)
    if done is None:
        return None
    path = checkpoint.latest_valid(folder)
    meta = checkpoint.read_header(path)[0]
    check_resume(path, meta, config)
    if from_dict(meta["config"]).run.total_steps == config.run.total_steps:
        return done
    (folder / DONE).unlink()
    return None


def _evaluate(spec: RunSpec, config: TrainConfig, folder: Path, warn) -> dict:
    final_path = checkpoint.latest_valid(folder)
    final_meta, _ = checkpoint.read_header(final_path)
    policy_path = checkpoint.resolve(folder, lambda m: warn(f"{spec.name}: {m}"))
    policy_meta, _ = checkpoint.read_header(policy_path)
    learned = trained.load(policy_path)
    ev = spec.eval
    cells = []
    for g in ev.groups:
        scenario = scenario_of(g)
        env, params = make(scenario, groups=g, action_space=config.action_space, enemy_max_accel=ev.enemy_max_accels[0],
                           **learned.world_for(scenario))
        for mode in ev.modes:
            for cell in learned.grid(env, params, mode, ev.seed, ev.episodes, ev.enemy_max_accels):
                cells.append(dict(cell, policy=spec.name, mode=mode, scenario=scenario, action_space=config.action_space))
    best = policy_meta.get("best_eval_success")
    result = dict(
        name=spec.name, preset=spec.preset, action_space=spec.action_space, enemy_accel=spec.enemy_max_accel,
        enemy_accel_max=spec.enemy_max_accel_high, seed=spec.seed,
        env_steps=int(final_meta["env_steps"]), updates=int(final_meta["updates"]), chunks=int(final_meta["chunk"]),
        final_checkpoint=final_path.name, final_sha256=final_meta["payload_sha256"],
        policy=policy_path.name, policy_sha256=policy_meta["payload_sha256"],
        best_eval_success=None if best is None else float(best[0]),
        best_chunk=None if best is None else policy_meta["best_chunk"][0],
        cells=cells,
    )
    return json.loads(json.dumps(result))  # plain JSON types: equal to what result.json reads back
