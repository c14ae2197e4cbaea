"""GAE and the PPO losses, each a pure function of arrays."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Batch(NamedTuple):
    """``N`` group-steps of a minibatch, each with its 4 UAVs."""

    obs: jnp.ndarray  # [N, 4, 12]
    state: jnp.ndarray  # [N, 23] the group's global state
    action: jnp.ndarray  # [N, 4] int
    log_prob: jnp.ndarray  # [N, 4] under the behaviour policy
    value: jnp.ndarray  # [N, 4] critic's value at collection
    advantage: jnp.ndarray  # [N, 4]
    target: jnp.ndarray  # [N, 4] value target (advantage + value)


class LossInfo(NamedTuple):
    total: jnp.ndarray
    policy: jnp.ndarray
    value: jnp.ndarray
    entropy: jnp.ndarray
    approx_kl: jnp.ndarray
    clip_frac: jnp.ndarray


def gae(rewards, values, bootstrap, terminated, done, gamma, lam):
    """Generalised advantage estimates by a reverse ``lax.scan`` over time (axis 0).

    ``values[t] = V(s_t)``; ``bootstrap[t] = V(s_{t+1})`` of the same episode (the final state on a
    timeout); ``terminated`` cuts the bootstrap, ``done`` (terminated or truncated) cuts the trace.
    Returns ``(advantages, targets)``.
    """
    deltas = rewards + gamma * (1.0 - terminated) * bootstrap - values

    def step(carry, x):
        delta, d = x
        adv = delta + gamma * lam * (1.0 - d) * carry
        return adv, adv

    _, adv = jax.lax.scan(step, jnp.zeros_like(deltas[0]), (deltas, done), reverse=True)
    return adv, adv + values


def categorical(logits):
    """``(log_probs, probs)`` of a categorical over the last axis."""
    log_p = jax.nn.log_softmax(logits)
    return log_p, jnp.exp(log_p)


def ppo_loss(params, apply_actor, apply_critic, batch: Batch, clip_eps, vf_coef, ent_coef):
    """PPO clipped objective + clipped value loss - entropy bonus, on one minibatch."""
    logits = apply_actor(params["actor"], batch.obs)
    log_p, p = categorical(logits)
    new_log_prob = jnp.take_along_axis(log_p, batch.action[..., None], axis=-1)[..., 0]
    ratio = jnp.exp(new_log_prob - batch.log_prob)
    adv = (batch.advantage - batch.advantage.mean()) / (batch.advantage.std() + 1e-8)
    policy_loss = -jnp.mean(jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * adv))

    value = apply_critic(params["critic"], batch.state)  # [N, 4]
    clipped = batch.value + jnp.clip(value - batch.value, -clip_eps, clip_eps)
    value_loss = 0.5 * jnp.mean(jnp.maximum((value - batch.target) ** 2, (clipped - batch.target) ** 2))

    entropy = -jnp.mean(jnp.sum(p * log_p, axis=-1))
    total = policy_loss + vf_coef * value_loss - ent_coef * entropy
    approx_kl = jnp.mean((ratio - 1) - jnp.log(ratio))
    clip_frac = jnp.mean(jnp.abs(ratio - 1) > clip_eps)
    return total, LossInfo(total, policy_loss, value_loss, entropy, approx_kl, clip_frac)
