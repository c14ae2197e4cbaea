"""``NAME=VALUE`` assignments as a command line gives them (``--param lambda_p=0.25``), and ``LOW:HIGH`` ranges of
values: the one reader of both for the CLI and the benchmarks. It reads text only: what a name means and what its
value may be is the caller's (:func:`packhunt.params.apply_overrides`,
:func:`packhunt.train.config.training_overrides`).

Plain Python, no jax: a parser can read its ``--param`` items before anything heavy loads.

    parse_assignments(["lambda_p=0.25", "dt = 0.1"])    # {'lambda_p': '0.25', 'dt': '0.1'}
    parse_range("enemy_max_accel", "0.45:1.0")        # (0.45, 1.0)
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from packhunt.choices import ConfigError


def parse_assignments(items: Iterable[str] | None, flag: str = "--param") -> dict[str, str]:
    """``{name: value}`` of ``NAME=VALUE`` items in order, name and value stripped (a later item of a name wins; the
    value may hold ``=`` and may be empty); :class:`ConfigError` naming ``flag`` for an item without ``=`` or a name."""
    assignments = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"{flag} {item!r} is malformed; expected NAME=VALUE, e.g. lambda_p=0.25")
        assignments[name.strip()] = value.strip()
    return assignments


def parse_range(name: str, text: str) -> tuple[float, float]:
    """``(low, high)`` of ``LOW:HIGH`` text, two finite numbers with ``LOW <= HIGH`` (``0.45:0.45`` is one value);
    :class:`ConfigError` naming the field ``name`` otherwise."""
    parts = str(text).split(":")
    try:
        low, high = (float(part) for part in parts)
    except ValueError:
        raise ConfigError(f"{name} = {text!r} is malformed; expected LOW:HIGH, two numbers, e.g. 0.45:1.0") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ConfigError(f"{name} = {text!r} is out of range; allowed: LOW:HIGH, finite numbers with LOW <= HIGH")
    return low, high
