"""The mission's outcome (eqs 1-3), checked on the state after each step.

Every outcome is a code of :class:`Outcome` (``packhunt.Outcome``): the core's ``state.outcome`` and ``info``, the
wrappers' infos, the trainer's and eval's counts. Where a string appears it is :func:`outcome_name`'s.
"""

import enum

import jax.numpy as jnp

from packhunt.geometry import norm

UAVS_TO_INTERCEPT = 4


class Outcome(enum.IntEnum):
    """An episode's outcome as an integer code: RUNNING 0, SUCCESS 1, EXPOSED 2, TIMEOUT 3.

    A member equals its code (``Outcome.SUCCESS == 1``) and also its name in lower case (``== "success"``, the
    string PettingZoo's ``infos[agent]["outcome"]`` held before, decision E7); ``Outcome("success")`` is
    ``Outcome.SUCCESS``. It hashes, prints and serialises as its code, so a set or dict key of names does not match
    it: for those take :func:`outcome_name` (the infos' ``outcome_name``).
    """

    RUNNING = 0
    SUCCESS = 1
    EXPOSED = 2
    TIMEOUT = 3

    def __eq__(self, other):
        if isinstance(other, str):
            return other == self.name.lower()
        return int.__eq__(self, other)

    def __ne__(self, other):
        equal = self.__eq__(other)
        return equal if equal is NotImplemented else not equal

    __hash__ = int.__hash__

    @classmethod
    def _missing_(cls, value):
        """``Outcome("success")``: a member from its name in lower case."""
        return next((member for member in cls if isinstance(value, str) and member.name.lower() == value), None)


def outcome_name(code) -> str:
    """The name of an outcome code (an :class:`Outcome`, an int or a 0-d array): ``"running"``, ``"success"``,
    ``"exposed"`` or ``"timeout"``; ValueError for another code."""
    return Outcome(int(code)).name.lower()


OUTCOME_NAMES = {o.value: outcome_name(o) for o in Outcome}
# One letter per ended episode, as a run's episodes.csv stores them (train/metrics.py).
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
