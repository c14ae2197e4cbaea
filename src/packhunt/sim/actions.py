"""The action spaces of §3.3.1 and §4.2: each action id maps to a control input ``a_i``.

Bio-inspired (9, in the paper's order): approach (eq 21), watch clockwise (eqs 22-25), watch
counter-clockwise (eq 26), attack (eqs 27, 29), retreat (eqs 28, 29), separation (eqs 30-31),
alignment (eqs 32-33), cohesion (eqs 34-35), void (0). Original (5): up, down, left, right at
``max_accel``, void.

Frame: x right, y up. ``e_r`` is the unit vector from our UAV to the enemy, ``R(theta)`` the
counter-clockwise rotation; ``R(theta) a_max e_r`` is the clockwise watch (the UAV circles the
enemy clockwise), ``R(-theta) a_max e_r`` the counter-clockwise one. Separation, alignment and
cohesion use the other three members of the UAV's own group of 4.
"""

import jax.numpy as jnp

from packhunt.geometry import EPS, norm, unit
from packhunt.params import UAVS_PER_GROUP

BIO_ACTIONS = (
    "approach",
    "watch_cw",
    "watch_ccw",
    "attack",
    "retreat",
    "separation",
    "alignment",
    "cohesion",
    "void",
)
ORIGINAL_ACTIONS = ("up", "down", "left", "right", "void")
ACTION_NAMES = {"bio": BIO_ACTIONS, "original": ORIGINAL_ACTIONS}


def approach(uav_pos, enemy_pos, max_accel):
    """Eq. (21): full thrust toward the enemy. ``[k, 2]``."""
    return max_accel * unit(enemy_pos - uav_pos)


def watch_both(uav_pos, uav_vel, enemy_pos, enemy_vel, max_accel):
    """Eqs. (22)-(26) for both senses at once: ``(clockwise, counter_clockwise)``, each ``[k, 2]``.

    Circle the enemy, tilting inward just enough to hold the turn. ``R(+-theta) a_max e_r`` with
    ``cos(theta) = a_r / a_max`` is ``a_max (cos(theta) e_r +- sin(theta) e_perp)``, ``e_perp = R(pi/2) e_r``;
    with the ratio clipped to 1, ``a_r >= a_max`` gives the pure radial push of eq. (25).
    """
    offset = enemy_pos - uav_pos
    e_r = unit(offset)
    e_perp = jnp.stack([-e_r[..., 1], e_r[..., 0]], axis=-1)  # R(pi/2) e_r: the clockwise tangent
    v_t = jnp.sum((uav_vel - enemy_vel) * e_perp, axis=-1)  # eq. (22); -v_t for the other sense
    a_r = v_t**2 / jnp.maximum(norm(offset), EPS)  # eq. (23), the same for both senses
    cos_theta = jnp.clip(a_r / max_accel, 0.0, 1.0)[..., None]  # eq. (24)
    sin_theta = jnp.sqrt(1.0 - cos_theta**2)
    radial, tangential = max_accel * cos_theta * e_r, max_accel * sin_theta * e_perp
    return radial + tangential, radial - tangential  # eq. (25), eq. (26)


def watch(uav_pos, uav_vel, enemy_pos, enemy_vel, max_accel, clockwise: bool):
    """Eq. (25) (``clockwise``) or eq. (26). ``[k, 2]``."""
    cw, ccw = watch_both(uav_pos, uav_vel, enemy_pos, enemy_vel, max_accel)
    return cw if clockwise else ccw


def predicted_enemy(uav_pos, enemy_pos, enemy_vel, lambda_p):
    """Eq. (29): p' = p_enemy + lambda_p |p_i - p_enemy| v_enemy. ``[k, 2]``."""
    return enemy_pos + lambda_p * norm(uav_pos - enemy_pos)[..., None] * enemy_vel


def attack(uav_pos, enemy_pos, enemy_vel, max_accel, lambda_p):
    """Eq. (27): full thrust toward the predicted enemy position. ``[k, 2]``."""
    return max_accel * unit(predicted_enemy(uav_pos, enemy_pos, enemy_vel, lambda_p) - uav_pos)


def retreat(uav_pos, enemy_pos, enemy_vel, max_accel, lambda_p):
    """Eq. (28): full thrust away from the predicted enemy position. ``[k, 2]``."""
    return -attack(uav_pos, enemy_pos, enemy_vel, max_accel, lambda_p)


def _by_group(x):
    return x.reshape(-1, UAVS_PER_GROUP, x.shape[-1])


def separation(uav_pos, max_accel):
    """Eqs. (30)-(31): push away from the group's others, weighted by inverse distance. ``[k, 2]``.

    The weights sum to ``max_accel``; distances are floored at 1e-9, and a coincident pair adds
    nothing (its difference is the zero vector).
    """
    pos = _by_group(uav_pos)  # [G, 4, 2]
    # The three others of each UAV by rolling the group axis: no 4x4 grid, no masked diagonal.
    diff = jnp.stack([pos - jnp.roll(pos, s, axis=1) for s in range(1, UAVS_PER_GROUP)])  # p_i - p_j
    dist = jnp.maximum(norm(diff), EPS)  # [3, G, 4]
    inv_sum = jnp.sum(1.0 / dist, axis=0)
    # w_j unit(p_i - p_j) = a_max (1/d_j) / sum(1/d) * diff / d_j   (eqs. 30-31)
    push = jnp.sum(diff / (dist**2)[..., None], axis=0)
    return (max_accel * push / inv_sum[..., None]).reshape(uav_pos.shape)


def _mean_of_others(x):
    grouped = _by_group(x)
    return ((jnp.sum(grouped, axis=1, keepdims=True) - grouped) / (UAVS_PER_GROUP - 1)).reshape(x.shape)


def alignment(uav_vel, max_accel):
    """Eqs. (32)-(33): thrust along the mean velocity of the group's others. ``[k, 2]``."""
    return max_accel * unit(_mean_of_others(uav_vel))


def cohesion(uav_pos, max_accel):
    """Eqs. (34)-(35): thrust toward the mean position of the group's others. ``[k, 2]``."""
    return max_accel * unit(_mean_of_others(uav_pos) - uav_pos)


def separation_from(uav_pos, mate_pos, max_accel):
    """Eqs. (30)-(31) from each UAV's sensed mates ``mate_pos [k, 3, 2]``: the push of :func:`separation`. ``[k, 2]``."""
    diff = uav_pos[:, None, :] - mate_pos  # p_i - p_j
    dist = jnp.maximum(norm(diff), EPS)  # [k, 3]
    push = jnp.sum(diff / (dist**2)[..., None], axis=1)
    return max_accel * push / jnp.sum(1.0 / dist, axis=1)[..., None]


def alignment_from(mate_vel, max_accel):
    """Eqs. (32)-(33) from each UAV's sensed mates' velocities ``[k, 3, 2]``. ``[k, 2]``."""
    return max_accel * unit(jnp.mean(mate_vel, axis=1))


def cohesion_from(uav_pos, mate_pos, max_accel):
    """Eqs. (34)-(35) from each UAV's sensed mates ``[k, 3, 2]``. ``[k, 2]``."""
    return max_accel * unit(jnp.mean(mate_pos, axis=1) - uav_pos)


def bio_controls(uav_pos, uav_vel, enemy_pos, enemy_vel, params, sensed=None):
    """The control of every bio-inspired action for every UAV: ``[k, 9, 2]`` in BIO_ACTIONS order. With ``sensed``
    (:class:`packhunt.sim.sensing.Sensed`) each UAV acts on what it senses of the enemy and of its mates, and
    ``enemy_pos``, ``enemy_vel`` are not read."""
    a_max = params.max_accel
    if sensed is not None:
        enemy_pos, enemy_vel = sensed.enemy_pos, sensed.enemy_vel  # [k, 2]: each UAV's own
        among_us = (separation_from(uav_pos, sensed.mate_pos, a_max), alignment_from(sensed.mate_vel, a_max),
                    cohesion_from(uav_pos, sensed.mate_pos, a_max))
    else:
        among_us = (separation(uav_pos, a_max), alignment(uav_vel, a_max), cohesion(uav_pos, a_max))
    watch_cw, watch_ccw = watch_both(uav_pos, uav_vel, enemy_pos, enemy_vel, a_max)
    return jnp.stack(
        [
            approach(uav_pos, enemy_pos, a_max),
            watch_cw,
            watch_ccw,
            attack(uav_pos, enemy_pos, enemy_vel, a_max, params.lambda_p),
            retreat(uav_pos, enemy_pos, enemy_vel, a_max, params.lambda_p),
            *among_us,
            jnp.zeros_like(uav_pos),
        ],
        axis=1,
    )


_ORIGINAL_DIRECTIONS = jnp.array([[0.0, 1.0], [0.0, -1.0], [-1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])


def original_controls(n_uavs, params):
    """The control of every original action: ``[k, 5, 2]`` (up, down, left, right, void)."""
    return jnp.broadcast_to(params.max_accel * _ORIGINAL_DIRECTIONS, (n_uavs, 5, 2))


def controls(action_space: str, actions, uav_pos, uav_vel, enemy_pos, enemy_vel, params, sensed=None):
    """The control input of each UAV's chosen action (on what it senses, with ``sensed``). ``actions``: int ``[k]``;
    returns ``[k, 2]``."""
    if action_space == "bio":
        table = bio_controls(uav_pos, uav_vel, enemy_pos, enemy_vel, params, sensed)
    else:
        table = original_controls(uav_pos.shape[0], params)
    # Ids outside the space are clamped to it (an index can't be checked inside jit).
    actions = jnp.clip(jnp.asarray(actions, jnp.int32), 0, table.shape[1] - 1)
    return jnp.take_along_axis(table, actions[:, None, None], axis=1)[:, 0, :]
