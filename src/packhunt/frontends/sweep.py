"""Sweeps: a grid of training runs (seeds x action spaces x enemy-acceleration ranges x presets), each followed by
the evaluation grid of its best policy, in-process (``local``) or as Ray tasks on a cluster (``ray``).

Every run writes to its own folder ``DIR/<run-name>/`` (checkpoints, ``metrics.csv``, ``eval.json``,
``result.json`` and, last, ``DONE``; the name holds the ``[env]`` overrides). A run whose ``DONE`` exists is
skipped and its result read back if its checkpoint's config is the file's; a larger ``total_steps`` extends it, any
other difference is refused, naming the fields; a run
that dies is retried (``sweep.retries`` times) and resumes from its latest valid checkpoint, which the trainer
makes bit-exact. A run's result holds no wall-clock values, so the two backends' results compare equal for
the same seeds (on the same kind of CPU; see docs/cluster.md). ``DIR/sweep.json`` sums up every run.

The TOML file (each key's rule is its field's metadata below, read by :mod:`packhunt.fields`)::

    [sweep]
    seeds = [0, 1]
    action_spaces = ["bio", "original"]
    enemy_accel = [[0.45, 0.0], [0.45, 0.9]]   # [enemy_max_accel, enemy_max_accel_high] (0: no randomisation)
    presets = ["fast"]
    retries = 2
    compile_cache = "/tmp/packhunt-jax-cache" # optional: a persistent JAX compilation cache
    [train]                                    # TrainConfig overrides shared by every run
    total_steps = 100000
    [env]                                      # optional: the world's EnvParams overrides (TrainConfig.env)
    attack_range = 8.0
    [eval]
    episodes = 200
    accels = [0.45, 0.6, 0.75, 0.9]
    groups = [1, 3]
    [ray]                                      # optional: the Ray backend's task options
    num_cpus = 1
    runtime_env = {pip = ["packhunt"]}

``[sweep] enemy_max_accel`` and ``[eval] enemy_max_accels`` (the Python API's names) are read as
``enemy_accel`` and ``accels``, the keys ``sweep.json`` and ``spec.json`` write.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import socket
import time
import tomllib
import warnings
from pathlib import Path
from typing import Any, Callable

import jax
from jax.experimental.compilation_cache import compilation_cache as cc
from rich.table import Table

from packhunt.app import results, trained
from packhunt.core.env import make
from packhunt.fields import FieldError, coerce_rule, field, read_tables, to_table
from packhunt.io import atomic_write_text
from packhunt.params import ACTION_SPACES, MODES, ConfigError, param_names
from packhunt.train import checkpoint
from packhunt.train.config import (GROUPS, PRESETS, TrainConfig, config_table, current_name, dotted_names, from_dict,
                                   make_config, parameter_rule)
from packhunt.train.runner import check_resume, train

DONE = "DONE"
RESULT = "result.json"
ATTEMPTS = "attempts.json"
SPEC = "spec.json"
SUMMARY = "sweep.json"

# TrainConfig fields set by the grid, not by [train] (legacy names map onto these), and the key that sets them
_GRID_KEYS = {"run.seed": "sweep.seeds", "action_space": "sweep.action_spaces", "enemy_max_accel": "sweep.enemy_accel",
              "enemy_max_accel_high": "sweep.enemy_accel", "enemy_accel_max": "sweep.enemy_accel",
              "preset": "sweep.presets", "run.num_seeds": "sweep.seeds (each run trains one seed)"}
# environment variables the driver hands to Ray workers, so that their numerics match the local backend's
FORWARDED_ENV_PREFIXES = ("JAX_", "XLA_", "TF_CPP_", "PACKHUNT_")
ACCEL_PAIR = "A (> 0) or a pair [A, A_MAX] with A_MAX = 0 (no randomisation) or A_MAX >= A"


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _accel_pair_ok(x) -> bool:
    """``A`` or ``[A, A_MAX]``: A > 0, A_MAX 0 (no randomisation) or >= A."""
    pair = [x, 0.0] if _is_number(x) else x
    return (isinstance(pair, list) and len(pair) == 2 and all(_is_number(v) for v in pair) and pair[0] > 0
            and (pair[1] == 0 or pair[1] >= pair[0]))


def _accel_pair(x) -> tuple[float, float]:
    return (float(x), 0.0) if _is_number(x) else (float(x[0]), float(x[1]))


@dataclasses.dataclass(frozen=True)
class EvalSpec:
    """The evaluation grid of each run's best policy (``best.ckpt``; its latest checkpoint without one): [eval]."""

    episodes: int = field(200, int, ge=1, le=1_000_000)
    """fresh episodes a cell."""
    enemy_max_accels: tuple[float, ...] = field((0.45,), float, gt=0, many=True, key="accels",
                                                aliases=("enemy_max_accels",))
    """enemy a_max [m/s^2] of the cells (one vmapped program per group count); TOML key ``accels``."""
    groups: tuple[int, ...] = field((1,), int, ge=1, le=64, many=True)
    """groups of 4: 1 is the group scenario, more a swarm (the policy plays the attack group)."""
    modes: tuple[str, ...] = field(("greedy",), str, choices=MODES, many=True)
    """action selection: 'greedy' and/or 'sampled'."""
    seed: int = field(0, int, ge=0)
    """PRNG seed of the evaluation episodes (the same episodes for every run)."""


@dataclasses.dataclass(frozen=True)
class RayOptions:
    """The Ray backend's task options: [ray]."""

    num_cpus: float = field(1.0, float, gt=0)
    """CPUs Ray reserves for each run's task (how many run at once on a node)."""
    runtime_env: dict | None = field(None, dict, allowed='a table, e.g. {pip = ["packhunt"]}')
    """Ray runtime_env of the tasks (its env_vars are merged over the forwarded JAX_/XLA_ variables)."""


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One training run of the grid and its evaluation."""

    name: str
    preset: str
    action_space: str
    enemy_max_accel: float
    enemy_max_accel_high: float
    seed: int
    train: tuple[tuple[str, Any], ...] = ()
    eval: EvalSpec = EvalSpec()
    compile_cache: str | None = None
    env: tuple[tuple[str, float], ...] = ()
    """the world's EnvParams overrides ([env])."""

    def train_config(self) -> TrainConfig:
        return make_config(self.preset, **dict(self.train), action_space=self.action_space, seed=self.seed,
                           enemy_max_accel=self.enemy_max_accel, enemy_max_accel_high=self.enemy_max_accel_high,
                           env=dict(self.env))


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A sweep file: the grid and run options of [sweep] (the fields with a rule), [train], [eval], [ray]."""

    seeds: tuple[int, ...] = field((0,), int, ge=0, many=True)
    action_spaces: tuple[str, ...] = field(("bio",), str, choices=ACTION_SPACES, many=True)
    enemy_max_accel: tuple[tuple[float, float], ...] = field(
        ((0.45, 0.0),), None, check=_accel_pair_ok, convert=_accel_pair, allowed=ACCEL_PAIR, many=True,
        key="enemy_accel", aliases=("enemy_max_accel",))
    """[enemy_max_accel, enemy_max_accel_high] pairs (0: no randomisation); TOML key ``enemy_accel``."""
    presets: tuple[str, ...] = field(("fast",), str, choices=tuple(PRESETS), many=True)
    retries: int = field(2, int, ge=0, le=100)
    """attempts after the first of a run that dies (an exception, a killed worker); each resumes from its checkpoint."""
    compile_cache: str | None = field(None, str, check=str.strip, allowed="a folder path")
    """a persistent JAX compilation cache shared by the runs of a node (relative paths: under --out)."""
    train: tuple[tuple[str, Any], ...] = ()
    """TrainConfig overrides shared by every run (current names, sorted)."""
    eval: EvalSpec = EvalSpec()
    ray: RayOptions = RayOptions()
    source: str = "sweep.toml"
    env: tuple[tuple[str, float], ...] = ()
    """the world's EnvParams overrides shared by every run ([env]; sorted)."""

    def to_dict(self) -> dict:
        """The file's tables under their TOML keys (what ``sweep.json`` holds; :func:`parse_config` reads it)."""
        return {"sweep": to_table(self), "train": dict(self.train), "env": dict(self.env), "eval": to_table(self.eval),
                "ray": to_table(self.ray)}


TABLES = {"sweep": SweepConfig, "train": None, "env": None, "eval": EvalSpec, "ray": RayOptions}
"""a sweep file's tables and the dataclass each fills ([train]: TrainConfig fields, see :func:`_train_table`;
[env]: EnvParams fields, see :func:`_env_table`)."""


# --------------------------------------------------------------------------------------------- parsing


def load_config(path) -> SweepConfig:
    """Read and validate a sweep TOML file (:class:`ConfigError` naming the key and its allowed values)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"--config {path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"--config {path}: is a folder, not a TOML file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"--config {path}: not a text file") from None
    return parse_config(text, source=str(path))


def parse_config(text: str | dict, source: str = "sweep.toml") -> SweepConfig:
    """A sweep file's text (or its parsed tables, e.g. ``sweep.json``'s ``config``) as a checked
    :class:`SweepConfig`; every run's TrainConfig is checked too, before anything compiles.
    :class:`ConfigError` ``"SOURCE: KEY = VALUE is out of range; allowed: ..."`` if anything is off."""
    try:
        data = tomllib.loads(text) if isinstance(text, str) else text
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{source}: not valid TOML ({err})") from None
    try:
        tables = read_tables(data, TABLES, required={
            "sweep": "it names the grid (seeds, action_spaces, enemy_accel, presets)"})
        config = SweepConfig(**tables["sweep"], train=_train_table(tables["train"]), env=_env_table(tables["env"]),
                             eval=EvalSpec(**tables["eval"]), ray=RayOptions(**tables["ray"]), source=source)
        pair_key = "enemy_max_accel" if "enemy_max_accel" in data["sweep"] else "enemy_accel"
        _check_runs(config, f"sweep.{pair_key}")
    except ConfigError as err:  # a FieldError too
        raise ConfigError(f"{source}: {err}") from None
    return config


def _train_table(table: dict) -> tuple[tuple[str, Any], ...]:
    """A [train] table (its groups as sub-tables, e.g. ``[train.ppo]``, or dotted or flat keys) as TrainConfig
    overrides ``((name, value), ...)``: dotted names (flat ones read as them), sorted; each value a TOML value checked
    against its parameter's rule (:func:`packhunt.train.config.parameter_rule`)."""
    out: dict[str, Any] = {}
    written: dict[str, str] = {}
    for key, value in sorted(_train_items(table)):
        name = current_name(key)
        if name in _GRID_KEYS:
            raise FieldError(f"train.{key} is set by the grid; use {_GRID_KEYS[name]}")
        if name in out:
            raise FieldError(f"train.{written[name]} and train.{key} are one parameter ({name}); give one of them")
        written[name] = key
        try:
            rule = parameter_rule(key)
        except ConfigError:
            raise FieldError(f"train.{key} is not a training parameter; allowed: "
                             f"{', '.join(n for n in dotted_names() if n not in _GRID_KEYS)}") from None
        out[name] = coerce_rule(rule, value, f"train.{key}")
    return tuple(sorted(out.items()))


def _train_items(table: dict):
    """``(key, value)`` of a [train] table, a group's sub-table spread out as ``group.name`` keys."""
    for key, value in table.items():
        if key in GROUPS and isinstance(value, dict):
            yield from ((f"{key}.{k}", v) for k, v in value.items())
        else:
            yield key, value


def _env_table(table: dict) -> tuple[tuple[str, float], ...]:
    """An [env] table as the world's overrides ``((name, value), ...)``, sorted: EnvParams fields and numbers (the
    ranges are checked with each run's TrainConfig)."""
    out = {}
    for key, value in sorted(table.items()):
        if key not in param_names() or key == "enemy_max_accel":
            allowed = ", ".join(n for n in param_names() if n != "enemy_max_accel")
            raise FieldError(f"env.{key} is not a field of the world; allowed: {allowed} (the enemy's a_max is "
                             "sweep.enemy_accel)")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise FieldError(f"env.{key} = {value!r} is not a number")
        out[key] = float(value)
    return tuple(out.items())


def _check_runs(config: SweepConfig, pair_key: str) -> None:
    """Distinct run names, and every run's TrainConfig valid (:class:`FieldError` naming the run)."""
    specs = expand(config)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise FieldError(f"two runs are both named {dup!r}; make {pair_key}'s values differ in their first 6 digits")
    for spec in specs:
        try:
            spec.train_config()
        except ConfigError as err:
            raise FieldError(f"run {spec.name}: {err}") from None


def run_name(preset: str, action_space: str, accel: float, accel_max: float, seed: int, env=()) -> str:
    """E.g. ``bio-fast-a0.45-s0``, ``bio-fast-a0.45-0.9-s0`` with domain randomisation up to 0.9, or
    ``bio-fast-a0.45-s0-attack_range8`` in a world with ``[env] attack_range = 8``."""
    span = f"a{accel:g}" + (f"-{accel_max:g}" if accel_max else "")
    world = "".join(f"-{name}{value:g}" for name, value in env)
    return f"{action_space}-{preset}-{span}-s{seed}{world}"


def expand(config: SweepConfig) -> list[RunSpec]:
    """The grid's runs in a fixed order: presets, action spaces, acceleration ranges, then seeds."""
    return [
        RunSpec(name=run_name(preset, space, a, a_high, seed, config.env), preset=preset, action_space=space,
                enemy_max_accel=a, enemy_max_accel_high=a_high, seed=seed, train=config.train, eval=config.eval,
                compile_cache=config.compile_cache, env=config.env)
        for preset in config.presets
        for space in config.action_spaces
        for a, a_high in config.enemy_max_accel
        for seed in config.seeds
    ]


# --------------------------------------------------------------------------------------------- one run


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
        scenario = "group" if g == 1 else "swarm"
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


# --------------------------------------------------------------------------------------------- backends


def _task(spec: RunSpec, out_dir: str):
    """One run as a (Ray) task: ``("ok", result, info)``; a bad configuration is ``("error", message, info)``, not
    retried; any other exception (or the worker's death) propagates, so that Ray retries the task."""
    t0 = time.perf_counter()
    warn = lambda m: print(f"packhunt sweep: warning: {m}", flush=True)  # noqa: E731
    skipped = False
    try:
        skipped = done_result(Path(out_dir) / spec.name, spec.train_config()) is not None
        result = run_one(spec, out_dir, warn)
        status = "ok"
    except ConfigError as err:
        result, status = str(err), "error"
    attempts = _read_json(Path(out_dir) / spec.name / ATTEMPTS) or []
    info = dict(host=socket.gethostname(), pid=os.getpid(), wall_s=round(time.perf_counter() - t0, 3),
                attempts=len(attempts), skipped=skipped)
    return status, result, info


def worker_env(extra: dict | None = None) -> dict[str, str]:
    """The environment variables of Ray workers: the driver's JAX_/XLA_/TF_CPP_/PACKHUNT_ ones (so that their
    numerics match the driver's), JAX_PLATFORMS=cpu unless the driver sets it, then ``extra``."""
    env = {k: v for k, v in os.environ.items() if k.startswith(FORWARDED_ENV_PREFIXES)}
    env.setdefault("JAX_PLATFORMS", "cpu")
    env.update({str(k): str(v) for k, v in (extra or {}).items()})
    return env


def run_sweep(config: SweepConfig, out, backend: str = "local", address: str | None = None,
              echo: Callable[[str], None] = print, warn: Callable[[str], None] | None = None) -> dict:
    """Run every run of the grid not yet done in ``out``; write ``out/sweep.json``.

    Returns ``{"runs": {name: result}, "failed": {name: message}, "info": {name: {...}}, "wall_s": s}``:
    ``runs`` is what compares equal between backends; ``info`` holds attempts, host and wall-clock times.
    """
    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend {backend!r} is not known; allowed: 'local' or 'ray'")
    if address is not None and backend != "ray":
        raise ConfigError("--address is for --backend ray")
    warn = warn or (lambda m: echo(f"warning: {m}"))
    started = time.perf_counter()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    specs = expand(config)
    if config.compile_cache and not Path(config.compile_cache).expanduser().is_absolute():
        cache = str(out / config.compile_cache)
    else:
        cache = str(Path(config.compile_cache).expanduser()) if config.compile_cache else None
    specs = [dataclasses.replace(s, compile_cache=cache) for s in specs]
    runs, failed, info = {}, {}, {}
    todo = []
    for spec in specs:
        try:
            done = done_result(out / spec.name, spec.train_config())
        except ConfigError as err:  # a finished run of another config: refused, not trained over
            failed[spec.name] = str(err)
            continue
        if done is not None:
            runs[spec.name] = done
            info[spec.name] = dict(skipped=True, attempts=len(_read_json(out / spec.name / ATTEMPTS) or []))
        else:
            todo.append(spec)
    echo(f"sweep: {len(specs)} runs, {len(specs) - len(todo)} done already, {len(todo)} to run ({backend} backend)")
    if backend == "local":
        _run_local(todo, out, config.retries, runs, failed, info, echo, warn)
    else:
        _run_ray(todo, out, config, address, runs, failed, info, echo)
    wall = time.perf_counter() - started
    order = [s.name for s in specs]
    summary = dict(
        backend=backend, address=address, source=config.source, config=config.to_dict(), wall_s=round(wall, 3),
        runs=[dict(name=n, status="done" if n in runs else "failed", **info.get(n, {}),
                   **({"result": runs[n]} if n in runs else {"error": failed.get(n)})) for n in order],
    )
    atomic_write_text(out / SUMMARY, json.dumps(summary, indent=1))
    return dict(runs={n: runs[n] for n in order if n in runs}, failed={n: failed[n] for n in order if n in failed},
                info={n: info.get(n, {}) for n in order}, wall_s=wall)


def _run_local(todo, out, retries, runs, failed, info, echo, warn):
    for i, spec in enumerate(todo):
        t0 = time.perf_counter()
        for attempt in range(retries + 1):
            try:
                runs[spec.name] = run_one(spec, out, warn)
                break
            except ConfigError as err:  # a retry cannot help
                failed[spec.name] = str(err)
                break
            except Exception as err:  # noqa: BLE001 - the next attempt resumes from the checkpoint
                msg = f"{type(err).__name__}: {err}"
                if attempt == retries:
                    failed[spec.name] = msg
                else:
                    warn(f"{spec.name}: attempt {attempt + 1} failed ({msg}); retrying from its last checkpoint")
        info[spec.name] = dict(skipped=False, attempts=len(_read_json(out / spec.name / ATTEMPTS) or []),
                               host=socket.gethostname(), wall_s=round(time.perf_counter() - t0, 3))
        echo(_progress_line(spec.name, i + 1, len(todo), runs.get(spec.name), failed.get(spec.name), info[spec.name]))


def _run_ray(todo, out, config, address, runs, failed, info, echo):
    try:
        import ray  # optional (packhunt[ray]) and slow to import: only for --backend ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install 'packhunt[ray]'") from None
    owns = not ray.is_initialized()
    if owns:
        try:
            with warnings.catch_warnings():
                # Ray starts its processes by fork + exec, which JAX's fork warning cannot tell from a bare fork
                warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
                if address is None:
                    ray.init(include_dashboard=False)
                else:
                    ray.init(address=address)
        except ConnectionError as err:
            raise ConfigError(f"--address {address}: no Ray cluster there ({_first_line(err)})") from None
    try:
        runtime_env = dict(config.ray.runtime_env or {})
        runtime_env["env_vars"] = worker_env(runtime_env.get("env_vars"))
        remote = ray.remote(_task)
        options = dict(num_cpus=config.ray.num_cpus, max_retries=config.retries, retry_exceptions=True,
                       runtime_env=runtime_env)
        # one task a run, named after it (Ray's logs and `ray list tasks` show the name)
        pending = {remote.options(name=spec.name, **options).remote(spec, str(out)): spec for spec in todo}
        t0 = time.perf_counter()
        k = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ready[0])
            k += 1
            try:
                status, result, task_info = ray.get(ready[0])
            except ray.exceptions.RayError as err:
                status, result = "error", _one_line(err)
                task_info = dict(attempts=len(_read_json(out / spec.name / ATTEMPTS) or []))
            task_info.update(finished_s=round(time.perf_counter() - t0, 3), skipped=task_info.get("skipped", False))
            info[spec.name] = task_info
            if status == "ok":
                runs[spec.name] = result
                if read_done(out / spec.name) is None:  # no shared filesystem: keep the result on the driver too
                    write_outputs(out / spec.name, result)
            else:
                failed[spec.name] = result
            echo(_progress_line(spec.name, k, len(todo), runs.get(spec.name), failed.get(spec.name), task_info))
    finally:
        if owns:
            ray.shutdown()


def _first_line(err) -> str:
    lines = [ln for ln in str(err).splitlines() if ln.strip()]
    return lines[0] if lines else type(err).__name__


def _one_line(err) -> str:
    cause = getattr(err, "cause", None)
    if cause is not None and not isinstance(cause, type(err)):
        return f"{type(cause).__name__}: {str(cause).splitlines()[0] if str(cause) else ''}"
    lines = [ln for ln in str(err).splitlines() if ln.strip()]
    return f"{type(err).__name__}: {lines[-1] if lines else ''}"


def _progress_line(name, k, n, result, error, info) -> str:
    tries = info.get("attempts", 1)
    where = f" on {info['host']}" if info.get("host") else ""
    if result is None:
        return f"[{k}/{n}] {name}: FAILED after {tries} attempt(s){where}: {error}"
    cells = ", ".join(f"{c['mode'][0]}{c['groups']}@{c['enemy_max_accel']:g} {c['success_rate']:.0%}" for c in result["cells"])
    return f"[{k}/{n}] {name}: {result['env_steps']} env-steps, {tries} attempt(s), {info.get('wall_s', 0):.0f} s{where}; {cells}"


def print_table(summary: dict, file=None) -> None:
    """The sweep's results: one row a run, one success column per evaluation cell (full width in a log file)."""
    names = list(summary["info"])
    cols = []
    for result in summary["runs"].values():
        for c in result["cells"]:
            key = (c["mode"], c["groups"], c["enemy_max_accel"])
            if key not in cols:
                cols.append(key)
    table = Table(title=f"sweep: {len(summary['runs'])} of {len(names)} runs done")
    for col in ("run", "env-steps", "attempts", "wall s", "held-out"):
        table.add_column(col)
    for mode, g, a in cols:
        table.add_column(f"{mode} {g}g a={a:g}")
    for name in names:
        info = summary["info"][name]
        wall = "done before" if info.get("skipped") else f"{info.get('wall_s', 0):.0f}"
        if name not in summary["runs"]:
            table.add_row(name, "-", str(info.get("attempts", "-")), wall, "FAILED", *["-"] * len(cols))
            continue
        r = summary["runs"][name]
        by = {(c["mode"], c["groups"], c["enemy_max_accel"]): c["success_rate"] for c in r["cells"]}
        held = "-" if r["best_eval_success"] is None else f"{r['best_eval_success']:.0%}"
        table.add_row(name, str(r["env_steps"]), str(info.get("attempts", "-")), wall, held,
                      *[f"{by[k]:.1%}" if k in by else "-" for k in cols])
    results.console(file).print(table)
