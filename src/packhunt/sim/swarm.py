"""The grouping mechanism of §3.2: zones, attack and backup roles, the backup groups' PD controller.

The field is split into ``G`` equal zones along x (zone 0 holds the base on the left). The group
whose zone holds the enemy's x is the attack group and follows its policy; every other group is
a backup group that slides along x = const toward the base-enemy line (eqs 17-20). Zones do not
confine UAVs.
"""

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.geometry import EPS, clip_norm, norm, unit
from packhunt.params import UAVS_PER_GROUP


def zone_edges(field_length, n_groups: int):
    """The inner zone edges ``L * (g / G)``, g = 1..G-1, as float32 products. ``[G-1]``."""
    fractions = np.arange(1, n_groups, dtype=np.float32) / np.float32(n_groups)
    return jnp.asarray(field_length, jnp.float32) * fractions


def attack_group(enemy_x, field_length, n_groups: int):
    """Index of the zone holding ``enemy_x``: zone g is ``[edge_g, edge_{g+1})`` with the float32 edges
    of :func:`zone_edges`, clamped to the field.

    Counting the edges at or below x (rather than ``floor(x / (L/G))``, whose division XLA may
    rewrite) gives the same zone under ``jit``, ``vmap`` and op-by-op execution.
    """
    edges = zone_edges(field_length, n_groups)
    return jnp.sum(jnp.asarray(enemy_x)[..., None] >= edges, axis=-1).astype(jnp.int32)


def attack_first(enemy_x, field_length, n_groups: int):
    """The swarm index of the attack group's first UAV (its UAVs are ``first .. first + 3``): ``[]`` int32."""
    return attack_group(enemy_x, field_length, n_groups) * UAVS_PER_GROUP


def roles(enemy_x, field_length, n_groups: int, grouping=True):
    """The attack group and the backup mask: ``(attacker [], group_is_backup [G], uav_is_backup [4G])``.

    Every group but the attacker is a backup; without grouping (``grouping`` False, the direct-MAPPO
    ablation) no group is. This is the one place the roles are computed: the env, the PettingZoo
    wrapper, the learned policies and the animation all call it.
    """
    attacker = attack_group(enemy_x, field_length, n_groups)
    group_is_backup = (jnp.arange(n_groups) != attacker[..., None]) & grouping
    return attacker, group_is_backup, jnp.repeat(group_is_backup, UAVS_PER_GROUP, axis=-1)


def group_rows(x, first):
    """The four rows ``first .. first + 3`` of ``x [k, ...]`` (one group; ``first`` may be traced): ``[4, ...]``."""
    return jax.lax.dynamic_slice_in_dim(x, first, UAVS_PER_GROUP)


def group_centers(uav_pos):
    """Formation centre p_c of each group. ``[G, 2]``."""
    return jnp.mean(uav_pos.reshape(-1, UAVS_PER_GROUP, 2), axis=1)


def backup_target(center, base, enemy_pos, field_width):
    """Eqs. (17)-(18): the point of the base-enemy line at the group's own x. ``[G, 2]``.

    ``enemy_pos`` is ``[2]``, or ``[G, 2]`` where each group places its line on the enemy as it senses it. If the
    enemy is at the base's x (``|x_e - x_b| <= 1e-9``) the group keeps its y; the target's y is clamped into the
    field.
    """
    dx = enemy_pos[..., 0] - base[0]
    safe_dx = jnp.where(jnp.abs(dx) > EPS, dx, 1.0)
    on_line = base[1] + (enemy_pos[..., 1] - base[1]) / safe_dx * (center[:, 0] - base[0])  # eq. (18)
    y = jnp.clip(jnp.where(jnp.abs(dx) > EPS, on_line, center[:, 1]), 0.0, field_width)
    return jnp.stack([center[:, 0], y], axis=-1)  # eq. (17): x_c^e = x_c


def pd_control(center, target, prev_error, was_backup, kp, kd, max_accel, sample_time):
    """Eqs. (19)-(20): one acceleration per group toward its target. Returns ``([G, 2], error [G])``.

    ``e = |p_c^e - p_c|``; the scalar ``kp e + kd (e - e_prev) / T_s`` keeps its sign (negative
    brakes while the error closes fast) and the vector is clipped to ``max_accel``. The D term is
    0 on a group's first backup step (``was_backup`` false).
    """
    offset = target - center
    error = norm(offset)  # eq. (19)
    rate = jnp.where(was_backup, (error - prev_error) / sample_time, 0.0)
    gain = kp * error + kd * rate  # eq. (20)
    return clip_norm(gain[:, None] * unit(offset), max_accel), error
