"""Small vector helpers shared by the dynamics, the enemy, the actions and the swarm controller."""

import jax.numpy as jnp

EPS = 1e-9


def norm(x):
    """Euclidean norm over the last axis."""
    return jnp.sqrt(jnp.sum(x * x, axis=-1))


def unit(x):
    """``x / |x|`` over the last axis; the zero vector where ``|x| <= 1e-9`` (never NaN or inf)."""
    n = norm(x)[..., None]
    safe = jnp.where(n > EPS, n, 1.0)
    return jnp.where(n > EPS, x / safe, 0.0)


def clip_norm(x, max_norm):
    """Scale ``x`` down to ``|x| <= max_norm`` over the last axis (eqs 5, 6, 8, 9, 11)."""
    n = norm(x)[..., None]
    scale = jnp.where(n > max_norm, max_norm / jnp.where(n > EPS, n, 1.0), 1.0)
    return x * scale

