"""The environment's state."""

from typing import Any

import jax.numpy as jnp
from flax import struct


@struct.dataclass
class EnvState:
    """State of one episode. ``k`` = number of our UAVs (4 per group), ``G`` = number of groups.

    uav_pos, uav_vel: ``[k, 2]`` positions [m] and velocities [m/s] of our UAVs, group-major
        (UAVs ``4g .. 4g+3`` form group ``g``; within a group, index 0 starts lowest).
    enemy_pos, enemy_vel: ``[2]``.
    base: ``[2]`` our base, fixed during the episode.
    step: ``[]`` int32, steps taken; time is ``step * dt``.
    pd_prev_error: ``[G]`` the distance error e of eq. (19) at each group's last step.
    was_backup: ``[G]`` bool, whether each group was a backup group at its last step (eq. 20's D term).
    outcome: ``[]`` int32 :class:`~packhunt.sim.outcome.Outcome` of the last step.
    sensing: what each UAV senses (:class:`~packhunt.sim.sensing.SensingState`) in an env that senses; None (no
        leaves) in the paper's world.
    """

    uav_pos: jnp.ndarray
    uav_vel: jnp.ndarray
    enemy_pos: jnp.ndarray
    enemy_vel: jnp.ndarray
    base: jnp.ndarray
    step: jnp.ndarray
    pd_prev_error: jnp.ndarray
    was_backup: jnp.ndarray
    outcome: jnp.ndarray
    sensing: Any = None


def make_state(uav_pos, uav_vel, enemy_pos, enemy_vel, base) -> EnvState:
    """A state at t = 0 from bodies given as arrays (no group has been a backup yet)."""
    uav_pos = jnp.asarray(uav_pos, jnp.float32)
    n_groups = uav_pos.shape[0] // 4
    return EnvState(
        uav_pos=uav_pos,
        uav_vel=jnp.asarray(uav_vel, jnp.float32),
        enemy_pos=jnp.asarray(enemy_pos, jnp.float32),
        enemy_vel=jnp.asarray(enemy_vel, jnp.float32),
        base=jnp.asarray(base, jnp.float32),
        step=jnp.zeros((), jnp.int32),
        pd_prev_error=jnp.zeros(n_groups, jnp.float32),
        was_backup=jnp.zeros(n_groups, bool),
        outcome=jnp.zeros((), jnp.int32),
    )
