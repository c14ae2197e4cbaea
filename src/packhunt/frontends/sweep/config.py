"""A sweep's file and its grid: :class:`SweepConfig` read from the TOML file (each key's rule is its field's metadata
below, read by :mod:`packhunt.fields`), checked before anything compiles, and expanded into one :class:`RunSpec` a
run::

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

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from packhunt.fields import FieldError, coerce_rule, field, read_tables, to_table
from packhunt.params import ACTION_SPACES, MODES, ConfigError, is_range, param_names, value_text, world_value
from packhunt.train.config import (GROUPS, PRESETS, TrainConfig, current_name, dotted_names, make_config,
                                   parameter_rule)

# TrainConfig fields set by the grid, not by [train] (legacy names map onto these), and the key that sets them
_GRID_KEYS = {"run.seed": "sweep.seeds", "action_space": "sweep.action_spaces", "enemy_max_accel": "sweep.enemy_accel",
              "enemy_max_accel_high": "sweep.enemy_accel", "enemy_accel_max": "sweep.enemy_accel",
              "preset": "sweep.presets", "run.num_seeds": "sweep.seeds (each run trains one seed)"}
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
    env: tuple[tuple[str, Any], ...] = ()
    """the world's EnvParams overrides ([env]; a sensing range as ``(low, high)``)."""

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
    env: tuple[tuple[str, Any], ...] = ()
    """the world's EnvParams overrides shared by every run ([env]; sorted; a sensing range as ``(low, high)``)."""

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


def _env_table(table: dict) -> tuple[tuple[str, Any], ...]:
    """An [env] table as the world's overrides ``((name, value), ...)``, sorted: EnvParams fields and numbers, or for
    a sensing field a per-episode range ``"LOW:HIGH"`` (or ``[LOW, HIGH]``) as ``(low, high)``
    (:func:`packhunt.params.world_value`; the bounds are checked with each run's TrainConfig, ``check_ranges``)."""
    out = {}
    for key, value in sorted(table.items()):
        if key not in param_names() or key == "enemy_max_accel":
            allowed = ", ".join(n for n in param_names() if n != "enemy_max_accel")
            raise FieldError(f"env.{key} is not a field of the world; allowed: {allowed} (the enemy's a_max is "
                             "sweep.enemy_accel)")
        if isinstance(value, bool) or not (isinstance(value, (int, float)) or is_range(value)):
            raise FieldError(f"env.{key} = {value!r} is not a number")
        out[key] = world_value(key, value, f"env.{key}")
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
    ``bio-fast-a0.45-s0-attack_range8`` in a world with ``[env] attack_range = 8`` (a range as ``--param`` writes it:
    ``-sensing_delay0:0.6``)."""
    span = f"a{accel:g}" + (f"-{accel_max:g}" if accel_max else "")
    world = "".join(f"-{name}{value_text(value)}" for name, value in env)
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
