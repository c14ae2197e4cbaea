"""What our UAVs sense of the enemy and of each other: the world the paper assumed away (§5: "the UAV can obtain
information about other UAVs without delay").

Four traced fields of :class:`~packhunt.params.EnvParams`, each 0 in the paper's setting, corrupt what a UAV
senses, in this order (decision W8):

1. **delay** (``sensing_delay`` [s], a whole number ``d`` of steps of dt): the enemy's and the mates' bodies as they
   were ``d`` steps ago. The state keeps the last ``max_sensing_delay`` worlds (a static ring, :class:`Past`).
2. **loss** (``message_loss``, a probability per step and mate): a mate's message does not arrive, and the UAV keeps
   the last one it received.
3. **noise** (``position_noise`` [m], ``velocity_noise`` [m/s]): zero-mean Gaussian noise, drawn each step from the
   step's key, on every position and velocity a UAV senses of the enemy and of its mates.

4. **estimate** (``position_filter``, ``velocity_filter`` [s], tau_p and tau_v; decision W14): our side's, not the
   world's. Each UAV's estimate of every body it senses moves ahead at its estimated velocity for dt, then a share
   ``dt / (tau + dt)`` of the way to the new reading (:func:`estimate`); at tau = 0 the estimate is the reading.

A UAV knows its own body and the base exactly. Everything here is per UAV: ``k`` UAVs, each with the three other
members of its group, in ascending index order (eq. 40's order, :func:`packhunt.sim.observe.mates_of`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from packhunt.params import UAVS_PER_GROUP, delay_range_steps
from packhunt.sim.observe import mates_of

MATES = UAVS_PER_GROUP - 1
NOISE_STREAM = 0x5E45  # folded into the step's key: the sensing draws never touch the keys the world already uses
RANGE_STREAM = 0x5E46  # folded into the reset's key: an episode's draw of its ranged sensing fields


@struct.dataclass
class Sensed:
    """What every UAV senses at one step: ``enemy_pos``, ``enemy_vel`` ``[k, 2]``; ``mate_pos``, ``mate_vel``
    ``[k, 3, 2]`` (its group's three others)."""

    enemy_pos: jnp.ndarray
    enemy_vel: jnp.ndarray
    mate_pos: jnp.ndarray
    mate_vel: jnp.ndarray


@struct.dataclass
class Past:
    """The last ``D`` worlds' bodies, newest first: ``uav_pos``, ``uav_vel`` ``[D, k, 2]``, ``enemy_pos``,
    ``enemy_vel`` ``[D, 2]``; entry ``j`` is the world ``j + 1`` steps before the current one."""

    uav_pos: jnp.ndarray
    uav_vel: jnp.ndarray
    enemy_pos: jnp.ndarray
    enemy_vel: jnp.ndarray


@struct.dataclass
class SensingState:
    """``past``: the ring of :class:`Past` worlds (None without one, ``max_sensing_delay = 0``); ``received``: the last
    message each UAV received from each mate, ``(pos, vel)`` ``[k, 3, 2]`` each (delayed, noise-free); ``sensed``:
    what each UAV senses now (:class:`Sensed`: its estimate, with the filters), which its observation and its
    action's control read; ``drawn``: the episode's own values of the ranged sensing fields, ``{name: []}`` (None
    without ranges, :func:`draw`)."""

    past: Past | None
    received_pos: jnp.ndarray
    received_vel: jnp.ndarray
    sensed: Sensed
    drawn: dict | None = None


def delay_steps(params, dt: float):
    """``sensing_delay`` in steps of ``dt`` (traced, int32; the host checks that it is whole)."""
    return jnp.round(jnp.asarray(params.sensing_delay, jnp.float32) / dt).astype(jnp.int32)


def draw(key, ranges, dt: float) -> dict:
    """An episode's values of the ranged sensing fields (``EnvConfig.sensing_ranges``, ``((name, low, high), ...)``),
    each uniform on [low, high] from its own fold of ``key``; ``sensing_delay`` a whole number of steps of ``dt``, each
    of those inside the range equally likely (the host checked that one is and that none passes the ring)."""
    out = {}
    for i, (name, low, high) in enumerate(ranges):
        k = jax.random.fold_in(key, i)
        if name == "sensing_delay":
            first, last = delay_range_steps(low, high, dt)
            out[name] = jax.random.randint(k, (), first, last + 1).astype(jnp.float32) * jnp.float32(dt)
        else:
            out[name] = jax.random.uniform(k, (), jnp.float32, low, high)
    return out


def episode_params(params, drawn: dict | None):
    """``params`` with the episode's drawn sensing fields (``params`` itself without ranges)."""
    return params if not drawn else params.replace(**drawn)


def start(uav_pos, uav_vel, enemy_pos, enemy_vel, key, params, max_delay: int, drawn: dict | None = None
          ) -> SensingState:
    """The sensing at a reset: every past world is the first one (all at rest before it), every message received,
    the first noise drawn from ``key`` (at the episode's ``drawn`` values, where it has ranges)."""
    params = episode_params(params, drawn)
    past = None
    if max_delay:
        repeat = lambda x: jnp.broadcast_to(x, (max_delay,) + x.shape)  # noqa: E731
        past = Past(repeat(uav_pos), repeat(uav_vel), repeat(enemy_pos), repeat(enemy_vel))
    received_pos, received_vel = mates_of(uav_pos), mates_of(uav_vel)
    return SensingState(past, received_pos, received_vel,
                        _noisy(key, enemy_pos, enemy_vel, received_pos, received_vel, params), drawn)


def advance(state: SensingState, before, after, key, params, dt: float) -> SensingState:
    """The sensing after a step of the world from ``before`` to ``after`` (each ``(uav_pos, uav_vel, enemy_pos,
    enemy_vel)``): the ring takes ``before``, the delayed world is read from it, lost messages keep the last ones
    received, and fresh noise is drawn from ``key`` (at the episode's drawn values, where it has ranges)."""
    params = episode_params(params, state.drawn)
    past = state.past
    if past is not None:
        past = jax.tree_util.tree_map(lambda ring, x: jnp.concatenate([x[None], ring[:-1]]), past, Past(*before))
    uav_pos, uav_vel, enemy_pos, enemy_vel = _delayed(after, past, delay_steps(params, dt))
    k_loss, k_noise = jax.random.split(key)
    lost = jax.random.uniform(k_loss, state.received_pos.shape[:2]) < params.message_loss  # [k, 3]
    received_pos = jnp.where(lost[..., None], state.received_pos, mates_of(uav_pos))
    received_vel = jnp.where(lost[..., None], state.received_vel, mates_of(uav_vel))
    reading = _noisy(k_noise, enemy_pos, enemy_vel, received_pos, received_vel, params)
    return SensingState(past, received_pos, received_vel, estimate(state.sensed, reading, params, dt),
                        state.drawn)


def estimate(before: Sensed, reading: Sensed, params, dt: float) -> Sensed:
    """Each UAV's estimate after a step of ``dt``: ``before``'s positions moved ahead at its velocities, then each
    position a share ``alpha_p = dt / (tau_p + dt)`` of the way to ``reading``'s and each velocity ``alpha_v = dt /
    (tau_v + dt)``, as ``(1 - alpha) prior + alpha reading`` (an exponential filter per body whose prediction is the
    estimated velocity; tau_p = ``position_filter``, tau_v = ``velocity_filter``). A tau of 0 gives ``reading`` bit
    for bit (alpha = 1: ``0 * prior + 1 * reading``)."""
    def blend(tau, prior, new):
        alpha = jnp.float32(dt) / (jnp.asarray(tau, jnp.float32) + jnp.float32(dt))
        return (1 - alpha) * prior + alpha * new

    tau_p, tau_v = params.position_filter, params.velocity_filter
    return Sensed(enemy_pos=blend(tau_p, before.enemy_pos + before.enemy_vel * dt, reading.enemy_pos),
                  enemy_vel=blend(tau_v, before.enemy_vel, reading.enemy_vel),
                  mate_pos=blend(tau_p, before.mate_pos + before.mate_vel * dt, reading.mate_pos),
                  mate_vel=blend(tau_v, before.mate_vel, reading.mate_vel))


def _delayed(now, past: Past | None, steps):
    """The bodies ``steps`` steps ago: ``now`` for 0, else entry ``steps - 1`` of the ring."""
    if past is None:
        return now
    every = jax.tree_util.tree_map(lambda x, ring: jnp.concatenate([x[None], ring]), Past(*now), past)
    return tuple(x[steps] for x in (every.uav_pos, every.uav_vel, every.enemy_pos, every.enemy_vel))


def _noisy(key, enemy_pos, enemy_vel, mate_pos, mate_vel, params) -> Sensed:
    """Each UAV's own draw of zero-mean Gaussian noise on what it senses (``[k, 16]`` normals from ``key``)."""
    k = mate_pos.shape[0]
    z = jax.random.normal(key, (k, 4 + 4 * MATES))
    sigma_p, sigma_v = params.position_noise, params.velocity_noise
    return Sensed(enemy_pos=enemy_pos + sigma_p * z[:, 0:2], enemy_vel=enemy_vel + sigma_v * z[:, 2:4],
                  mate_pos=mate_pos + sigma_p * z[:, 4:4 + 2 * MATES].reshape(k, MATES, 2),
                  mate_vel=mate_vel + sigma_v * z[:, 4 + 2 * MATES:].reshape(k, MATES, 2))


def step_key(key, step):
    """The sensing's key of a step: ``key`` (the step's) folded with :data:`NOISE_STREAM` and the step count, so that
    the held steps of one decision, which share a key, draw apart."""
    return jax.random.fold_in(jax.random.fold_in(key, NOISE_STREAM), step)
