"""Building an env: ``env, params = make("group" | "swarm", groups=G, action_space="bio" | "original", **overrides)``,
every field checked before anything is compiled, and whether it senses (:func:`sensing_config`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from packhunt.core.env import PackHuntEnv
from packhunt.params import (SENSING_SWITCHES, ConfigError, EnvConfig, EnvParams, apply_overrides, check_sensing,
                             default_groups, default_params, delay_range_steps, validate_params)


def make(
    scenario: str = "group",
    groups: int | None = None,
    action_space: str = "bio",
    dt: float = 0.2,
    t_max: float = 500.0,
    grouping: bool = True,
    sensing: bool | None = None,
    **overrides,
) -> tuple[PackHuntEnv, EnvParams]:
    """The environment and its default parameters, checked before anything is compiled.

    ``overrides`` set :class:`EnvParams` fields by name (e.g. ``enemy_max_accel=0.6``), and the static
    ``max_sensing_delay``; ``grouping=False`` lets every UAV of a swarm act on its policy (no backups). ``sensing``:
    whether our UAVs act on what they sense (None: where any of ``sensing_delay``, ``position_noise``,
    ``velocity_noise``, ``message_loss``, the estimator's ``position_filter`` and ``velocity_filter`` or
    ``max_sensing_delay`` is given non-zero; True to sweep them from 0).
    """
    if groups is None:
        groups = default_groups(scenario)
    config = EnvConfig(scenario=scenario, groups=groups, action_space=action_space, grouping=grouping).validate()
    params, config = apply_overrides(default_params(scenario, groups), config, {"dt": dt, "t_max": t_max, **overrides})
    if scenario == "swarm" and float(params.pursuit_prob) != 0.0:
        raise ConfigError(f"pursuit_prob = {float(params.pursuit_prob):g} is out of range for the swarm; allowed: 0 "
                          "(the pursuit layout is for one group)")
    params = validate_params(params)
    config = sensing_config(config, params, sensing).validate()
    return PackHuntEnv(config), check_sensing(params, config)


def sensing_config(config: EnvConfig, params: EnvParams, sensing: bool | None = None) -> EnvConfig:
    """``config`` with ``sensing`` on where asked, or (None) where any sensing field of ``params`` is non-zero, a
    range is given or a ring is asked for; its ``max_sensing_delay`` at least the delay of ``params`` and of a delay
    range's top (in steps) unless given."""
    delay = int(np.round(np.max(np.asarray(params.sensing_delay, np.float64)) / config.dt)) if config.dt > 0 else 0
    for name, low, high in config.sensing_ranges:
        if name == "sensing_delay":
            delay = max(delay, delay_range_steps(low, high, config.dt)[1])
    given = bool(config.sensing_ranges) or any(np.any(np.asarray(getattr(params, n)) != 0) for n in SENSING_SWITCHES)
    on = (given or config.max_sensing_delay > 0) if sensing is None else bool(sensing)
    return dataclasses.replace(config, sensing=on, max_sensing_delay=config.max_sensing_delay or (delay if on else 0))


__all__ = ["make", "sensing_config"]
