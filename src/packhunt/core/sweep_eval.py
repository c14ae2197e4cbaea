"""Episodes at every row of a table of EnvParams values, one compiled program: the a_max grid generalised to any
fields, several at once (a row sets each of them).

:func:`packhunt.core.evaluate.run_episodes_grid` runs one queue over the values of one field. Here a row of
``cells`` (``{name: [C] values}``, traced arrays, so tables of one shape share a compilation) may set several
fields at once (position noise with velocity noise alongside; every sensing field at its combined setting): the
grid runs over the row's index, carried by the first field's slot, and :class:`CellEnv` replaces that slot and
every other field of ``cells`` by the row's values before the env (and the policy) see the params. Every row plays
the same episodes (common random numbers), each as :func:`~packhunt.core.evaluate.run_episodes` would run it.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from packhunt.core.env import Wrapper
from packhunt.core.evaluate import EpisodeResults, run_episodes_grid
from packhunt.params import ConfigError, param_names


class CellEnv(Wrapper):
    """``env`` whose params carry a row index of ``cells`` in the field ``cells``' first name: its resets and steps
    play that row (:meth:`row`). Made inside the traced function that runs it (``cells`` may hold tracers; its
    identity is ``env``'s alone, so it is never a static argument)."""

    fields = ("env",)

    def __init__(self, env, cells: dict):
        self.env, self.cells = env, {name: jnp.asarray(values, jnp.float32) for name, values in cells.items()}
        self.carrier = next(iter(self.cells))

    def row(self, params):
        """``params`` with every field of ``cells`` at the row its carrier field holds."""
        index = jnp.round(getattr(params, self.carrier)).astype(jnp.int32)
        return params.replace(**{name: values[index] for name, values in self.cells.items()})

    def reset(self, key, params):
        return self.env.reset(key, self.row(params))

    def step(self, key, state, actions, params):
        return self.env.step(key, state, actions, self.row(params))


def check_cells(cells: dict) -> int:
    """The number of rows of ``cells``: known EnvParams fields, one length each, at least one row; a
    :class:`ConfigError` naming the field otherwise."""
    if not cells:
        raise ConfigError("cells = {} is empty; allowed: {EnvParams field: [values]}")
    sizes = {}
    for name, values in cells.items():
        if name not in param_names():
            raise ConfigError(f"cells: {name!r} is not an EnvParams field; allowed: {', '.join(param_names())}")
        sizes[name] = int(np.shape(values)[0]) if np.ndim(values) == 1 else -1
    if len(set(sizes.values())) != 1 or min(sizes.values()) < 1:
        raise ConfigError(f"cells: the fields' values are not one length each ({sizes}); allowed: [C] each, C >= 1")
    return next(iter(sizes.values()))


def run_episodes_cells(env, params, policy, key, n_episodes: int, cells: dict, lanes: int | None = None
                       ) -> EpisodeResults:
    """``n_episodes`` fresh episodes at every row of ``cells`` (``{EnvParams field: [C] values}``) through one queue:
    results ``[C, n]``; jit this (``cells`` may be an argument). ``policy`` takes the row's params, as the env does."""
    rows = check_cells(cells)
    cell_env = CellEnv(env, cells)

    def row_policy(key, state, p):
        return policy(key, state, cell_env.row(p))

    return run_episodes_grid(cell_env, params, row_policy, key, n_episodes, cell_env.carrier,
                             jnp.arange(rows, dtype=jnp.float32), lanes)
