"""GAE and the PPO losses, each a pure function of arrays."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Batch(NamedTuple):
    """``N`` group-steps of a minibatch, each with its k UAVs (4 a group)."""

    obs: jnp.ndarray  # [N, k, 12]
    state: jnp.ndarray  # [N, 23 G] the global state of the G groups
    action: jnp.ndarray  # [N, k] int
    log_prob: jnp.ndarray  # [N, k] under the behaviour policy
    value: jnp.ndarray  # [N, k] critic's value at collection
    advantage: jnp.ndarray  # [N, k]
    target: jnp.ndarray  # [N, k] value target (advantage + value)
    teacher_action: jnp.ndarray | None = None  # [N, k] int, the scripted teacher's action (warm start)


class LossInfo(NamedTuple):
    total: jnp.ndarray
    policy: jnp.ndarray
    value: jnp.ndarray
    entropy: jnp.ndarray
    approx_kl: jnp.ndarray
    clip_frac: jnp.ndarray
    imitation: jnp.ndarray  # cross-entropy of the actor to the teacher's action
    agreement: jnp.ndarray  # fraction of samples whose greedy action is the teacher's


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


def imitation_loss(log_p, teacher_action):
    """Cross-entropy of the actor's log-probabilities ``[..., A]`` to the teacher's actions ``[...]``."""
    return -jnp.mean(jnp.take_along_axis(log_p, teacher_action[..., None], axis=-1))


def ppo_loss(params, apply_actor, apply_critic, batch: Batch, clip_eps, vf_coef, ent_coef,
             policy_coef=1.0, imitation_coef=0.0, clip_value=True):
    """``policy_coef`` x PPO clipped objective + clipped value loss - entropy bonus + ``imitation_coef`` x
    cross-entropy to the teacher, on one minibatch.

    ``policy_coef = 0, imitation_coef = 1`` is behaviour cloning (with the critic learning alongside);
    ``policy_coef = 1, imitation_coef > 0`` is PPO with a pull toward the teacher that never vanishes.
    ``clip_value`` False drops the value clipping (a plain squared error).
    """
    logits = apply_actor(params["actor"], batch.obs)
    log_p, p = categorical(logits)
    new_log_prob = jnp.take_along_axis(log_p, batch.action[..., None], axis=-1)[..., 0]
    ratio = jnp.exp(new_log_prob - batch.log_prob)
    adv = (batch.advantage - batch.advantage.mean()) / (batch.advantage.std() + 1e-8)
    policy_loss = -jnp.mean(jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * adv))

    value = apply_critic(params["critic"], batch.state)  # [N, k]
    clipped = batch.value + jnp.clip(value - batch.value, -clip_eps, clip_eps)
    squared = (value - batch.target) ** 2
    value_loss = 0.5 * jnp.mean(jnp.maximum(squared, (clipped - batch.target) ** 2) if clip_value else squared)

    entropy = -jnp.mean(jnp.sum(p * log_p, axis=-1))
    if batch.teacher_action is None:
        imitation = agreement = jnp.zeros(())
    else:
        imitation = imitation_loss(log_p, batch.teacher_action)
        agreement = jnp.mean(jnp.argmax(logits, axis=-1) == batch.teacher_action)
    total = policy_coef * policy_loss + vf_coef * value_loss - ent_coef * entropy + imitation_coef * imitation
    approx_kl = jnp.mean((ratio - 1) - jnp.log(ratio))
    clip_frac = jnp.mean(jnp.abs(ratio - 1) > clip_eps)
    return total, LossInfo(total, policy_loss, value_loss, entropy, approx_kl, clip_frac, imitation, agreement)
