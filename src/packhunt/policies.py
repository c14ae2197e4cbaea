"""Scripted policies, the baselines every learned policy is measured against.

A policy is a pure function ``policy(key, state, params) -> actions int32 [k]``.

* ``constant:<name>``: every UAV takes the named action of the env's action space.
* ``random``: every UAV draws an action uniformly.
* ``heuristic`` (bio-inspired space only): hold and close. Each UAV approaches while it is farther
  than ``2 rho_det`` from the enemy; inside that ring it watches (circles the enemy), the UAVs on
  the right of the enemy's line to the base (seen along it) clockwise and those on the left
  counter-clockwise, so the group spreads round the enemy; once all four members of its group are inside the ring, it
  attacks.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from packhunt.actions import ACTION_NAMES, BIO_ACTIONS
from packhunt.geometry import norm
from packhunt.params import UAVS_PER_GROUP, ConfigError

Policy = Callable

APPROACH, WATCH_CW, WATCH_CCW, ATTACK = (BIO_ACTIONS.index(n) for n in ("approach", "watch_cw", "watch_ccw", "attack"))
HOLD_RING = 2.0  # in units of rho_det


def constant(action: int, n_uavs: int) -> Policy:
    def policy(key, state, params):
        return jnp.full((n_uavs,), action, jnp.int32)

    return policy


def uniform_random(n_actions: int, n_uavs: int) -> Policy:
    def policy(key, state, params):
        return jax.random.randint(key, (n_uavs,), 0, n_actions, dtype=jnp.int32)

    return policy


def heuristic(key, state, params):
    """Hold-and-close: approach, spread round the enemy with watch, attack once all four are close."""
    rel = state.uav_pos - state.enemy_pos
    dist = norm(rel)
    ring = HOLD_RING * params.detect_range
    inside = dist <= ring
    group_inside = jnp.repeat(jnp.all(inside.reshape(-1, UAVS_PER_GROUP), axis=1), UAVS_PER_GROUP)
    to_base = state.base - state.enemy_pos
    # Right of the enemy's line to the base (cross < 0, seen along it): circle clockwise.
    cross = to_base[0] * rel[:, 1] - to_base[1] * rel[:, 0]
    watch = jnp.where(cross < 0, WATCH_CW, WATCH_CCW)
    return jnp.where(~inside, APPROACH, jnp.where(group_inside, ATTACK, watch)).astype(jnp.int32)


def policy_names(action_space: str) -> list[str]:
    names = [f"constant:{a}" for a in ACTION_NAMES[action_space]] + ["random"]
    return names + (["heuristic"] if action_space == "bio" else [])


def get_policy(name: str, env) -> Policy:
    """The scripted policy called ``name`` for ``env``; :class:`ConfigError` if there is none."""
    space = env.config.action_space
    if name.startswith("constant:"):
        action = name.split(":", 1)[1]
        if action not in ACTION_NAMES[space]:
            raise ConfigError(
                f"policy {name!r}: action {action!r} is not in the {space} action space; "
                f"allowed: {', '.join(ACTION_NAMES[space])}"
            )
        return constant(ACTION_NAMES[space].index(action), env.n_uavs)
    if name == "random":
        return uniform_random(env.n_actions, env.n_uavs)
    if name == "heuristic" and space == "bio":
        return heuristic
    raise ConfigError(f"policy {name!r} is not known for the {space} action space; allowed: {', '.join(policy_names(space))}")
