"""The mission's outcome (eqs 1-3), checked on the state after each step."""

import enum

import jax.numpy as jnp

from packhunt.geometry import norm

UAVS_TO_INTERCEPT = 4


class Outcome(enum.IntEnum):
    RUNNING = 0
    SUCCESS = 1
    EXPOSED = 2
    TIMEOUT = 3


OUTCOME_NAMES = {o.value: o.name.lower() for o in Outcome}
# One letter per ended episode, as a run's episodes.csv stores them (train/runner.py).
OUTCOME_CODES = {Outcome.SUCCESS.value: "S", Outcome.EXPOSED.value: "E", Outcome.TIMEOUT.value: "T"}


def uavs_in_range(uav_pos, enemy_pos, attack_range):
    """How many of our UAVs hold the enemy within ``attack_range`` (<=, eq. 1)."""
    return jnp.sum(norm(uav_pos - enemy_pos) <= attack_range)


def outcome(uav_pos, enemy_pos, base, step, max_steps, attack_range, detect_range):
    """The outcome code after a step (eqs 1-3); success wins over exposure on the same step.

    ``step`` counts steps taken; the timeout is ``step * dt >= t_max``, i.e. ``step >= max_steps``.
    """
    success = uavs_in_range(uav_pos, enemy_pos, attack_range) >= UAVS_TO_INTERCEPT  # eq. (1)
    exposed = norm(base - enemy_pos) < detect_range  # eq. (2) violated
    timeout = step >= max_steps  # eq. (3)
    return jnp.where(
        success,
        Outcome.SUCCESS,
        jnp.where(exposed, Outcome.EXPOSED, jnp.where(timeout, Outcome.TIMEOUT, Outcome.RUNNING)),
    ).astype(jnp.int32)
