"""Episodes as one vmapped program: outcomes of many episodes, and single-episode trajectories."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.sim.outcome import Outcome


class EpisodeResults(NamedTuple):
    """Per episode ``[n]``: outcome code and steps taken."""

    outcome: jnp.ndarray
    steps: jnp.ndarray


def run_episodes(env, params, policy, key, n_episodes: int) -> EpisodeResults:
    """Run ``n_episodes`` fresh episodes to their end under ``policy``; jit this.

    The batch stops as soon as every episode has ended (``lax.while_loop``); a finished episode's
    state is frozen.
    """
    key_reset, key_run = jax.random.split(key)
    _, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key_reset, n_episodes), params)

    def one_step(key, state):
        key_act, key_step = jax.random.split(key)
        actions = policy(key_act, state, params)
        _, nxt, _, terminated, truncated, _ = env.step(key_step, state, actions, params)
        done = (state.outcome != Outcome.RUNNING)
        return jax.tree_util.tree_map(lambda old, new: jnp.where(done, old, new), state, nxt)

    batched = jax.vmap(one_step)

    def cond(carry):
        _, state = carry
        return jnp.any(state.outcome == Outcome.RUNNING)

    def body(carry):
        key, state = carry
        key, sub = jax.random.split(key)
        return key, batched(jax.random.split(sub, n_episodes), state)

    _, state = jax.lax.while_loop(cond, body, (key_run, state))
    return EpisodeResults(state.outcome, state.step)


class Trajectory(NamedTuple):
    """One episode, ``T`` steps: positions and velocities ``[T+1, ...]``, the rest ``[T, ...]``."""

    uav_pos: np.ndarray
    uav_vel: np.ndarray
    enemy_pos: np.ndarray
    enemy_vel: np.ndarray
    actions: np.ndarray
    reward: np.ndarray
    attack_group: np.ndarray
    outcome: int
    steps: int


def rollout(env, params, policy, key, state, n_steps: int):
    """Scan ``n_steps`` from ``state`` recording everything (jittable; ``n_steps`` static)."""

    def body(carry, key):
        state, done = carry
        key_act, key_step = jax.random.split(key)
        actions = policy(key_act, state, params)
        _, nxt, rew, terminated, truncated, info = env.step(key_step, state, actions, params)
        nxt = jax.tree_util.tree_map(lambda old, new: jnp.where(done, old, new), state, nxt)
        record = (nxt.uav_pos, nxt.uav_vel, nxt.enemy_pos, nxt.enemy_vel, actions, rew, info["attack_group"], nxt.outcome, done)
        return (nxt, done | terminated | truncated), record

    (_, _), record = jax.lax.scan(body, (state, jnp.zeros((), bool)), jax.random.split(key, n_steps))
    return record


def simulate(env, params, policy, key, state, n_steps: int | None = None) -> Trajectory:
    """One episode from ``state`` for at most ``n_steps`` (default: up to t_max), cut at its end."""
    n_steps = env.max_steps if n_steps is None else n_steps
    record = jax.jit(rollout, static_argnums=(0, 2, 5))(env, params, policy, key, state, n_steps)
    uav_pos, uav_vel, enemy_pos, enemy_vel, actions, rew, attack_group, outcomes, was_done = map(np.asarray, record)
    steps = int(np.sum(~was_done))

    def with_start(start, seq):
        return np.concatenate([np.asarray(start)[None], seq[:steps]], axis=0)

    final_outcome = int(outcomes[steps - 1]) if steps else int(state.outcome)
    return Trajectory(
        uav_pos=with_start(state.uav_pos, uav_pos),
        uav_vel=with_start(state.uav_vel, uav_vel),
        enemy_pos=with_start(state.enemy_pos, enemy_pos),
        enemy_vel=with_start(state.enemy_vel, enemy_vel),
        actions=actions[:steps],
        reward=rew[:steps],
        attack_group=attack_group[:steps],
        outcome=final_outcome,
        steps=steps,
    )


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95% by default)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if successes == 0 else max(0.0, center - half)  # exact ends, free of rounding
    high = 1.0 if successes == n else min(1.0, center + half)
    return (float(low), float(high))


def sweep_episodes(env, params, policy, key, n_episodes: int, field: str, values) -> EpisodeResults:
    """``run_episodes`` for every value of one parameter as one vmapped program: results ``[len(values), n]``.

    Every cell uses the same episode keys (common random numbers), so cells differ only by the parameter.
    """
    from packhunt.params import batch_axes

    batched = params.replace(**{field: jnp.asarray(values, jnp.float32)})
    axes = batch_axes(params, field)
    return jax.vmap(lambda p: run_episodes(env, p, policy, key, n_episodes), in_axes=(axes,))(batched)


def actor_policy(logits_fn, actor_params, env, mode: str = "greedy"):
    """A policy from an actor: ``logits_fn(actor_params, obs [k, 12]) -> [k, n_actions]``.

    ``mode`` is ``"greedy"`` (argmax) or ``"sampled"``. Every UAV runs the actor on its own
    observation; in the swarm, the env ignores the actions of backup UAVs.
    """
    if mode not in ("greedy", "sampled"):
        from packhunt.params import ConfigError

        raise ConfigError(f"mode = {mode!r} is not known; allowed: 'greedy' or 'sampled'")

    def policy(key, state, params):
        logits = logits_fn(actor_params, env.observe(state))
        if mode == "greedy":
            return jnp.argmax(logits, axis=-1).astype(jnp.int32)
        return jax.random.categorical(key, logits).astype(jnp.int32)

    return policy


def summarize_results(outcome, steps, dt: float) -> dict:
    """Success rate with its Wilson 95% interval, outcome split, interception times of one cell."""
    outcome, steps = np.asarray(outcome), np.asarray(steps)
    n = int(outcome.size)
    succ = outcome == Outcome.SUCCESS
    times = steps[succ] * dt
    return {
        "episodes": n,
        "success_rate": float(succ.mean()) if n else float("nan"),
        "ci95": list(wilson_interval(int(succ.sum()), n)),
        "outcomes": {
            "success": int(succ.sum()),
            "exposed": int(np.sum(outcome == Outcome.EXPOSED)),
            "timeout": int(np.sum(outcome == Outcome.TIMEOUT)),
            "running": int(np.sum(outcome == Outcome.RUNNING)),
        },
        "mean_time_s": float(times.mean()) if times.size else None,
        "median_time_s": float(np.median(times)) if times.size else None,
    }
