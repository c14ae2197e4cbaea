"""The enemy's artificial potential field (eqs 10-13)."""

import jax.numpy as jnp

from packhunt.geometry import clip_norm, norm, unit


def attraction(base, enemy_pos, enemy_max_accel):
    """f of eq. (12): constant-magnitude pull toward our base. ``[2]``."""
    return enemy_max_accel * unit(base - enemy_pos)


def repulsion(uav_pos, enemy_pos, enemy_max_accel, detect_range):
    """g of eq. (13) for every UAV: ``[k, 2]``, a push away from each of our UAVs."""
    offset = uav_pos - enemy_pos
    dist = norm(offset)
    weight = jnp.exp(-((dist / (jnp.sqrt(2.0) * detect_range)) ** 4))
    return -(weight * enemy_max_accel)[..., None] * unit(offset)


def enemy_control(base, enemy_pos, uav_pos, enemy_max_accel, detect_range):
    """a_enemy of eqs. (10)-(11): attraction plus all repulsions, clipped to a_max^enemy. ``[2]``."""
    total = attraction(base, enemy_pos, enemy_max_accel) + jnp.sum(
        repulsion(uav_pos, enemy_pos, enemy_max_accel, detect_range), axis=0
    )  # eq. (10)
    return clip_norm(total, enemy_max_accel)  # eq. (11)
