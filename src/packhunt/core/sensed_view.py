"""Where each UAV believes the enemy is: the sensed enemy of an episode, for the HTML viewer's ghost markers.

In an env that senses (:mod:`packhunt.sim.sensing`), ``state.sensing.sensed.enemy_pos`` ``[k, 2]`` is where each UAV
senses the enemy at that state: delayed and noisy, what its observation and its action's control read. A
:class:`~packhunt.core.evaluate.Trajectory` records the true enemy only, so :func:`sensed_enemy` replays the same
episode through :class:`SensedView`, an env whose world (as ``core_state`` reads it) holds the sensed enemy in
place of the true one: the same keys, the same actions, the same steps (the policy reads the inner env's states),
and the recorded ``enemy_pos`` is ``[T+1, k, 2]``, every UAV's belief at every position.
"""

from __future__ import annotations

import numpy as np

from packhunt.core.env import Wrapper
from packhunt.core.evaluate import simulate


class SensedView(Wrapper):
    """``env`` whose ``core_state`` puts the enemy where each UAV senses it (``enemy_pos [k, 2]``); its steps, resets
    and observations are ``env``'s. For recording only: the world itself is unchanged."""

    fields = ("env",)

    def __init__(self, env):
        self.env = env

    def core_state(self, state):
        world = self.env.core_state(state)
        return world.replace(enemy_pos=world.sensing.sensed.enemy_pos)


def senses(env) -> bool:
    """Whether ``env`` (any wrapper of the core env) senses: any of the four sensing fields may be on."""
    return bool(env.config.sensing)


def sensed_enemy(env, params, policy, key, state, n_steps: int | None = None, *, by_step: bool = False):
    """Every UAV's sensed enemy position at each position of the episode that :func:`simulate` ``(env, params,
    policy, key, state, n_steps, by_step=by_step)`` plays, ``[T+1, k, 2]``; None for an env that does not sense."""
    if not senses(env):
        return None
    return np.asarray(simulate(SensedView(env), params, policy, key, state, n_steps, by_step=by_step).enemy_pos)
