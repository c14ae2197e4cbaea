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



# The compare-exchange pairs of the optimal sorting network of 4 (5 comparators). XLA's CPU sort runs a comparator
# call per element and costs more than the rest of the reward at 256 worlds; min/max give the same values.
_SORT4_PAIRS = ((0, 1), (2, 3), (0, 2), (1, 3), (1, 2))


def sort4(x):
    """``x`` sorted ascending over its last axis of size 4, equal to ``jnp.sort`` for values that are not NaN."""
    if x.shape[-1] != 4:
        raise ValueError(f"sort4 sorts a last axis of size 4, got shape {x.shape}")
    v = [x[..., i] for i in range(4)]
    for i, j in _SORT4_PAIRS:
        v[i], v[j] = jnp.minimum(v[i], v[j]), jnp.maximum(v[i], v[j])
    return jnp.stack(v, axis=-1)
