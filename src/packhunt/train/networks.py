"""Actor and centralised critic (flax.linen). Inputs are scaled inside the networks, so a checkpoint
(and an exported model) takes raw observations."""

from __future__ import annotations

import jax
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


# actor_input='motion': the frames j >= 1 enter as (frame 0 - frame j) / (j MOTION_DT), the rate of change of eq. (40)
# over the last j steps, scaled like a velocity (positions) or an acceleration (velocities). A fixed linear map of
# the same stacked input, no new sensor: the frame difference of a step is ~1% of a position's scale, too small for
# the first layer to resolve from the raw frames (docs/training.md, "The flagship").
MOTION_DT = 0.2  # s, Table 1's decision step (a fixed scale: the map stays linear and exact at any dt)
ACCEL_SCALE = 0.5  # m/s^2
RATE_SCALE = np.array([VEL_SCALE] * 2 + [ACCEL_SCALE] * 2 + [VEL_SCALE] * 8, np.float32)


def input_map(obs_stack: int) -> np.ndarray:
    """``M [12 k, 12 k]`` float32 of ``actor_input='motion'``: ``obs @ M`` is frame 0 scaled by ``OBS_SCALE``, then
    for each older frame j its rate ``(frame 0 - frame j) / (j MOTION_DT)`` scaled by ``RATE_SCALE``."""
    n = OBS_SCALE.size
    m = np.zeros((n * obs_stack, n * obs_stack), np.float64)
    m[:n, :n] = np.diag(1.0 / OBS_SCALE)
    for j in range(1, obs_stack):
        rate = np.diag(1.0 / (j * MOTION_DT * RATE_SCALE.astype(np.float64)))
        m[:n, j * n:(j + 1) * n] = rate
        m[j * n:(j + 1) * n, j * n:(j + 1) * n] = -rate
    return m.astype(np.float32)


@jax.custom_vjp
def dense(x, kernel, bias):
    """``x [..., in] @ kernel [in, out] + bias [out]``, as ``flax.linen.Dense`` computes it, with a gradient written
    out so that XLA's CPU backend never meets its slow case (docs/performance.md): the kernel's gradient is the
    product over the rows whose narrow side comes last (``[in, out]`` as ``x^T g``, or ``[out, in]`` as ``g^T x``
    then transposed; ``[12, 128]`` with the rows contracted ran at a few GFLOP/s, batched over seeds at less), and the
    bias's is ``ones @ g``, a product instead of a tree reduction."""
    return jax.lax.dot_general(x, kernel, (((x.ndim - 1,), (0,)), ((), ()))) + bias


def _dense_fwd(x, kernel, bias):
    return dense(x, kernel, bias), (x, kernel)


def _dense_bwd(residual, g):
    x, kernel = residual
    rows_x, rows_g = x.reshape(-1, x.shape[-1]), g.reshape(-1, g.shape[-1])
    contract_rows = (((0,), (0,)), ((), ()))
    if kernel.shape[0] >= kernel.shape[1]:  # the narrow side last: [in, out] as x^T g, [out, in] as g^T x
        d_kernel = jax.lax.dot_general(rows_x, rows_g, contract_rows)
    else:
        d_kernel = jax.lax.dot_general(rows_g, rows_x, contract_rows).T
    d_bias = jnp.ones((rows_g.shape[0],), g.dtype) @ rows_g
    d_x = jax.lax.dot_general(g, kernel, (((g.ndim - 1,), (1,)), ((), ())))
    return d_x, d_kernel, d_bias


dense.defvjp(_dense_fwd, _dense_bwd)


class Dense(nn.Dense):
    """``flax.linen.Dense`` (the same parameters, names and forward values) through :func:`dense`."""

    @nn.compact
    def __call__(self, inputs):
        kernel = self.param("kernel", self.kernel_init, (jnp.shape(inputs)[-1], self.features), self.param_dtype)
        bias = self.param("bias", self.bias_init, (self.features,), self.param_dtype)
        return dense(inputs, kernel, bias)


def _layer(written_grad: bool):
    """The dense layer: :class:`Dense` (the gradient written out) or ``flax.linen.Dense`` (autodiff's own, whose
    float order every run before the written gradient had)."""
    return Dense if written_grad else nn.Dense


def _mlp(x, hidden: int, layers: int, written_grad: bool):
    for _ in range(layers):
        x = nn.tanh(_layer(written_grad)(hidden, kernel_init=nn.initializers.orthogonal(np.sqrt(2)))(x))
    return x


class Actor(nn.Module):
    """Shared policy on one UAV's local observation: ``obs [..., 12 obs_stack] -> logits [..., n_actions]``.

    ``obs_stack`` observations of eq. (40), newest first (:class:`packhunt.core.env.StackedEnv`), each scaled by
    ``OBS_SCALE``; 1 is eq. (40) alone. With ``motion`` the older frames enter as rates (:func:`input_map`).
    """

    n_actions: int
    hidden: int = 128
    layers: int = 2
    obs_stack: int = 1
    motion: bool = False
    written_grad: bool = False  # the same function and parameters either way; only the gradient's float order differs

    @nn.compact
    def __call__(self, obs):
        width = OBS_SCALE.size * self.obs_stack
        if obs.shape[-1] != width:
            raise ConfigError(f"the actor takes observations of {width} values ({self.obs_stack} of eq. (40)); got "
                              f"{obs.shape[-1]}: play it in packhunt.stack(env, {self.obs_stack})")
        x = obs @ input_map(self.obs_stack) if self.motion else obs / np.tile(OBS_SCALE, self.obs_stack)
        x = _mlp(x, self.hidden, self.layers, self.written_grad)
        return _layer(self.written_grad)(self.n_actions, kernel_init=nn.initializers.orthogonal(0.01))(x)


class Critic(nn.Module):
    """Centralised value of each UAV: ``state [..., 23 G] -> value [..., 4 G]`` (G groups, 1 in the paper's training).

    One value per UAV (the reward is per UAV), as heads on the global state of every group; for a group
    this is the same function class as a critic on (state, one-hot UAV index), at a quarter of the cost.
    """

    hidden: int = 128
    layers: int = 2
    groups: int = 1
    written_grad: bool = False

    @nn.compact
    def __call__(self, state):
        x = _mlp(state / jnp.tile(STATE_SCALE, self.groups), self.hidden, self.layers, self.written_grad)
        return _layer(self.written_grad)(UAVS_PER_GROUP * self.groups, kernel_init=nn.initializers.orthogonal(1.0))(x)
