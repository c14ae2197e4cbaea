"""MAPPO, PureJaxRL style: rollout of vmapped envs and the PPO update in one jitted ``lax.scan``.

A chunk of ``updates_per_chunk`` updates is one compiled program; the Python loop in
:mod:`packhunt.train.runner` only logs and checkpoints between chunks. Several seeds train at once
by ``vmap`` over the runner state.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from packhunt.sim import reward as reward_fn
from packhunt.sim import swarm as swarm_lib
from packhunt.core.evaluate import actor_policy, run_episodes
from packhunt.params import UAVS_PER_GROUP, batch_axes, scenario_of
from packhunt.sim.reward import TERMS
from packhunt.sim.outcome import Outcome
from packhunt.train.config import TrainConfig
from packhunt.train.envs import trainer_envs
from packhunt.train.losses import Batch, LossInfo, categorical, gae, ppo_loss
from packhunt.train.networks import Actor, Critic
from packhunt.train.seeds import over_seeds



class RunnerState(NamedTuple):
    """Everything a chunk reads and writes; a checkpoint is exactly this (plus the config)."""

    params: dict  # {"actor": ..., "critic": ...}
    opt_state: optax.OptState
    env_state: object  # EnvState (a StackedState with obs_stack > 1) batched over [num_envs]
    obs: jnp.ndarray  # [num_envs, k, 12 obs_stack], k = 4 * config.groups UAVs
    key: jnp.ndarray
    update: jnp.ndarray  # [] int32, updates done
    episode_return: jnp.ndarray  # [num_envs] running return (mean over the k UAVs, unscaled)
    episode_length: jnp.ndarray  # [num_envs] int32
    level: jnp.ndarray  # [] float32: the curriculum's enemy a_max (enemy_max_accel without a curriculum)
    swarm: object = None  # SwarmRunner of the swarm_envs swarms; None without (a checkpoint from before loads so)


class SwarmRunner(NamedTuple):
    """The PPO rollout's swarms (``swarm_envs``): their states and each one's running episode."""

    env_state: object  # the swarms' (stacked) EnvState, [swarm_envs]; every UAV's frames, backups' included
    episode_return: jnp.ndarray  # [swarm_envs] running return (mean over the attack group's 4 UAVs, unscaled)
    episode_length: jnp.ndarray  # [swarm_envs] int32, steps of dt


class Transition(NamedTuple):
    obs: jnp.ndarray  # [E, k, 12 obs_stack]
    state: jnp.ndarray  # [E, 23 G]
    action: jnp.ndarray  # [E, k]
    teacher_action: jnp.ndarray  # [E, k] the scripted teacher's action in the same state
    log_prob: jnp.ndarray  # [E, k]
    value: jnp.ndarray  # [E, k]
    bootstrap: jnp.ndarray  # [E, k] V(next state of the same episode)
    reward: jnp.ndarray  # [E, k] scaled
    terminated: jnp.ndarray  # [E]
    done: jnp.ndarray  # [E] the trace ends: the episode ended, or (a swarm) the attack group handed over
    outcome: jnp.ndarray  # [E] final outcome where the episode ended, RUNNING elsewhere
    finished_return: jnp.ndarray  # [E] the episode's return where done
    finished_length: jnp.ndarray  # [E]
    terms: dict  # {term: [E]} mean over UAVs


class Metrics(NamedTuple):
    """Per update."""

    episodes: jnp.ndarray
    successes: jnp.ndarray
    exposed: jnp.ndarray
    timeouts: jnp.ndarray
    return_sum: jnp.ndarray
    length_sum: jnp.ndarray
    terms: dict
    loss: LossInfo
    outcomes: jnp.ndarray  # [T, E] int8: the outcome of each env's episode that ended at each step, RUNNING where none
    swarm_episodes: jnp.ndarray | None = None  # the swarms' episodes that ended (None without swarm_envs)
    swarm_successes: jnp.ndarray | None = None
    handovers: jnp.ndarray | None = None  # the swarms' handovers (traces cut without an episode's end)


def attack_first(env, state, params, groups: int):
    """:func:`packhunt.sim.swarm.attack_first` of a state of ``env`` (stacked or not)."""
    return swarm_lib.attack_first(env.core_state(state).enemy_pos[0], params.field_length, groups)


def group_slice(x, first):
    """UAVs ``first .. first + 3`` of ``x [n_uavs, ...]``: ``[4, ...]``."""
    return jax.lax.dynamic_slice_in_dim(x, first, UAVS_PER_GROUP)


def learning_rate(segments: tuple, constant: float):
    """Adam's rate: ``constant`` without segments; else linear from each segment's rate at its first optimiser
    count to 0 at its end, the segments joined at their first counts (one segment: optax's linear decay)."""
    if not segments:
        return constant
    schedules = [optax.linear_schedule(rate, 0.0, end - first) for first, rate, end in segments]
    if len(schedules) == 1:
        return schedules[0]
    return optax.join_schedules(schedules, [first for first, _, _ in segments[1:]])


class Trainer:
    """Builds the jitted ``init`` and ``chunk`` of one config."""

    def __init__(self, config: TrainConfig, lr_segments: tuple | None = None):
        """``lr_segments``: the annealed learning rate's segments when a resume extended the run
        (:func:`packhunt.train.resume.lr_segments`); None: one linear decay over the whole run."""
        self.config = config.validate()
        envs = trainer_envs(config)  # every env the trainer plays in, from the config, in one place
        self.env, self.env_params = envs.env, envs.params
        self.rollout_params, self.params_axes = envs.rollout_params, envs.rollout_axes
        self.eval_sets = envs.eval_sets
        self.eval_env, self.eval_params = self.eval_sets[0]
        self.eval_names = tuple(scenario_of(env.n_groups) for env, _ in self.eval_sets)
        self.teacher, self.swarm, self.ppo_swarm = envs.teacher, envs.clone_swarm, envs.ppo_swarm
        self.curriculum_envs = envs.curriculum_envs
        if self.ppo_swarm is not None:
            self.swarm_rollout_params, self.swarm_axes = envs.swarm_rollout_params, envs.swarm_axes
        env = envs.env
        # The written-out gradient where XLA's CPU backend runs autodiff's own slowly: seeds batched by vmap and
        # programs of one seed unbatched (lax.map); one vmapped seed keeps autodiff's, bit for bit (decision T20).
        written = config.run.num_seeds > 1 or config.run.seed_axis == "map"
        self.actor = Actor(env.n_actions, config.ppo.hidden, config.ppo.layers, config.actor.obs_stack, config.actor.input == "motion",
                           written_grad=written)
        self.critic = Critic(config.ppo.hidden, config.ppo.layers, config.groups, written_grad=written)
        self.n_uavs = env.n_uavs
        total = config.num_chunks * config.run.updates_per_chunk * config.ppo.num_epochs * config.ppo.num_minibatches
        if lr_segments is None:
            lr_segments = ((0, config.ppo.lr, total),) if config.ppo.anneal_lr else ()
        self.lr_segments = tuple(tuple(s) for s in lr_segments)
        lr = learning_rate(self.lr_segments, config.ppo.lr)
        # The actor's and the critic's gradients are clipped apart, so that large value gradients early on
        # (or while cloning) cannot shrink the actor's step to nothing under one global norm.
        clip = optax.multi_transform(
            {"actor": optax.clip_by_global_norm(config.ppo.max_grad_norm), "critic": optax.clip_by_global_norm(config.ppo.max_grad_norm)},
            {"actor": "actor", "critic": "critic"},
        )
        self.optimizer = optax.chain(clip, optax.adam(lr, eps=1e-5))
        self.init = jax.jit(self._init_seeds)
        self.chunk = jax.jit(self._chunk_seeds)
        self.warmup_chunk = jax.jit(self._warmup_chunk_seeds)
        self.rollouts = jax.jit(self._rollouts_seeds)  # rollout only, for timing the split
        self.evaluate = jax.jit(self._evaluate_seeds, static_argnames=("mode",))
        self.curriculum_check = jax.jit(self._curriculum_seeds)
        self.curriculum_swarm_check = jax.jit(lambda runner, key: self._curriculum_seeds(runner, key, "swarm"))
        self.trace_count = 0  # how often the PPO chunk was traced (compiled): once per Trainer
        self.warmup_trace_count = 0

    # -- initial state -----------------------------------------------------------------------
    def _init_one(self, key, level=None) -> RunnerState:
        """A fresh seed at curriculum ``level`` ([] traced; None: the config's start)."""
        cfg = self.config
        k_actor, k_critic, k_env, key = jax.random.split(key, 4)
        params = {
            "actor": self.actor.init(k_actor, jnp.zeros((1, self.env.obs_size))),
            "critic": self.critic.init(k_critic, jnp.zeros((1, self.env.global_state_size * cfg.groups))),
        }
        if level is None:
            level = cfg.enemy_max_accel if cfg.curriculum.start is None else cfg.curriculum.start
        level = jnp.asarray(level, jnp.float32)
        env_params, axes = self.rollout_params_at(level)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, axes))(jax.random.split(k_env, cfg.ppo.num_envs), env_params)
        swarm = None
        if self.ppo_swarm is not None:  # its key split off apart, so that a run without swarms draws as before
            key, k_swarm = jax.random.split(key)
            swarm_params, swarm_axes = self.swarm_params_at(level)
            _, swarm_state = jax.vmap(self.ppo_swarm.env.reset, in_axes=(0, swarm_axes))(
                jax.random.split(k_swarm, cfg.ppo.swarm_envs), swarm_params)
            swarm = SwarmRunner(swarm_state, jnp.zeros(cfg.ppo.swarm_envs), jnp.zeros(cfg.ppo.swarm_envs, jnp.int32))
        return RunnerState(params=params, opt_state=self.optimizer.init(params), env_state=env_state, obs=obs, key=key,
                           update=jnp.zeros((), jnp.int32), episode_return=jnp.zeros(cfg.ppo.num_envs),
                           episode_length=jnp.zeros(cfg.ppo.num_envs, jnp.int32), level=level, swarm=swarm)

    def _init_seeds(self, keys, levels=None) -> RunnerState:
        """Fresh seeds ``[num_seeds]``, each at its curriculum level (``levels`` [num_seeds]; None: the start)."""
        # One seed after another: the vmapped init of the `paper` preset's 2 x 512 networks beside its env resets
        # deadlocked XLA's CPU runtime (every thread idle) with 2 or more seeds (docs/performance.md).
        if levels is None:
            return jax.lax.map(self._init_one, keys)
        return jax.lax.map(lambda kl: self._init_one(*kl), (keys, levels))

    def seed_keys(self):
        return jnp.stack([jax.random.PRNGKey(self.config.run.seed + i) for i in range(self.config.run.num_seeds)])

    # -- policy ------------------------------------------------------------------------------
    def logits(self, actor_params, obs):
        return self.actor.apply(actor_params, obs)

    # -- rollout -----------------------------------------------------------------------------
    def rollout_params_at(self, level):
        """``(params, vmap axes)`` of the rollout envs at curriculum ``level`` (traced): without a curriculum the
        fixed rollout params; with one, every env's enemy a_max spread by ``enemy_max_accel_spread = (below,
        above)`` over ``[level - below, level + above]`` (not below ``curriculum.start``; at the level itself below
        ``curriculum.spread_from``)."""
        return self._params_at(self.env_params, self.rollout_params, self.params_axes, self.config.ppo.num_envs, level)

    def swarm_params_at(self, level):
        """``(params, vmap axes)`` of the rollout's swarms at curriculum ``level``, spread as the groups'."""
        return self._params_at(self.ppo_swarm.params, self.swarm_rollout_params, self.swarm_axes,
                               self.config.ppo.swarm_envs, level)

    def _params_at(self, params, fixed, fixed_axes, n_envs: int, level):
        cfg = self.config
        if cfg.curriculum.start is None:
            return fixed, fixed_axes
        below, above = cfg.enemy_max_accel_spread or (0.0, 0.0)
        on = level >= (cfg.curriculum.spread_from or 0.0)
        low = jnp.maximum(cfg.curriculum.start, level - jnp.where(on, below, 0.0))
        high = level + jnp.where(on, above, 0.0) if above else level
        floor_envs = int(round(cfg.curriculum.floor_share * n_envs))
        accels = low + (high - low) * jnp.linspace(0.0, 1.0, n_envs - floor_envs, dtype=jnp.float32)
        if floor_envs:  # the first envs over [floor, level] once the spread is on, the rest as before (decision T29)
            floor = jnp.where(on, jnp.minimum(cfg.curriculum.floor, level), level)
            accels = jnp.concatenate([floor + (level - floor) * jnp.linspace(0.0, 1.0, floor_envs, dtype=jnp.float32),
                                      accels])
        return params.replace(enemy_max_accel=accels), batch_axes(params, "enemy_max_accel")

    def _rollout(self, runner: RunnerState):
        with jax.named_scope("rollout"):
            return self._rollout_scan(runner)

    def _rollout_scan(self, runner: RunnerState):
        cfg, env = self.config, self.env
        env_params, axes = self.rollout_params_at(runner.level)
        swarm_params = None if self.ppo_swarm is None else self.swarm_params_at(runner.level)
        global_state = jax.vmap(lambda s: env.global_state(s).reshape(-1))  # [E, 23 G]

        def step(carry, _):
            runner = carry
            key, k_act, k_env = jax.random.split(runner.key, 3)
            k_act, k_teacher = jax.random.split(k_act)
            logits = self.actor.apply(runner.params["actor"], runner.obs)  # [E, k, A]
            action = jax.random.categorical(k_act, logits)
            if self.teacher is None:
                teacher_action = action
            else:  # the teacher's label of the same state, for the pull
                teacher_action = jax.vmap(self.teacher, in_axes=(None, 0, axes))(k_teacher, runner.env_state, env_params)
            log_p, _ = categorical(logits)
            log_prob = jnp.take_along_axis(log_p, action[..., None], axis=-1)[..., 0]
            state = global_state(runner.env_state)
            value = self.critic.apply(runner.params["critic"], state)
            obs, env_state, reward, terminated, truncated, info = jax.vmap(env.step, in_axes=(0, 0, 0, axes))(
                jax.random.split(k_env, cfg.ppo.num_envs), runner.env_state, action, env_params
            )
            bootstrap = self.critic.apply(runner.params["critic"], info["final_global_state"].reshape(cfg.ppo.num_envs, -1))
            reward = self._shaped(env, runner.env_state, info, reward, terminated, env_params, axes, runner.level)
            done = terminated | truncated
            ep_return = runner.episode_return + reward.mean(axis=-1)
            ep_length = runner.episode_length + info.get("substeps", 1)  # steps of dt, held ones included
            transition = Transition(
                obs=runner.obs, state=state, action=action, teacher_action=teacher_action, log_prob=log_prob,
                value=value, bootstrap=bootstrap,
                reward=reward * cfg.ppo.reward_scale, terminated=terminated.astype(jnp.float32), done=done.astype(jnp.float32),
                outcome=jnp.where(done, info["final_outcome"], Outcome.RUNNING),
                finished_return=jnp.where(done, ep_return, 0.0), finished_length=jnp.where(done, ep_length, 0),
                terms={t: v.mean(axis=-1) for t, v in info["reward_terms"].items()},
            )
            swarm, swarm_transition = runner.swarm, None
            if self.ppo_swarm is not None:  # its key split off apart, so that a run without swarms draws as before
                key, k_swarm = jax.random.split(key)
                swarm, swarm_transition = self._swarm_step(runner.params, swarm, k_swarm, swarm_params, runner.level)
            runner = runner._replace(
                env_state=env_state, obs=obs, key=key, swarm=swarm,
                episode_return=jnp.where(done, 0.0, ep_return), episode_length=jnp.where(done, 0, ep_length),
            )
            return runner, (transition, swarm_transition)

        return jax.lax.scan(step, runner, None, length=cfg.ppo.rollout_len)

    def _shaped(self, env, state, info, reward, terminated, params, axes, level):
        """A step's ``reward [E, k]`` from ``state`` as training pays it: eq. (48), or with reward 'potential' its
        dense terms as gamma Phi(s') - Phi(s) from ``potential_from`` on (decision T16)."""
        cfg = self.config
        if cfg.reward != "potential":
            return reward
        phi_now = jax.vmap(lambda s, p: reward_fn.potential(env.reward_terms(env.core_state(s), p), p),
                           in_axes=(0, axes))(state, params)
        shaped = jax.vmap(reward_fn.potential_reward, in_axes=(0, 0, 0, None, axes))(
            info["reward_terms"], phi_now, terminated, cfg.ppo.gamma, params)
        return jnp.where(level >= (cfg.curriculum.potential_from or 0.0), shaped, reward)  # eq. (48) below potential_from

    def _swarm_step(self, params, swarm: SwarmRunner, key, swarm_params, level):
        """One decision of the rollout's swarms: ``(swarm, Transition [S, 4, ...])`` of their attack groups.

        The attack group's 4 UAVs act on the actor (the backups' actions are 0 and ignored, as ``actor_policy``
        deploys it); the critic sees that group's global state (23 values, as a group env's). A handover (the
        attack group after the step is another, the episode going on) ends the old group's 4 transitions as
        truncated: ``done`` cuts their trace, and they bootstrap from V of their own group's state after the step,
        never from the new group's. The new group starts a fresh trace from its own stacked frames.
        """
        cfg, sw = self.config, self.ppo_swarm
        env, (env_params, axes) = sw.env, swarm_params
        first_of = jax.vmap(lambda s, p: attack_first(env, s, p, sw.groups), in_axes=(0, axes))
        own_state = jax.vmap(lambda g, f: g[f // UAVS_PER_GROUP])  # [S, G, 23] -> the attack group's [S, 23]
        k_act, k_teacher, k_env = jax.random.split(key, 3)
        first = first_of(swarm.env_state, env_params)  # [S]
        obs = jax.vmap(env.observe_group)(swarm.env_state, first)  # [S, 4, 12 obs_stack]
        logits = self.actor.apply(params["actor"], obs)
        action = jax.random.categorical(k_act, logits)  # [S, 4]
        full = jax.vmap(lambda a, f: jax.lax.dynamic_update_slice_in_dim(
            jnp.zeros(env.n_uavs, jnp.int32), a.astype(jnp.int32), f, 0))(action, first)
        if sw.teacher is None:
            teacher_action = action
        else:
            teacher_action = jax.vmap(lambda s, p, f: group_slice(sw.teacher(k_teacher, s, p), f), in_axes=(0, axes, 0))(
                swarm.env_state, env_params, first)
        log_p, _ = categorical(logits)
        log_prob = jnp.take_along_axis(log_p, action[..., None], axis=-1)[..., 0]
        state = own_state(jax.vmap(env.global_state)(swarm.env_state), first)
        value = self.critic.apply(params["critic"], state)
        _, env_state, reward, terminated, truncated, info = jax.vmap(env.step, in_axes=(0, 0, 0, axes))(
            jax.random.split(k_env, cfg.ppo.swarm_envs), swarm.env_state, full, env_params)
        reward = jax.vmap(group_slice)(self._shaped(env, swarm.env_state, info, reward, terminated, env_params, axes,
                                                    level), first)  # the old group's, held steps summed
        bootstrap = self.critic.apply(params["critic"], own_state(info["final_global_state"], first))
        done = terminated | truncated
        handover = ~done & (first_of(env_state, env_params) != first)  # no reset: env_state is the state after
        ep_return = swarm.episode_return + reward.mean(axis=-1)
        ep_length = swarm.episode_length + info.get("substeps", 1)
        transition = Transition(
            obs=obs, state=state, action=action, teacher_action=teacher_action, log_prob=log_prob, value=value,
            bootstrap=bootstrap, reward=reward * cfg.ppo.reward_scale, terminated=terminated.astype(jnp.float32),
            done=(done | handover).astype(jnp.float32), outcome=jnp.where(done, info["final_outcome"], Outcome.RUNNING),
            finished_return=jnp.where(done, ep_return, 0.0), finished_length=jnp.where(done, ep_length, 0),
            terms={t: jax.vmap(group_slice)(v, first).mean(axis=-1) for t, v in info["reward_terms"].items()},
        )
        swarm = SwarmRunner(env_state, jnp.where(done, 0.0, ep_return), jnp.where(done, 0, ep_length))
        return swarm, transition

    # -- update ------------------------------------------------------------------------------
    def _update(self, runner: RunnerState, _, warmup: bool = False):
        """One rollout and its update: PPO, or (``warmup``) the critic alone with the actor trained toward the
        teacher's labels of its own states."""
        runner, (traj, swarm_traj) = self._rollout(runner)
        with jax.named_scope("gae"):
            flat = self._batch(traj, swarm_traj)
        with jax.named_scope("update"):
            key, k_epochs = jax.random.split(runner.key)
            (params, opt_state), infos = self._learn(runner.params, runner.opt_state, flat, k_epochs, warmup,
                                                     self.entropy_coef(runner.update))
        runner = runner._replace(params=params, opt_state=opt_state, key=key, update=runner.update + 1)
        return runner, self._metrics(traj, infos, swarm_traj)

    def _batch(self, traj: Transition, swarm_traj: Transition | None = None) -> Batch:
        """The rollout's advantages and value targets (GAE), flattened to ``[rollout_len (num_envs + swarm_envs), k,
        ...]``: the groups' samples, then the swarms' (each trace's GAE computed on its own env's steps)."""
        flat = self._flat(traj)
        if swarm_traj is None:
            return flat
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), flat, self._flat(swarm_traj))

    def _flat(self, traj: Transition) -> Batch:
        """GAE over one part of the rollout, ``[T, E, k]``, flattened to ``[T E, k, ...]``."""
        cfg = self.config
        done4 = jnp.broadcast_to(traj.done[..., None], traj.reward.shape)
        term4 = jnp.broadcast_to(traj.terminated[..., None], traj.reward.shape)
        advantage, target = gae(traj.reward, traj.value, traj.bootstrap, term4, done4, cfg.ppo.gamma, cfg.ppo.gae_lambda)
        n, k = traj.action.shape[0] * traj.action.shape[1], traj.action.shape[2]
        return Batch(
            obs=traj.obs.reshape(n, k, -1), state=traj.state.reshape(n, -1), action=traj.action.reshape(n, k),
            log_prob=traj.log_prob.reshape(n, k), value=traj.value.reshape(n, k),
            advantage=advantage.reshape(n, k), target=target.reshape(n, k),
            teacher_action=None if self.teacher is None else traj.teacher_action.reshape(n, k),
        )

    def entropy_coef(self, update):
        """The entropy bonus of update ``update`` (traced): ``ent_coef``, or with ``ent_coef_end`` linear from
        ``ent_coef`` to it over ``ent_decay_steps`` decisions, then constant (decision T28)."""
        ppo = self.config.ppo
        if ppo.ent_coef_end is None:
            return ppo.ent_coef  # a Python float: the program of every run before the schedule
        done = jnp.minimum(1.0, update.astype(jnp.float32) * self.config.steps_per_update / ppo.ent_decay_steps)
        return ppo.ent_coef + (ppo.ent_coef_end - ppo.ent_coef) * done

    def _learn(self, params, opt_state, flat: Batch, key, warmup: bool, ent_coef=None):
        """``num_epochs`` passes of ``num_minibatches`` Adam steps of the PPO loss over ``flat``, shuffled each epoch,
        with entropy bonus ``ent_coef`` (default ``ppo.ent_coef``). Returns ``((params, opt_state), LossInfo [epochs,
        minibatches])``."""
        cfg = self.config
        grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)
        policy_coef = 0.0 if warmup else 1.0
        ent_coef = 0.0 if warmup else (cfg.ppo.ent_coef if ent_coef is None else ent_coef)
        imitation_coef = 0.0 if self.teacher is None else (1.0 if warmup else cfg.warm_start.pull_coef)
        n, num_minibatches = flat.action.shape[0], cfg.ppo.num_minibatches

        def minibatch_step(carry, batch):
            params, opt_state = carry
            (_, info), grads = grad_fn(
                params, self.actor.apply, self.critic.apply, batch, cfg.ppo.clip_eps, cfg.ppo.vf_coef, ent_coef,
                policy_coef, imitation_coef, cfg.ppo.clip_value,
            )
            with jax.named_scope("adam"):
                updates, opt_state = self.optimizer.update(grads, opt_state, params)
                return (optax.apply_updates(params, updates), opt_state), info

        def epoch(carry, key):
            with jax.named_scope("shuffle"):
                order = jax.random.permutation(key, n)
                shuffled = jax.tree_util.tree_map(lambda x: x[order].reshape((num_minibatches, -1) + x.shape[1:]), flat)
            return jax.lax.scan(minibatch_step, carry, shuffled)

        return jax.lax.scan(epoch, (params, opt_state), jax.random.split(key, cfg.ppo.num_epochs))

    def _metrics(self, traj: Transition, infos: LossInfo, swarm_traj: Transition | None = None) -> Metrics:
        done = traj.done
        swarm = {}
        if swarm_traj is not None:
            ended = jnp.sum(swarm_traj.outcome != Outcome.RUNNING)
            swarm = dict(swarm_episodes=ended, swarm_successes=jnp.sum(swarm_traj.outcome == Outcome.SUCCESS),
                         handovers=jnp.sum(swarm_traj.done) - ended)
        return Metrics(
            episodes=done.sum(),
            successes=jnp.sum(traj.outcome == Outcome.SUCCESS),
            exposed=jnp.sum(traj.outcome == Outcome.EXPOSED),
            timeouts=jnp.sum(traj.outcome == Outcome.TIMEOUT),
            return_sum=traj.finished_return.sum(),
            length_sum=traj.finished_length.sum(),
            terms={t: traj.terms[t].mean() for t in TERMS},
            loss=jax.tree_util.tree_map(jnp.mean, infos),
            outcomes=traj.outcome.astype(jnp.int8),
            **swarm,
        )

    def _chunk_one(self, runner: RunnerState):
        return jax.lax.scan(self._update, runner, None, length=self.config.run.updates_per_chunk)

    def _chunk_seeds(self, runner: RunnerState):
        self.trace_count += 1
        return over_seeds(self._chunk_one, self.config.run.seed_axis)(runner)

    def _warmup_chunk_seeds(self, runner: RunnerState):
        self.warmup_trace_count += 1
        update = lambda r, x: self._update(r, x, warmup=True)  # noqa: E731
        return over_seeds(lambda r: jax.lax.scan(update, r, None, length=self.config.run.updates_per_chunk),
                          self.config.run.seed_axis)(runner)

    # -- held-out greedy evaluation -------------------------------------------------------
    def eval_key(self):
        """The held-out episodes of every evaluation during training: not the training stream, not eval's seed 0."""
        return jax.random.PRNGKey(2_000_003 + self.config.run.seed)

    def curriculum_key(self):
        """The curriculum checks' episodes (folded with the chunk): fresh at every check, apart from the others."""
        return jax.random.PRNGKey(3_000_017 + self.config.run.seed)

    def _evaluate_seeds(self, runner: RunnerState, key, mode: str = "greedy"):
        """Each seed's actor (``mode``: 'greedy' or 'sampled') on ``eval_episodes`` fresh episodes at each of
        ``evaluation.enemy_max_accels`` (in ``evaluation.scenario``, each of the two for 'both'): ``(success rate, mean
        interception time [s], cells)`` over all of them, the first two ``[num_seeds]`` (the time is ``inf`` without a
        success), ``cells [num_seeds, eval sets, enemy_max_accels]`` each cell's success rate."""

        def one(actor_params):
            successes, steps = [], []
            for env, params in self.eval_sets:  # 'both': the group, then the swarm, on the same episode keys
                policy = actor_policy(self.actor.apply, actor_params, env, mode)
                result = jax.vmap(lambda p: run_episodes(env, p, policy, key, self.config.evaluation.episodes),
                                  in_axes=(batch_axes(params, "enemy_max_accel"),))(params)
                successes.append(result.outcome == Outcome.SUCCESS)
                steps.append(result.steps)
            success, steps = jnp.stack(successes), jnp.stack(steps)
            time = jnp.sum(jnp.where(success, steps, 0)) * self.eval_env.config.dt / jnp.sum(success)
            return jnp.mean(success), jnp.where(jnp.any(success), time, jnp.inf), jnp.mean(success, axis=-1)

        return jax.vmap(one)(runner.params["actor"])

    def _curriculum_seeds(self, runner: RunnerState, key, scenario: str = "group"):
        """Each seed's sampled actor on ``curriculum_episodes`` fresh episodes at its curriculum level, each run to its
        end, in the paper's group (``scenario`` 'group') or a swarm of ``swarm_groups`` groups ('swarm'): the success
        rate, ``[num_seeds]`` (the curriculum's advance signal, decision T17)."""
        env, base_params = self.curriculum_envs[scenario]

        def one(actor_params, level):
            policy = actor_policy(self.actor.apply, actor_params, env, "sampled")
            params = base_params.replace(enemy_max_accel=level)
            result = run_episodes(env, params, policy, key, self.config.curriculum.episodes)
            return jnp.mean(result.outcome == Outcome.SUCCESS)

        return jax.vmap(one)(runner.params["actor"], runner.level)

    def _rollouts_seeds(self, runner: RunnerState):
        """``updates_per_chunk`` rollouts without the PPO update (benchmarks only)."""

        def one(runner):
            def body(r, _):
                r, (traj, _) = self._rollout(r)
                return r, traj.reward.sum()

            return jax.lax.scan(body, runner, None, length=self.config.run.updates_per_chunk)

        return jax.vmap(one)(runner)
