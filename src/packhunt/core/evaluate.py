"""Episodes as one vmapped program: outcomes of many episodes, and single-episode trajectories."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from packhunt.sim import swarm
from packhunt.params import MODES, ConfigError, batch_axes, check_positive_int
from packhunt.sim.outcome import Outcome


class EpisodeResults(NamedTuple):
    """Per episode ``[n]``: outcome code and steps taken."""

    outcome: jnp.ndarray
    steps: jnp.ndarray


def default_lanes(n_episodes: int) -> int:
    """Episodes in flight at once: an eighth of them, at least 64 (all of them below 64)."""
    return min(n_episodes, max(64, -(-n_episodes // 8)))


def run_episodes(env, params, policy, key, n_episodes: int, lanes: int | None = None) -> EpisodeResults:
    """Run ``n_episodes`` fresh episodes to their end under ``policy``; jit this.

    ``lanes`` episodes run at once as one vmapped step (default :func:`default_lanes`); a lane whose
    episode ends takes the next episode of the queue, and the loop (``lax.while_loop``) stops when
    the queue is empty and every lane is done. A batch therefore costs about the sum of its
    episodes' lengths over ``lanes``, not ``n_episodes`` times the longest episode (a timeout runs
    ``t_max / dt`` steps).

    Episode ``i`` is a pure function of ``key``, ``i`` and ``params``: its layout comes from
    ``fold_in(key, i)`` and the policy's key at step ``t`` from folding ``t`` into that, so which lane
    runs it does not matter (bit for bit for a policy without matrix products; a network's products
    may round differently at another batch shape).
    """
    lanes = default_lanes(n_episodes) if lanes is None else int(lanes)
    if not 1 <= lanes <= n_episodes:
        raise ConfigError(f"lanes = {lanes} is out of range; allowed: 1 to n_episodes = {n_episodes}")

    # Every episode's start and policy key are drawn once, up front; a lane gathers them when it takes an episode.
    starts, policy_keys = jax.vmap(lambda i: episode_start(env, params, key, i))(jnp.arange(n_episodes))

    def start(i):
        return jax.tree_util.tree_map(lambda x: x[i], starts)

    def lane_step(state, i):
        policy_key = jax.random.fold_in(policy_keys[i], env.core_state(state).step)
        _, nxt, *_ = env.step(policy_key, state, policy(policy_key, state, params), params)
        return nxt

    first = jnp.arange(lanes, dtype=jnp.int32)
    init = (
        start(first),
        first,  # the episode each lane runs (n_episodes: none left)
        jnp.asarray(lanes, jnp.int32),  # the next episode of the queue
        jnp.zeros((n_episodes,), jnp.int32),  # outcomes
        jnp.zeros((n_episodes,), jnp.int32),  # steps
    )

    def cond(carry):
        return jnp.any(carry[1] < n_episodes)

    def body(carry):
        state, episode, queue, outcomes, steps = carry
        active = episode < n_episodes
        nxt = jax.vmap(lane_step)(state, jnp.minimum(episode, n_episodes - 1))
        world = env.core_state(nxt)  # every lane's (a wrapper's states hold their world as a field)
        ended = active & (world.outcome != Outcome.RUNNING)
        slot = jnp.where(ended, episode, n_episodes)  # out of bounds: dropped
        outcomes = outcomes.at[slot].set(world.outcome.astype(jnp.int32), mode="drop")
        steps = steps.at[slot].set(world.step.astype(jnp.int32), mode="drop")
        # Lanes whose episode ended take the next ones of the queue, in lane order.
        taken = queue + jnp.cumsum(ended.astype(jnp.int32)) - 1
        fresh_ok = ended & (taken < n_episodes)
        fresh = start(jnp.minimum(taken, n_episodes - 1))
        state = jax.tree_util.tree_map(
            lambda f, n, s: jnp.where(_lanes(fresh_ok, f), f, jnp.where(_lanes(active & ~ended, n), n, s)),
            fresh, nxt, state)
        episode = jnp.where(ended, jnp.where(fresh_ok, taken, n_episodes), episode)
        return state, episode, queue + jnp.sum(ended.astype(jnp.int32)), outcomes, steps

    _, _, _, outcomes, steps = jax.lax.while_loop(cond, body, init)
    return EpisodeResults(outcomes, steps)


def episode_start(env, params, key, index):
    """Episode ``index`` of :func:`run_episodes` under ``key``: ``(start state, policy key)``; at step ``t`` the policy
    and the env take ``fold_in(policy key, t)``. The one place an episode's keys are drawn (``index`` may be traced)."""
    episode_key = jax.random.fold_in(key, index)
    return env.reset(jax.random.fold_in(episode_key, 0), params)[1], jax.random.fold_in(episode_key, 1)


def _lanes(mask, like):
    """``mask [L]`` broadcast against a leaf ``[L, ...]``."""
    return mask.reshape(mask.shape + (1,) * (like.ndim - 1))


class Trajectory(NamedTuple):
    """One episode, ``T`` steps: positions and velocities ``[T+1, ...]``, the rest ``[T, ...]``.

    ``step [T+1]`` is the env's step count (of ``dt``) at each position: ``0 .. T``, but a multiple of
    ``decision_period`` in an env that decides every ``decision_period`` steps (:class:`~packhunt.core.env.HeldEnv`,
    whose one step is up to ``decision_period`` of ``dt``); None in a trajectory made without it, read as ``0 .. T``."""

    uav_pos: np.ndarray
    uav_vel: np.ndarray
    enemy_pos: np.ndarray
    enemy_vel: np.ndarray
    actions: np.ndarray
    reward: np.ndarray
    attack_group: np.ndarray
    outcome: int
    steps: int
    step: np.ndarray | None = None


def rollout(env, params, policy, key, state, n_steps: int, by_step: bool = False):
    """Scan ``n_steps`` from ``state`` recording everything (jittable; ``n_steps`` and ``by_step`` static).

    The policy and the env at each step take the halves of one of ``split(key, n_steps)``; with ``by_step`` both
    take ``fold_in(key, state.step)``, as :func:`run_episodes` does (see :func:`episode_start`)."""

    def body(carry, key_t):
        state, done = carry
        if by_step:
            key_act = key_step = jax.random.fold_in(key, env.core_state(state).step)
        else:
            key_act, key_step = jax.random.split(key_t)
        actions = policy(key_act, state, params)
        _, nxt, rew, terminated, truncated, info = env.step(key_step, state, actions, params)
        nxt = jax.tree_util.tree_map(lambda old, new: jnp.where(done, old, new), state, nxt)
        world = env.core_state(nxt)
        record = (world.uav_pos, world.uav_vel, world.enemy_pos, world.enemy_vel, actions, rew, info["attack_group"],
                  world.outcome, done, world.step)
        return (nxt, done | terminated | truncated), record

    (_, _), record = jax.lax.scan(body, (state, jnp.zeros((), bool)), jax.random.split(key, n_steps))
    return record


def simulate(env, params, policy, key, state, n_steps: int | None = None, *, by_step: bool = False) -> Trajectory:
    """One episode from ``state`` for at most ``n_steps`` (default: up to t_max), cut at its end (``by_step``: the
    keys of :func:`rollout`)."""
    n_steps = env.max_steps if n_steps is None else n_steps
    record = jax.jit(rollout, static_argnums=(0, 2, 5, 6))(env, params, policy, key, state, n_steps, by_step)
    (uav_pos, uav_vel, enemy_pos, enemy_vel, actions, rew, attack_group, outcomes, was_done,
     step) = map(np.asarray, record)
    steps = int(np.sum(~was_done))

    def with_start(start, seq):
        return np.concatenate([np.asarray(start)[None], seq[:steps]], axis=0)

    start = env.core_state(state)
    final_outcome = int(outcomes[steps - 1]) if steps else int(start.outcome)
    return Trajectory(
        uav_pos=with_start(start.uav_pos, uav_pos),
        uav_vel=with_start(start.uav_vel, uav_vel),
        enemy_pos=with_start(start.enemy_pos, enemy_pos),
        enemy_vel=with_start(start.enemy_vel, enemy_vel),
        actions=actions[:steps],
        reward=rew[:steps],
        attack_group=attack_group[:steps],
        outcome=final_outcome,
        steps=steps,
        step=with_start(start.step, step).astype(np.int64),
    )


def replay_episode(env, params, policy, key, index: int, n_steps: int | None = None):
    """Episode ``index`` of :func:`run_episodes` ``(env, params, policy, key, n)`` (any ``n > index``) as a
    :class:`Trajectory`, with its start state: ``(trajectory, state)``. Its start and keys are those episode's
    (:func:`episode_start`), so its outcome and its last ``step`` are the run's outcome and steps, bit for bit for a
    policy without matrix products (a network's products may round differently at another batch shape)."""
    state, policy_key = episode_start(env, params, key, index)
    return simulate(env, params, policy, policy_key, state, n_steps, by_step=True), state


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


def run_episodes_grid(env, params, policy, key, n_episodes: int, field: str, values,
                      lanes: int | None = None, refill_every: int = 1) -> EpisodeResults:
    """``n_episodes`` fresh episodes at every value of one parameter (a cell each), through one queue: results
    ``[len(values), n]``; jit this.

    Every cell uses the same episode keys (common random numbers), so cells differ only by the parameter, and each
    episode is the one :func:`run_episodes` would run (its start from ``fold_in(key, i)``, its policy keys folded
    with the step). The cells' episodes share ``lanes`` lanes (default: each cell's :func:`default_lanes`, together),
    taken in the order episode 0 of every cell, episode 1 of every cell, ...: a lane whose episode ends takes the
    next one whatever its cell, so a cell of long episodes keeps lanes busy that a cell of short ones has freed (a
    loop vmapped over the cells would run every cell to the longest one's end). Lanes whose episode ended wait for
    the refill, every ``refill_every`` decisions (1: at once), which costs far more than a decision in a small env.
    """
    grid = _grid_queue(env, params, key, n_episodes, field, values, lanes, refill_every)
    init, body = grid.loop(policy)
    result = jax.lax.while_loop(lambda c: jnp.any(c[2]), body, init)
    return EpisodeResults(grid.unorder(result[3]), grid.unorder(result[4]))


def run_seeds_grid(env, params, policy_of, seed_params, key, n_episodes: int, field: str, values,
                   lanes: int | None = None, refill_every: int = 1) -> EpisodeResults:
    """:func:`run_episodes_grid` of ``S`` policies of one architecture in one program: results ``[S, len(values),
    n]``; jit this. ``policy_of(p)`` is the policy of one seed's parameters ``p`` (``seed_params``' leaves
    ``[S, ...]``, one row each). Every seed plays the same episodes (the same keys) through its own queue of
    ``lanes`` lanes (default: :func:`run_episodes_grid`'s, shared out among the seeds), its lanes beside the other
    seeds' in each decision, and the loop stops when every seed's queue is done. Each seed's outcomes and steps are
    those of :func:`run_episodes_grid` of its policy alone (bit for bit under FMA off, ``tests/test_evaluate.py``).
    """
    seeds = jax.tree_util.tree_leaves(seed_params)[0].shape[0]
    cells = jnp.asarray(values).shape[0]
    lanes = -(-cells * default_lanes(n_episodes) // seeds) if lanes is None else lanes
    grid = _grid_queue(env, params, key, n_episodes, field, values, min(lanes, cells * n_episodes), refill_every)
    init, body = grid.loop(None)
    inits = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (seeds,) + x.shape), init)
    step = jax.vmap(lambda carry, p: body(carry, policy_of(p)))
    result = jax.lax.while_loop(lambda c: jnp.any(c[2]), lambda c: step(c, seed_params), inits)
    unorder = jax.vmap(grid.unorder)
    return EpisodeResults(unorder(result[3]), unorder(result[4]))


class _GridQueue(NamedTuple):
    """A grid's episodes in queue order (:func:`_grid_queue`): ``loop(policy) -> (init, body)`` of their
    ``while_loop`` (``policy`` None: ``body(carry, policy)``), ``unorder(per_episode [n * C]) -> [C, n]``."""

    loop: object
    unorder: object


def _grid_queue(env, params, key, n_episodes: int, field: str, values, lanes, refill_every: int) -> _GridQueue:
    """The cells' episodes of :func:`run_episodes_grid` in one queue of ``lanes`` lanes, checked."""
    values = jnp.asarray(values, jnp.float32)
    cells = values.shape[0]
    lanes = cells * default_lanes(n_episodes) if lanes is None else int(lanes)
    if not 1 <= lanes <= cells * n_episodes:
        raise ConfigError(f"lanes = {lanes} is out of range; allowed: 1 to {cells * n_episodes} (cells x episodes)")
    check_positive_int("refill_every", refill_every)
    per_cell = params.replace(**{field: values})
    axes = batch_axes(params, field)
    # Every episode's start and policy key, cell-major [C, n], then in queue order [n * C]: episode e is episode
    # e // C of cell e % C.
    starts, policy_keys = jax.vmap(lambda p: jax.vmap(lambda i: episode_start(env, p, key, i))(jnp.arange(n_episodes)),
                                   in_axes=(axes,))(per_cell)
    order = lambda x: jnp.swapaxes(x, 0, 1).reshape((cells * n_episodes,) + x.shape[2:])  # noqa: E731
    starts, policy_keys = jax.tree_util.tree_map(order, starts), order(policy_keys)
    lane_params = lambda e: jax.tree_util.tree_map(  # noqa: E731
        lambda v, a: v if a is None else v[e % cells], per_cell, axes)

    def loop(policy):
        return _queue(env, policy, starts, policy_keys, lane_params, lanes, refill_every)

    return _GridQueue(loop, lambda x: x.reshape(n_episodes, cells).T)


def _queue(env, policy, starts, policy_keys, lane_params, lanes: int, refill_every: int):
    """The episodes of ``starts`` (``[E]`` states, their ``policy_keys [E]``, their params ``lane_params(e)``) through
    ``lanes`` lanes, as ``(init, body)`` of a ``while_loop`` that runs while any of the carry's ``running [lanes]``
    (its third part); its fourth and fifth are ``outcomes [E]`` and ``steps [E]``. Each iteration takes
    ``refill_every`` decisions of every lane whose episode runs (an ended one stays as it ended), then gives each lane
    whose episode ended the next one. With ``policy`` None the body is ``body(carry, policy)``."""
    total = policy_keys.shape[0]
    take = lambda e: jax.tree_util.tree_map(lambda x: x[e], starts)  # noqa: E731

    def decide(policy, carry):
        state, episode, running, outcomes, steps = carry

        def lane_step(state, e):
            params = lane_params(e)
            policy_key = jax.random.fold_in(policy_keys[e], env.core_state(state).step)
            return env.step(policy_key, state, policy(policy_key, state, params), params)[1]

        nxt = jax.vmap(lane_step)(state, jnp.minimum(episode, total - 1))
        world = env.core_state(nxt)
        ended = running & (world.outcome != Outcome.RUNNING)
        slot = jnp.where(ended, episode, total)  # out of bounds: dropped
        outcomes = outcomes.at[slot].set(world.outcome.astype(jnp.int32), mode="drop")
        steps = steps.at[slot].set(world.step.astype(jnp.int32), mode="drop")
        state = jax.tree_util.tree_map(lambda n, s: jnp.where(_lanes(running, n), n, s), nxt, state)
        return state, episode, running & ~ended, outcomes, steps

    def body(carry, policy):
        (state, episode, running, outcomes, steps), _ = jax.lax.scan(
            lambda c, _: (decide(policy, c), None), carry[:5], None, length=refill_every)
        queue = carry[5]
        free = (~running) & (episode < total)  # ended since the last refill
        taken = queue + jnp.cumsum(free.astype(jnp.int32)) - 1
        fresh_ok = free & (taken < total)
        fresh = take(jnp.minimum(taken, total - 1))
        state = jax.tree_util.tree_map(lambda f, s: jnp.where(_lanes(fresh_ok, f), f, s), fresh, state)
        episode = jnp.where(free, jnp.where(fresh_ok, taken, total), episode)
        return state, episode, fresh_ok | running, outcomes, steps, queue + jnp.sum(free.astype(jnp.int32))

    first = jnp.arange(lanes, dtype=jnp.int32)
    init = (take(first), first, jnp.ones(lanes, bool), jnp.zeros(total, jnp.int32), jnp.zeros(total, jnp.int32),
            jnp.asarray(lanes, jnp.int32))
    return init, (body if policy is None else (lambda carry: body(carry, policy)))


def check_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`packhunt.params.MODES`, else :class:`ConfigError`."""
    if mode not in MODES:
        raise ConfigError(f"mode = {mode!r} is not known; allowed: 'greedy' or 'sampled'")
    return mode


def choose_actions(logits, mode="greedy", key=None):
    """An actor's actions from its logits ``[..., n_actions]``: int32 ``[...]``, the argmax (``"greedy"``) or a draw
    from their softmax (``"sampled"``, with ``key``); ``mode`` may also be a (traced) bool, True for greedy, so one
    program plays either mode: a ``lax.cond`` takes its mode's branch (under a ``vmap`` that batches the flag, both are
    taken and one kept), each action the one its mode alone would choose."""
    greedy = lambda x: jnp.argmax(x, axis=-1).astype(jnp.int32)  # noqa: E731
    sampled = lambda x: jax.random.categorical(key, x).astype(jnp.int32)  # noqa: E731
    if isinstance(mode, str):
        return greedy(logits) if mode == "greedy" else sampled(logits)
    return jax.lax.cond(mode, greedy, sampled, logits)


def actor_policy(logits_fn, actor_params, env, mode: str = "greedy"):
    """A policy from an actor: ``logits_fn(actor_params, obs [k, env.obs_size]) -> [k, n_actions]``.

    ``mode`` is ``"greedy"`` (argmax) or ``"sampled"``. In the group, every UAV runs the actor on
    its own observation (``env.observe``). In a swarm only the attack group's four UAVs run it
    (``env.observe_group``; the env ignores the backup UAVs' actions, which are set to 0), so the
    network's cost does not grow with the swarm; without grouping (``env.config.grouping`` False)
    every UAV runs it. For a :class:`~packhunt.core.env.StackedEnv` the observations are its stacked
    frames, so the policy takes that env's states: run its episodes in ``env``.
    """
    if isinstance(mode, str):  # else a traced greedy flag (choose_actions)
        check_mode(mode)
    n_groups = env.n_groups

    def choose(key, obs):
        return choose_actions(logits_fn(actor_params, obs), mode, key)

    def policy(key, state, params):
        if n_groups == 1 or not env.config.grouping:
            return choose(key, env.observe(state))
        first = swarm.attack_first(env.core_state(state).enemy_pos[0], params.field_length, n_groups)
        acts = choose(key, env.observe_group(state, first))
        return jax.lax.dynamic_update_slice_in_dim(jnp.zeros(env.n_uavs, jnp.int32), acts, first, 0)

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


def evaluate_grid(env, params, policy, seed: int, n_episodes: int, enemy_max_accels, lanes: int | None = None,
                  on_cell=None) -> list[dict]:
    """Every enemy a_max of ``enemy_max_accels`` as one jitted program, its cells' episodes in one queue (the same
    episodes in each cell): one summary per cell (see :func:`grid_cells`).

    With ``on_cell``, the cells run one after another, each as that program vmapped over one a_max (compiled once,
    the a_max an argument), and ``on_cell(cell)`` is called as each one ends: progress per cell at the same cost,
    with the same outcomes and steps as the one program, bit for bit (``tests/test_evaluate.py``).
    """
    accels = [float(a) for a in enemy_max_accels]
    key = jax.random.PRNGKey(seed)
    if on_cell is None:
        run = jax.jit(lambda p, k: run_episodes_grid(env, p, policy, k, n_episodes, "enemy_max_accel", accels, lanes))
        return grid_cells(env, params, run(params, key), accels, seed)
    run_one = jax.jit(lambda p, k, accel: run_episodes_grid(env, p, policy, k, n_episodes, "enemy_max_accel",
                                                            accel[None], lanes))
    cells = []
    for accel in accels:
        (cell,) = grid_cells(env, params, run_one(params, key, jnp.asarray(accel, jnp.float32)), [accel], seed)
        on_cell(cell)
        cells.append(cell)
    return cells


def grid_cells(env, params, result: EpisodeResults, enemy_max_accels, seed: int) -> list[dict]:
    """One summary (:func:`summarize_results`) per enemy a_max of a ``[len(enemy_max_accels), n]`` grid of results,
    labelled with the swarm's size, the acceleration and its ratio to ours, the episode seed and t_max."""
    outcome, steps = np.asarray(result.outcome), np.asarray(result.steps)
    max_accel = float(params.max_accel)
    cells = []
    for i, accel in enumerate(enemy_max_accels):
        cell = summarize_results(outcome[i], steps[i], env.config.dt)
        cells.append(dict(cell, groups=env.n_groups, uavs=env.n_uavs, enemy_max_accel=accel,
                          accel_ratio=round(accel / max_accel, 4), seed=seed, t_max=env.config.t_max))
    return cells
