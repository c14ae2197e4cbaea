"""Parameters of the world: Table 1 of the paper, the reward weights of eq. (48), the swarm geometry.

Two kinds of values:

* :class:`EnvParams` holds every float that does not set an array shape or a loop length. It is a
  ``flax.struct.dataclass`` whose leaves are traced, so a sweep can ``vmap`` over any of them
  (e.g. ``enemy_max_accel``). Change one with ``params.replace(enemy_max_accel=0.6)``.
* :class:`EnvConfig` holds the static values (scenario, number of groups, action space, ``dt``,
  ``t_max``): they fix shapes and the episode's step limit, so they are fixed when the env is made.

Their fields, defaults, docstrings and ranges live in :mod:`packhunt.param_fields` (plain Python: a parser reads them
without jax), each field's range its :class:`~packhunt.fields.Rule`. Both are validated on the host, before any
compilation, by :func:`validate_params` (a field swept as an array: every element) and :meth:`EnvConfig.validate`;
bad values raise :class:`ConfigError` naming the field, its value and the allowed range.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from flax import struct

from packhunt.choices import (ACTION_SPACES, MODES, SCENARIOS, SWARM_GROUPS, ConfigError,  # noqa: F401 (re-exported)
                              default_groups, scenario_of)
from packhunt.assignments import parse_range
from packhunt.fields import Rule, check, check_all, rules
from packhunt.param_fields import (COMBINED, PRINTED_LJ_CONSTANT, RANGED_FIELDS, SENSING_FIELDS,  # noqa: F401
                                   SENSING_SWITCHES, SQRT2_MINUS_1, STATIC_FIELDS,
                                   UAVS_PER_GROUP, ZONE_LENGTH, EnvConfig, EnvParamFields, check_positive_int,
                                   param_names, scenario_defaults)


@struct.dataclass
class EnvParams(EnvParamFields):
    """Traced parameters of the world (the fields of :class:`~packhunt.param_fields.EnvParamFields`, each a pytree
    leaf). Defaults: Table 1, eq. (48), §3.2 and §4.1 of the paper."""

    @property
    def max_speed(self):
        """v_max = a_max / lambda (eq 6)."""
        return self.max_accel / self.drag

    @property
    def enemy_max_speed(self):
        """v_max^enemy = a_max^enemy / lambda (eq 9)."""
        return self.enemy_max_accel / self.drag


def validate_params(params: EnvParams) -> EnvParams:
    """Check every field on the host (scalars or arrays, for a sweep) against its rule, then the checks across fields
    (:func:`check_layout_fits`), and return ``params``."""
    check_all(params)
    check_layout_fits(params)
    return params


def check_layout_fits(params: EnvParams) -> None:
    """The checks that span fields (every element of a swept one): the base inside the field, the starting line of
    the UAVs and the enemy's start inside it."""
    p = {f.name: np.asarray(getattr(params, f.name), np.float64) for f in dataclasses.fields(params)}
    for name, side in (("base_x", "field_length"), ("base_y", "field_width")):
        check(Rule(float, ge=0, le=float(np.min(p[side])), array=True, terse=True), name, p[name])
    half_line = 1.5 * p["uav_spacing"] + p["uav_noise"]
    if np.any(p["base_y"] - half_line < 0) or np.any(p["base_y"] + half_line > p["field_width"]):
        raise ConfigError(
            f"uav_spacing = {p['uav_spacing'].tolist()} with uav_noise = {p['uav_noise'].tolist()} puts the "
            f"starting line outside the field; allowed: 1.5*uav_spacing + uav_noise <= min(base_y, field_width - base_y)"
        )
    enemy_x_lo = p["field_length"] - p["enemy_offset"] - p["enemy_x_noise"]
    if np.any(enemy_x_lo < 0) or np.any(p["enemy_offset"] - p["enemy_x_noise"] < 0):
        raise ConfigError(
            f"enemy_offset = {p['enemy_offset'].tolist()} with enemy_x_noise = {p['enemy_x_noise'].tolist()} puts "
            "the enemy's start outside the field; allowed: enemy_x_noise <= enemy_offset <= field_length - enemy_x_noise"
        )
    if np.any(p["field_width"] / 2 - p["enemy_y_noise"] < 0):
        raise ConfigError(
            f"enemy_y_noise = {p['enemy_y_noise'].tolist()} is out of range; allowed: <= field_width / 2"
        )


def check_sensing(params: EnvParams, config: EnvConfig) -> EnvParams:
    """The sensing fields against the env's static ones, a check across the two (each field's own range, >= 0 and a
    loss < 1, is its rule): ``sensing_delay`` a whole number of steps of dt, at most ``max_sensing_delay`` of them;
    without ``sensing`` all four 0, and the estimator's ``position_filter`` and ``velocity_filter``. :class:`ConfigError` naming the field
    otherwise, before anything is compiled."""
    for name in SENSING_SWITCHES:
        value = np.asarray(getattr(params, name), np.float64)
        if not config.sensing and np.any(value != 0):
            raise ConfigError(f"{name} = {_shown(value)} needs an env that senses: make(..., {name}=...) with the "
                              "value turns it on, or sensing=True")
    steps = np.asarray(params.sensing_delay, np.float64) / config.dt
    if np.any(np.abs(steps - np.round(steps)) > 1e-6):
        raise ConfigError(f"sensing_delay = {_shown(params.sensing_delay)} is out of range; allowed: a whole number "
                          f"of steps of dt = {config.dt:g} s (0, {config.dt:g}, {2 * config.dt:g}, ...)")
    if np.any(np.round(steps) > config.max_sensing_delay):
        raise ConfigError(f"sensing_delay = {_shown(params.sensing_delay)} is out of range; allowed: <= "
                          f"max_sensing_delay x dt = {config.max_sensing_delay} x {config.dt:g} s (the ring the state "
                          "keeps; give max_sensing_delay to make it longer)")
    check_ranges(config, config.max_sensing_delay)
    return params


def check_ranges(config: EnvConfig, ring: int | None = None) -> EnvConfig:
    """The per-episode ranges of ``config.sensing_ranges``: each bound within its field's rule, a delay range holding
    a whole step of dt and, with ``ring`` (steps), none past it (None: the ring is to be made to fit). A
    :class:`ConfigError` naming the field otherwise, before anything is compiled."""
    own = rules(EnvParamFields)
    for name, low, high in config.sensing_ranges:
        if name not in RANGED_FIELDS:
            raise ConfigError(f"{name} = {low:g}:{high:g} is a range; allowed: a number (a range LOW:HIGH only for "
                              f"{', '.join(RANGED_FIELDS)})")
        if low > high:
            raise ConfigError(f"{name} = {low:g}:{high:g} is out of range; allowed: LOW:HIGH with LOW <= HIGH")
        rule = own[name][1]
        for bound in (low, high):
            if not rule.accepts(bound):
                raise ConfigError(f"{name} = {low:g}:{high:g} is out of range; allowed: LOW and HIGH {rule.describe()}")
        if name == "sensing_delay":
            first, last = delay_range_steps(low, high, config.dt)
            if first > last:
                raise ConfigError(f"sensing_delay = {low:g}:{high:g} is out of range; allowed: a range holding a "
                                  f"whole number of steps of dt = {config.dt:g} s")
            if ring is not None and last > ring:
                raise ConfigError(f"sensing_delay = {low:g}:{high:g} is out of range; allowed: HIGH <= "
                                  f"max_sensing_delay x dt = {ring} x {config.dt:g} s (the ring the state keeps)")
    return config


def delay_range_steps(low: float, high: float, dt: float) -> tuple[int, int]:
    """``(first, last)``: the whole steps of ``dt`` inside the delay range [low, high] s (first > last: none)."""
    return int(np.ceil(low / dt - 1e-6)), int(np.floor(high / dt + 1e-6))


def _shown(value):
    arr = np.asarray(value, np.float64)
    return f"{arr.item():g}" if arr.size == 1 else str(arr.tolist())


def default_params(scenario: str, groups: int) -> EnvParams:
    """Table 1 defaults with the field of the scenario: 100 x 100 for a group, 58.3 m a zone for a swarm."""
    return EnvParams(**scenario_defaults(scenario, groups))


SCENARIO_FIELDS = {scenario: tuple(scenario_defaults(scenario, SWARM_GROUPS)) for scenario in SCENARIOS}
"""EnvParams fields whose value follows the scenario: a swarm's field is ZONE_LENGTH a group."""


def world_for_scenario(overrides: dict[str, Any], scenario: str, warn=None) -> dict[str, Any]:
    """``overrides`` (EnvParams fields by name, e.g. a checkpoint's world) as they apply to ``scenario``: a field
    that follows the scenario (the swarm's field_length) keeps that scenario's default; ``warn(message)`` says so."""
    kept = SCENARIO_FIELDS.get(scenario, ())
    dropped = sorted(set(overrides) & set(kept))
    if dropped and warn is not None:
        warn(f"{', '.join(f'{n} = {overrides[n]:g}' for n in dropped)} does not apply to the {scenario}: "
             f"it keeps the {scenario}'s own {', '.join(dropped)}")
    return {name: value for name, value in overrides.items() if name not in kept}


def apply_overrides(params: EnvParams, config: EnvConfig, overrides: dict[str, Any]) -> tuple[EnvParams, EnvConfig]:
    """Set fields of ``params`` or the static ``dt``/``t_max``/``max_sensing_delay`` of ``config`` by name; a sensing
    field given as a range ``LOW:HIGH`` (:func:`world_value`) goes to ``config.sensing_ranges`` instead."""
    traced, static = {}, {}
    ranges = {name: (low, high) for name, low, high in config.sensing_ranges}
    known = param_names()
    for name, value in overrides.items():
        if name in STATIC_FIELDS:
            static[name] = _as_steps(name, value) if name == "max_sensing_delay" else _as_float(name, value)
        elif name in known:
            value = world_value(name, value)
            ranges.pop(name, None)
            if isinstance(value, tuple):
                ranges[name] = value
            else:
                traced[name] = value
        else:
            raise ConfigError(
                f"parameter {name!r} is not known; allowed: {', '.join(sorted(known + list(STATIC_FIELDS)))}"
            )
    static["sensing_ranges"] = tuple((name, *ranges[name]) for name in sorted(ranges))
    return params.replace(**traced), dataclasses.replace(config, **static)


def value_text(value) -> str:
    """A world's value as ``--param`` writes it: ``0.45``, or a range ``0:0.6``."""
    return f"{value[0]:g}:{value[1]:g}" if isinstance(value, (tuple, list)) else f"{float(value):g}"


def is_range(value: Any) -> bool:
    """Whether ``value`` is written as a range: ``LOW:HIGH`` text, or a pair (a list or tuple)."""
    return (isinstance(value, str) and ":" in value) or isinstance(value, (tuple, list))


def world_value(name: str, value: Any, label: str | None = None):
    """A value of the world's field ``name`` as given: a float, or for a field of :data:`RANGED_FIELDS` a range
    (``'LOW:HIGH'`` text, or a pair) as ``(low, high)``; ``LOW == HIGH`` is that plain value. Errors name it
    ``label`` (default ``name``, e.g. ``env.sensing_delay``)."""
    label = label or name
    if not is_range(value):
        return _as_float(label, value)
    if name not in RANGED_FIELDS:
        raise ConfigError(f"{label} = {value!r} is a range; allowed: a number (a range LOW:HIGH only for "
                          f"{', '.join(RANGED_FIELDS)})")
    low, high = parse_range(label, value if isinstance(value, str) else ":".join(str(v) for v in value))
    return low if low == high else (low, high)


def _as_steps(name: str, value: Any) -> int:
    number = _as_float(name, value)
    if number != round(number):
        raise ConfigError(f"{name} = {value!r} is out of range; allowed: a whole number of steps")
    return int(round(number))


def _as_float(name: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {value!r} is not a number") from None


def batch_axes(params: EnvParams, *names: str) -> EnvParams:
    """``in_axes`` for ``vmap`` over the named fields of ``params`` (0) with the rest shared (None).

    ``jax.vmap(f, in_axes=(None, batch_axes(params, "enemy_max_accel")))(key, params)``.
    """
    unknown = set(names) - set(param_names())
    if unknown:
        raise ConfigError(f"cannot batch over unknown parameters {sorted(unknown)}; allowed: {', '.join(param_names())}")
    return params.replace(**{f: (0 if f in names else None) for f in param_names()})
