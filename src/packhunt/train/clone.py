"""Warm start: DAgger (Ross et al., 2011) of a scripted teacher into the actor, before PPO.

Each round rolls out ``num_envs`` environments for ``clone_rollout`` steps, where each UAV takes the
teacher's action with probability ``beta`` (falling linearly from 1 to 0 over ``clone_beta_rounds``)
and the actor's greedy action otherwise; the teacher labels every visited observation. The teacher reads
the world (the env state's core), the actor its observation (with ``obs_stack`` > 1 the stacked frames, which
roll on from round to round). The labels go into a ring buffer of the last ``clone_buffer_rounds`` rounds, and
``clone_steps`` Adam steps of cross-entropy on minibatches drawn from it train the actor. Every shape is
static: one round is one jitted program, vmapped over seeds.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from packhunt.train.losses import categorical, imitation_loss


class CloneState(NamedTuple):
    actor: dict  # actor parameters [seeds, ...]
    opt_state: optax.OptState
    env_state: object  # EnvState (StackedState with obs_stack > 1) batched over [num_envs]
    obs: jnp.ndarray  # [num_envs, k, 12 obs_stack]
    buffer_obs: jnp.ndarray  # [capacity, 12 obs_stack]
    buffer_action: jnp.ndarray  # [capacity] int32
    filled: jnp.ndarray  # [] int32, rows of the buffer holding data
    cursor: jnp.ndarray  # [] int32, next row to write
    round: jnp.ndarray  # [] int32, rounds done
    key: jnp.ndarray


class CloneMetrics(NamedTuple):
    loss: jnp.ndarray  # cross-entropy on the last minibatch of the round
    accuracy: jnp.ndarray  # greedy agreement with the teacher on this round's fresh rollout
    teacher_share: jnp.ndarray  # fraction of actions the teacher took in this round's rollout


class Cloner:
    """Builds the jitted ``init`` and ``round`` of the warm start of one trainer."""

    def __init__(self, trainer):
        self.trainer = trainer
        cfg = trainer.config
        self.samples_per_round = cfg.num_envs * cfg.clone_rollout * trainer.n_uavs
        self.capacity = self.samples_per_round * cfg.clone_buffer_rounds
        self.optimizer = optax.adam(cfg.clone_lr)
        self.init = jax.jit(jax.vmap(self._init_one))
        self.round = jax.jit(jax.vmap(self._round_one))

    def _init_one(self, runner) -> CloneState:
        cap = self.capacity
        actor = runner.params["actor"]
        key, sub = jax.random.split(runner.key)
        return CloneState(
            actor=actor, opt_state=self.optimizer.init(actor), env_state=runner.env_state, obs=runner.obs,
            buffer_obs=jnp.zeros((cap, runner.obs.shape[-1])), buffer_action=jnp.zeros((cap,), jnp.int32),
            filled=jnp.zeros((), jnp.int32), cursor=jnp.zeros((), jnp.int32), round=jnp.zeros((), jnp.int32), key=sub,
        )

    def _collect(self, state: CloneState, beta):
        tr, cfg = self.trainer, self.trainer.config
        env, params, axes = tr.env, tr.rollout_params, tr.params_axes

        def step(carry, key):
            env_state, obs = carry
            k_teacher, k_mix, k_env = jax.random.split(key, 3)
            teacher = jax.vmap(tr.teacher, in_axes=(None, 0, axes))(k_teacher, env_state, params)
            greedy = jnp.argmax(tr.actor.apply(state.actor, obs), axis=-1)
            use_teacher = jax.random.uniform(k_mix, teacher.shape) < beta
            action = jnp.where(use_teacher, teacher, greedy)
            obs_next, env_state, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, axes))(
                jax.random.split(k_env, cfg.num_envs), env_state, action, params
            )
            return (env_state, obs_next), (obs, teacher, greedy == teacher, use_teacher)

        key, sub = jax.random.split(state.key)
        (env_state, obs), (seen, labels, agree, used) = jax.lax.scan(
            step, (state.env_state, state.obs), jax.random.split(sub, cfg.clone_rollout)
        )
        return state._replace(env_state=env_state, obs=obs, key=key), seen, labels, agree, used

    def _round_one(self, state: CloneState):
        cfg = self.trainer.config
        beta = jnp.clip(1.0 - state.round / max(cfg.clone_beta_rounds, 1), 0.0, 1.0)
        state, seen, labels, agree, used = self._collect(state, beta)
        rows = (state.cursor + jnp.arange(self.samples_per_round)) % self.capacity
        buffer_obs = state.buffer_obs.at[rows].set(seen.reshape(-1, seen.shape[-1]))
        buffer_action = state.buffer_action.at[rows].set(labels.reshape(-1).astype(jnp.int32))
        filled = jnp.minimum(state.filled + self.samples_per_round, self.capacity)
        apply = self.trainer.actor.apply

        def loss_fn(actor, obs, action):
            log_p, _ = categorical(apply(actor, obs))
            return imitation_loss(log_p, action)

        def sgd(carry, key):
            actor, opt_state = carry
            idx = jax.random.randint(key, (cfg.clone_batch,), 0, filled)
            loss, grads = jax.value_and_grad(loss_fn)(actor, buffer_obs[idx], buffer_action[idx])
            updates, opt_state = self.optimizer.update(grads, opt_state, actor)
            return (optax.apply_updates(actor, updates), opt_state), loss

        key, sub = jax.random.split(state.key)
        (actor, opt_state), losses = jax.lax.scan(sgd, (state.actor, state.opt_state), jax.random.split(sub, cfg.clone_steps))
        state = state._replace(
            actor=actor, opt_state=opt_state, buffer_obs=buffer_obs, buffer_action=buffer_action, filled=filled,
            cursor=(state.cursor + self.samples_per_round) % self.capacity, round=state.round + 1, key=key,
        )
        return state, CloneMetrics(losses[-1], jnp.mean(agree), jnp.mean(used))
