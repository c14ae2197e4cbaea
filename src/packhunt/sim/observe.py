"""Observations (eqs 36-40) and the critic's global state."""

import jax.numpy as jnp

from packhunt.params import UAVS_PER_GROUP

OBS_SIZE = 12
GLOBAL_STATE_SIZE = 4 * UAVS_PER_GROUP + 7
# For UAV i of a group, the indices of the other three members in ascending order.
_OTHERS = jnp.array([[j for j in range(UAVS_PER_GROUP) if j != i] for i in range(UAVS_PER_GROUP)])


def local_observation(uav_pos, uav_vel, enemy_pos, enemy_vel, base):
    """Eq. (40) for every UAV: ``[k, 12]``, raw metres and m/s.

    Per UAV i: the enemy's relative position (eq 36) and velocity (eq 37), the base's relative
    position (eq 38), then the relative positions of the other three members of its group in
    ascending index order (eq 39).
    """
    enemy_rel = enemy_pos - uav_pos  # eq. (36)
    enemy_vel_rel = enemy_vel - uav_vel  # eq. (37)
    base_rel = base - uav_pos  # eq. (38)
    pos = uav_pos.reshape(-1, UAVS_PER_GROUP, 2)  # [G, 4, 2]
    mates = pos[:, _OTHERS, :] - pos[:, :, None, :]  # eq. (39): [G, 4, 3, 2]
    mates = mates.reshape(uav_pos.shape[0], 2 * (UAVS_PER_GROUP - 1))
    return jnp.concatenate([enemy_rel, enemy_vel_rel, base_rel, mates], axis=-1)


def mates_of(x):
    """``x [k, d]`` of every UAV as each UAV's three group mates, in ascending index order: ``[k, 3, d]``."""
    k, d = x.shape
    return x.reshape(-1, UAVS_PER_GROUP, d)[:, _OTHERS, :].reshape(k, UAVS_PER_GROUP - 1, d)


def sensed_observation(uav_pos, uav_vel, base, sensed):
    """Eq. (40) of what each UAV senses (:class:`packhunt.sim.sensing.Sensed`): its own body and the base exactly, the
    enemy and its mates as sensed. ``[k, 12]``."""
    k = uav_pos.shape[0]
    mates = (sensed.mate_pos - uav_pos[:, None, :]).reshape(k, 2 * (UAVS_PER_GROUP - 1))  # eq. (39), as sensed
    return jnp.concatenate([sensed.enemy_pos - uav_pos, sensed.enemy_vel - uav_vel, base - uav_pos, mates], axis=-1)


def global_state(uav_pos, uav_vel, enemy_pos, enemy_vel, base, time_fraction):
    """The centralised critic's input for each group: ``[G, 23]``.

    Per group: its four positions (8) and velocities (8), the enemy's position (2) and velocity
    (2), the base (2) and t / t_max (1); raw units.
    """
    n_groups = uav_pos.shape[0] // UAVS_PER_GROUP
    shared = jnp.concatenate([enemy_pos, enemy_vel, base, jnp.reshape(time_fraction, (1,))])
    return jnp.concatenate(
        [
            uav_pos.reshape(n_groups, -1),
            uav_vel.reshape(n_groups, -1),
            jnp.broadcast_to(shared, (n_groups, shared.shape[0])),
        ],
        axis=-1,
    )
