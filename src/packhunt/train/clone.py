"""Warm start: DAgger (Ross et al., 2011) of a scripted teacher into the actor, before PPO.

Each round rolls out ``num_envs`` environments for ``clone_rollout`` steps, where each UAV takes the
teacher's action with probability ``beta`` (falling linearly from 1 to 0 over ``clone_beta_rounds``)
and the actor's greedy action otherwise; the teacher labels every visited observation. The teacher reads
the world (the env state's core), the actor its observation (with ``obs_stack`` > 1 the stacked frames, which
roll on from round to round). With ``clone_swarm_envs``, swarms roll out beside the groups: the actor (or the
teacher) drives their attack group, the PD controller their backups, and the attack group's four states join the
labels (the group actor's input, one group's, as the swarm deploys it). The labels go into a ring buffer of the last ``clone_buffer_rounds`` rounds, and
``clone_steps`` Adam steps of cross-entropy on minibatches drawn from it train the actor. Every shape is
static: one round is one jitted program, vmapped over seeds.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from packhunt.sim import swarm as swarm_lib
from packhunt.params import UAVS_PER_GROUP
from packhunt.train.losses import categorical, imitation_loss
from packhunt.train.seeds import over_seeds


class CloneState(NamedTuple):
    actor: dict  # actor parameters [seeds, ...]
    opt_state: optax.OptState
    env_state: object  # EnvState (StackedState with obs_stack > 1) batched over [num_envs]
    obs: jnp.ndarray  # [num_envs, k, 12 obs_stack]
    swarm_state: object  # the DAgger swarms' states [clone_swarm_envs] (None without)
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
        self.swarm = trainer.swarm
        swarm_uavs = 0 if self.swarm is None else cfg.warm_start.swarm_envs * UAVS_PER_GROUP
        self.samples_per_round = (cfg.ppo.num_envs * trainer.n_uavs + swarm_uavs) * cfg.warm_start.rollout
        self.capacity = self.samples_per_round * cfg.warm_start.buffer_rounds
        self.optimizer = optax.adam(cfg.warm_start.lr)
        self.init = jax.jit(over_seeds(self._init_one, "map"))  # as the trainer's init (docs/performance.md)
        self.round = jax.jit(over_seeds(self._round_one, cfg.run.seed_axis))

    def _init_one(self, runner) -> CloneState:
        cap = self.capacity
        actor = runner.params["actor"]
        key, sub = jax.random.split(runner.key)
        swarm_state = None
        if self.swarm is not None:
            sub, k_swarm = jax.random.split(sub)
            n = self.trainer.config.warm_start.swarm_envs
            _, swarm_state = jax.vmap(self.swarm.env.reset, in_axes=(0, self.swarm.axes))(
                jax.random.split(k_swarm, n), self.swarm.params)
        return CloneState(
            actor=actor, opt_state=self.optimizer.init(actor), env_state=runner.env_state, obs=runner.obs,
            swarm_state=swarm_state,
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
                jax.random.split(k_env, cfg.ppo.num_envs), env_state, action, params
            )
            return (env_state, obs_next), (obs, teacher, greedy == teacher, use_teacher)

        key, sub = jax.random.split(state.key)
        (env_state, obs), (seen, labels, agree, used) = jax.lax.scan(
            step, (state.env_state, state.obs), jax.random.split(sub, cfg.warm_start.rollout)
        )
        samples = [x.reshape((-1,) + x.shape[3:]) for x in (seen, labels, agree, used)]  # [T E k ...] -> [T E k, ...]
        swarm_state = state.swarm_state
        if self.swarm is not None:  # its key split off apart, so that a run without swarms draws as before
            key, k_swarm = jax.random.split(key)
            swarm_state, swarm_samples = self._collect_swarm(state.actor, swarm_state, beta, k_swarm)
            samples = [jnp.concatenate([a, b]) for a, b in zip(samples, swarm_samples)]
        return state._replace(env_state=env_state, obs=obs, swarm_state=swarm_state, key=key), *samples

    def _collect_swarm(self, actor, swarm_state, beta, key):
        """``clone_rollout`` steps of the DAgger swarms: ``(states, [obs, labels, agree, used])`` of their attack
        groups' UAVs, each ``[clone_rollout * clone_swarm_envs * 4, ...]``."""
        cfg, sw = self.trainer.config, self.swarm
        groups = cfg.warm_start.swarm_groups

        def one(key, state, params):  # one swarm, one step
            k_teacher, k_mix, k_env = jax.random.split(key, 3)
            first = swarm_lib.attack_first(sw.env.core_state(state).enemy_pos[0], params.field_length, groups)
            obs = sw.env.observe_group(state, first)  # [4, 12 obs_stack]
            teacher_all = sw.teacher(k_teacher, state, params)
            teacher = jax.lax.dynamic_slice_in_dim(teacher_all, first, UAVS_PER_GROUP)
            greedy = jnp.argmax(self.trainer.actor.apply(actor, obs), axis=-1)
            use_teacher = jax.random.uniform(k_mix, teacher.shape) < beta
            acts = jnp.where(use_teacher, teacher, greedy).astype(jnp.int32)
            actions = jax.lax.dynamic_update_slice_in_dim(teacher_all.astype(jnp.int32), acts, first, 0)
            _, state, *_ = sw.env.step(k_env, state, actions, params)
            return state, (obs, teacher, greedy == teacher, use_teacher)

        def step(state, key):
            keys = jax.random.split(key, cfg.warm_start.swarm_envs)
            return jax.vmap(one, in_axes=(0, 0, sw.axes))(keys, state, sw.params)

        swarm_state, samples = jax.lax.scan(step, swarm_state, jax.random.split(key, cfg.warm_start.rollout))
        return swarm_state, [x.reshape((-1,) + x.shape[3:]) for x in samples]

    def _round_one(self, state: CloneState):
        cfg = self.trainer.config
        beta = jnp.clip(1.0 - state.round / max(cfg.warm_start.beta_rounds, 1), 0.0, 1.0)
        with jax.named_scope("clone_rollout"):
            state, seen, labels, agree, used = self._collect(state, beta)
        with jax.named_scope("clone_fit"):
            return self._fit(state, seen, labels, agree, used)

    def _fit(self, state: CloneState, seen, labels, agree, used):
        """The round's labels into the replay, then ``clone_steps`` Adam steps of cross-entropy on it."""
        cfg = self.trainer.config
        rows = (state.cursor + jnp.arange(self.samples_per_round)) % self.capacity
        buffer_obs = state.buffer_obs.at[rows].set(seen)
        buffer_action = state.buffer_action.at[rows].set(labels.astype(jnp.int32))
        filled = jnp.minimum(state.filled + self.samples_per_round, self.capacity)
        apply = self.trainer.actor.apply

        def loss_fn(actor, obs, action):
            log_p, _ = categorical(apply(actor, obs))
            return imitation_loss(log_p, action)

        def sgd(carry, key):
            actor, opt_state = carry
            idx = jax.random.randint(key, (cfg.warm_start.batch,), 0, filled)
            loss, grads = jax.value_and_grad(loss_fn)(actor, buffer_obs[idx], buffer_action[idx])
            updates, opt_state = self.optimizer.update(grads, opt_state, actor)
            return (optax.apply_updates(actor, updates), opt_state), loss

        key, sub = jax.random.split(state.key)
        (actor, opt_state), losses = jax.lax.scan(sgd, (state.actor, state.opt_state), jax.random.split(sub, cfg.warm_start.steps))
        state = state._replace(
            actor=actor, opt_state=opt_state, buffer_obs=buffer_obs, buffer_action=buffer_action, filled=filled,
            cursor=(state.cursor + self.samples_per_round) % self.capacity, round=state.round + 1, key=key,
        )
        return state, CloneMetrics(losses[-1], jnp.mean(agree), jnp.mean(used))
