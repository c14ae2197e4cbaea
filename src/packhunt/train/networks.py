"""Actor and centralised critic (flax.linen). Inputs are scaled inside the networks, so a checkpoint
(and an exported model) takes raw observations."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import linen as nn

from packhunt.params import UAVS_PER_GROUP, ConfigError

POS_SCALE = 50.0  # m
VEL_SCALE = 1.5  # m/s

# eq. (40): enemy rel. position, rel. velocity, base rel. position, three mates' rel. positions
OBS_SCALE = np.array([POS_SCALE] * 2 + [VEL_SCALE] * 2 + [POS_SCALE] * 8, np.float32)
# observe.global_state: 4 positions, 4 velocities, enemy position and velocity, base, t / t_max
STATE_SCALE = np.array(
    [POS_SCALE] * 8 + [VEL_SCALE] * 8 + [POS_SCALE] * 2 + [VEL_SCALE] * 2 + [POS_SCALE] * 2 + [1.0], np.float32
)


def _mlp(x, hidden: int, layers: int):
    for _ in range(layers):
        x = nn.tanh(nn.Dense(hidden, kernel_init=nn.initializers.orthogonal(np.sqrt(2)))(x))
    return x


class Actor(nn.Module):
    """Shared policy on one UAV's local observation: ``obs [..., 12 obs_stack] -> logits [..., n_actions]``.

    ``obs_stack`` observations of eq. (40), newest first (:class:`packhunt.env.StackedEnv`), each scaled by
    ``OBS_SCALE``; 1 is eq. (40) alone.
    """

    n_actions: int
    hidden: int = 128
    layers: int = 2
    obs_stack: int = 1

    @nn.compact
    def __call__(self, obs):
        width = OBS_SCALE.size * self.obs_stack
        if obs.shape[-1] != width:
            raise ConfigError(f"the actor takes observations of {width} values ({self.obs_stack} of eq. (40)); got "
                              f"{obs.shape[-1]}: play it in packhunt.stack(env, {self.obs_stack})")
        x = _mlp(obs / np.tile(OBS_SCALE, self.obs_stack), self.hidden, self.layers)
        return nn.Dense(self.n_actions, kernel_init=nn.initializers.orthogonal(0.01))(x)


class Critic(nn.Module):
    """Centralised value of each UAV: ``state [..., 23 G] -> value [..., 4 G]`` (G groups, 1 in the paper's training).

    One value per UAV (the reward is per UAV), as heads on the global state of every group; for a group
    this is the same function class as a critic on (state, one-hot UAV index), at a quarter of the cost.
    """

    hidden: int = 128
    layers: int = 2
    groups: int = 1

    @nn.compact
    def __call__(self, state):
        x = _mlp(state / jnp.tile(STATE_SCALE, self.groups), self.hidden, self.layers)
        return nn.Dense(UAVS_PER_GROUP * self.groups, kernel_init=nn.initializers.orthogonal(1.0))(x)
