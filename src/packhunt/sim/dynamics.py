"""Point-mass dynamics with linear drag (eqs 4-9) and the rectangular arena."""

import jax.numpy as jnp

from packhunt.geometry import clip_norm


def integrate(pos, vel, accel, max_accel, drag, dt):
    """One semi-implicit Euler step of eqs (4)/(7) under the limits of eqs (5)-(6)/(8)-(9).

    ``pos``, ``vel``, ``accel``: ``[..., 2]``. The control is clipped to ``max_accel``, then
    ``v += (a - drag * v) dt``, ``|v|`` clipped to ``max_accel / drag``, then ``p += v dt``.
    Returns ``(pos, vel, accel_applied)``.
    """
    accel = clip_norm(accel, max_accel)  # eq. (5)/(8)
    vel = vel + (accel - drag * vel) * dt  # eq. (4)/(7)
    vel = clip_norm(vel, max_accel / drag)  # eq. (6)/(9)
    pos = pos + vel * dt
    return pos, vel, accel


def clamp_to_field(pos, vel, field_length, field_width):
    """Keep bodies inside ``[0, L] x [0, W]``; the outward velocity component at a wall becomes 0."""
    low = jnp.zeros(2, pos.dtype)
    high = jnp.stack([jnp.asarray(field_length, pos.dtype), jnp.asarray(field_width, pos.dtype)])
    out_low = (pos <= low) & (vel < 0)
    out_high = (pos >= high) & (vel > 0)
    vel = jnp.where(out_low | out_high, 0.0, vel)
    return jnp.clip(pos, low, high), vel
