"""The JaxMARL wrapper (:mod:`packhunt.wrappers.jaxmarl`): JaxMARL's ``MultiAgentEnv`` API (dicts of agents,
``dones["__all__"]``, its spaces, ``get_avail_actions``, ``obs["world_state"]``), the swarm's backups masked, every step
the core env's step under the same key (auto-reset included), and JaxMARL's own ``LogWrapper`` and ``CTRolloutManager``
over it, jitted and vmapped over 1024 envs. Skipped where jaxmarl is not installed (``make test-all`` installs it)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("jaxmarl")

from jaxmarl.environments.multi_agent_env import MultiAgentEnv  # noqa: E402
from jaxmarl.environments.spaces import Box, Discrete  # noqa: E402
from jaxmarl.wrappers.baselines import CTRolloutManager, LogWrapper  # noqa: E402

import packhunt  # noqa: E402
from packhunt import ConfigError  # noqa: E402
from packhunt.sim import swarm  # noqa: E402
from packhunt.wrappers import jaxmarl_env  # noqa: E402
from packhunt.wrappers.jaxmarl import PackHuntJaxMARLEnv  # noqa: E402
from packhunt.wrappers.spaces import world_state  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCRATCH = ROOT / "checkpoints" / "bio-scratch"  # decides every 5 steps of dt
BATCH = 1024
T_MAX = 2.0  # 10 steps of dt: episodes end (time out at the latest) inside the tests' short rollouts


def random_actions(env, key):
    keys = jax.random.split(key, env.num_agents)
    return {agent: env.action_space(agent).sample(k) for agent, k in zip(env.agents, keys)}


def test_the_api_of_the_swarm():
    env = jaxmarl_env("swarm", groups=2)
    k = 8
    assert isinstance(env, MultiAgentEnv) and env.num_agents == k and env.agents == [f"uav_{i}" for i in range(k)]
    assert env.agent_classes == {"uav": env.agents} and set(env.observation_spaces) == set(env.agents)
    assert all(isinstance(env.observation_space(a), Box) and env.observation_space(a).shape == (12,) for a in env.agents)
    assert all(isinstance(env.action_space(a), Discrete) and env.action_space(a).n == 9 for a in env.agents)
    assert env.world_state_size == 2 * 23 and env.world_state_space.shape == (46,)

    obs, state = env.reset(jax.random.PRNGKey(0))
    assert set(obs) == {*env.agents, "world_state"} and obs["world_state"].shape == (46,)
    np.testing.assert_array_equal(obs["world_state"], world_state(env.env, state))
    assert all(env.observation_space(a).contains(obs[a]) for a in env.agents)
    assert env.world_state_space.contains(obs["world_state"])
    obs, state, rewards, dones, infos = env.step(jax.random.PRNGKey(1), state, random_actions(env, jax.random.PRNGKey(2)))
    assert set(rewards) == set(env.agents) and set(dones) == {*env.agents, "__all__"}
    assert all(rewards[a].shape == () and rewards[a].dtype == jnp.float32 for a in env.agents)
    assert not dones["__all__"] and all(dones[a].dtype == jnp.bool_ for a in env.agents)
    assert {name: value.shape for name, value in infos.items()} == dict.fromkeys(
        ("outcome", "terminated", "truncated", "attack_group", "is_backup", "steps"), (k,))

    # the enemy starts in the last zone: group 1 attacks, group 0's UAVs are backups, allowed id 0 alone
    attacker, _, is_backup = swarm.roles(state.enemy_pos[0], env.params.field_length, 2)
    assert int(attacker) == 1 and list(np.asarray(infos["is_backup"])) == [True] * 4 + [False] * 4
    np.testing.assert_array_equal(infos["is_backup"], is_backup)
    avail = env.get_avail_actions(state)
    assert set(avail) == set(env.agents) and all(avail[a].dtype == jnp.bool_ for a in env.agents)
    for i, agent in enumerate(env.agents):
        np.testing.assert_array_equal(avail[agent], np.arange(9) == 0 if is_backup[i] else np.ones(9, bool))


@pytest.mark.parametrize("obs_stack, decision_period", [(1, 1), pytest.param(2, 5, marks=pytest.mark.slow)])
def test_it_steps_as_the_core_env_under_the_same_keys(obs_stack, decision_period):
    """Reset and step (auto-reset included) are the core env's, stacked and held as asked: JaxMARL's ``step`` splits
    its key as :class:`packhunt.AutoResetWrapper` does. Observations, world states and ends agree bit for bit; a reward
    may round by an ulp (float32), where XLA fuses the vmapped step's sum of eq. (48)'s terms another way."""
    t_max = T_MAX * decision_period
    env = jaxmarl_env("group", obs_stack=obs_stack, decision_period=decision_period, t_max=t_max)
    core, params = packhunt.make("group", t_max=t_max)
    ours = packhunt.AutoResetWrapper(packhunt.actor_env(core, obs_stack, decision_period))
    assert env.env == ours.env and env.decision_period == decision_period

    def rollout(key):
        obs, state = env.reset(key)
        our_obs, our_state = ours.reset(key, params)

        def body(carry, key):
            state, our_state = carry
            actions = random_actions(env, jax.random.fold_in(key, 1))
            obs, state, rewards, dones, _ = env.step(key, state, actions)
            ids = jnp.stack([actions[a] for a in env.agents])
            our_obs, our_state, reward, terminated, truncated, _ = ours.step(key, our_state, ids, params)
            mine = (jnp.stack([obs[a] for a in env.agents]), jnp.stack([rewards[a] for a in env.agents]),
                    dones["__all__"], obs["world_state"])
            theirs = (our_obs, reward, terminated | truncated, world_state(ours, our_state))
            return (state, our_state), (mine, theirs)

        _, (mine, theirs) = jax.lax.scan(body, (state, our_state), jax.random.split(key, 25))
        return (jnp.stack([obs[a] for a in env.agents]), mine), (our_obs, theirs)

    (first, mine), (our_first, theirs) = jax.jit(jax.vmap(rollout))(jax.random.split(jax.random.PRNGKey(7), 8))
    np.testing.assert_array_equal(first, our_first)
    for name, a, b in zip(("obs", "rewards", "dones", "world_state"), mine, theirs):
        if name == "rewards":
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)
    assert 0 < int(mine[2].sum()) < mine[2].size  # episodes ended and restarted inside the rollout


@pytest.mark.slow
def test_jaxmarls_log_wrapper_and_ct_rollout_manager_jitted_over_1024_envs():
    """``CTRolloutManager(LogWrapper(env), 1024)``, as JaxMARL's baselines build it, stepped in a jitted ``lax.scan``.
    The manager's default global state is the agents' observations concatenated, its per-agent observations get one-hot
    agent ids, its reward the sum; at each episode's end the log holds the episode's length (its steps of dt) and return
    (its rewards summed)."""
    env = jaxmarl_env("group", t_max=T_MAX)
    manager = CTRolloutManager(LogWrapper(env), batch_size=BATCH)
    obs, state = manager.batch_reset(jax.random.PRNGKey(0))
    assert obs["__all__"].shape == (BATCH, 4 * 12) and obs["uav_0"].shape == (BATCH, 12 + 4)
    raw = jax.vmap(env.get_obs)(state.env_state)
    np.testing.assert_array_equal(obs["__all__"], jnp.concatenate([raw[a] for a in env.agents], axis=-1))
    np.testing.assert_array_equal(obs["uav_2"][:, 12:], np.tile(np.eye(4)[2], (BATCH, 1)))

    @jax.jit
    def rollout(key, state):
        def body(state, key):
            actions = {a: manager.batch_sample(jax.random.fold_in(key, i), a) for i, a in enumerate(env.agents)}
            obs, state, rewards, dones, infos = manager.batch_step(key, state, actions)
            return state, (obs["__all__"], rewards, dones["__all__"], infos)
        return jax.lax.scan(body, state, jax.random.split(key, 12))[1]

    world, rewards, done, infos = rollout(jax.random.PRNGKey(1), state)
    assert world.shape == (12, BATCH, 48) and done.shape == (12, BATCH) and infos["steps"].shape == (12, BATCH, 4)
    np.testing.assert_allclose(rewards["__all__"], sum(rewards[a] for a in env.agents), rtol=1e-5, atol=1e-5)
    ended = np.asarray(done)
    assert ended[9:11].any(axis=0).all()  # every episode ends by its timeout, at step 10 of dt
    np.testing.assert_array_equal(np.asarray(infos["returned_episode_lengths"])[ended], np.asarray(infos["steps"])[ended])
    assert np.asarray(infos["returned_episode"])[ended].all()
    first_end = ended.argmax(axis=0)
    returns = np.asarray(infos["returned_episode_returns"])[first_end, np.arange(BATCH), 0]
    summed = np.where(np.arange(12)[:, None] <= first_end, np.asarray(rewards["uav_0"]), 0.0).sum(axis=0)
    np.testing.assert_allclose(returns, summed, rtol=1e-5, atol=1e-4)
    assert set(np.unique(np.asarray(infos["outcome"])[ended])) <= {1, 2, 3}
    assert (np.asarray(infos["outcome"])[~ended] == 0).all()


def test_it_takes_an_actor_env_or_a_checkpoints_settings():
    learned = packhunt.load(SCRATCH)
    env = jaxmarl_env("swarm", checkpoint=SCRATCH)
    assert env.decision_period == 5 and env.env == learned.play_env("swarm")[0] and env.num_agents == 12
    assert PackHuntJaxMARLEnv(*learned.play_env("group")).decision_period == 5
    core, params = packhunt.make("group")
    with pytest.raises(ConfigError, match="not an AutoResetWrapper"):
        PackHuntJaxMARLEnv(packhunt.AutoResetWrapper(core), params)
    with pytest.raises(ConfigError, match="decision_period"):
        jaxmarl_env("group", decision_period=0)


def test_packhunt_works_without_jaxmarl():
    """Nothing but this module imports jaxmarl; without it, asking for the wrapper says what to install."""
    code = ("import sys; sys.modules['jaxmarl'] = None\n"
            "import packhunt, packhunt.wrappers, packhunt.wrappers.pettingzoo, packhunt.wrappers.vector\n"
            "packhunt.make('group')\n"
            "try:\n    packhunt.wrappers.jaxmarl_env\nexcept ImportError as err:\n    print(err)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert "pip install 'packhunt[jaxmarl]'" in result.stdout


@pytest.mark.slow
def test_the_readmes_training_loop_runs():
    """The README's JaxMARL loop (the block tagged ``# readme: jaxmarl-loop``, which tests/test_readme.py leaves out) as
    written, its minute cut to a few seconds."""
    blocks = [b for b in re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
              if b.startswith("# readme: jaxmarl-loop\n")]
    assert len(blocks) == 1
    budget = "SECONDS, NUM_ENVS, NUM_STEPS, GAMMA, LAMBDA = 60,"
    assert blocks[0].count(budget) == 1
    namespace: dict = {}
    exec(compile(blocks[0].replace(budget, budget.replace("60", "5")), "README.md: JaxMARL", "exec"), namespace)
    ended, won, returns = sum(namespace["counts"])
    assert len(namespace["counts"]) >= 1 and 0 <= won <= ended and np.isfinite(returns)
