"""How a program runs the seeds of a run: ``vmap`` (one batched program) or ``lax.map`` (one seed after another
inside the program). Both give every seed its own slice; they differ in speed and in float rounding only."""

from __future__ import annotations

import jax

SEED_AXES = ("vmap", "map")


def over_seeds(fn, axis: str):
    """``fn`` of one seed's pytrees as a function of pytrees with a leading seed axis, by ``axis`` ('vmap' or
    'map'). With 'map' each seed runs the one-seed program, so seed s of a run is bit for bit the one-seed 'map' run
    of seed s; 'vmap' batches the seeds' matrix products, which round differently."""
    if axis == "vmap":
        return jax.vmap(fn)
    if axis == "map":
        return lambda *trees: jax.lax.map(lambda args: fn(*args), trees)
    raise ValueError(f"seed axis {axis!r}; allowed: {', '.join(SEED_AXES)}")
