"""Other learners on packhunt: Stable-Baselines3 over the batched env (packhunt.wrappers.sb3) and RLlib over the PettingZoo env.

These need stable-baselines3, torch and ray[rllib], which are not packhunt's dependencies: `make test-clients` builds
.venv-clients with them (requirements-clients.txt) and runs this file there; in the main .venv every test skips.

The README's SB3 and RLlib snippets are SB3_RECIPE and RLLIB_RECIPE below, as written: the README marks each block
with its first line (``# readme: sb3-recipe``, ``# readme: rllib-recipe``), tests/test_readme.py skips blocks so
tagged, and test_readme_recipes_are_the_tested_code checks that the README's text is this file's.
"""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import jax
import numpy as np
import pytest

import packhunt
from packhunt.core.evaluate import evaluate_grid, simulate
from packhunt.core.scripted import get_policy
from packhunt.sim.outcome import Outcome
from packhunt.wrappers.vector import make_vector_env

README = Path(__file__).resolve().parents[1] / "README.md"

SB3_RECIPE = textwrap.dedent('''\
    # readme: sb3-recipe
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    import packhunt
    from packhunt import evaluate_grid
    from packhunt.wrappers import PackHuntSB3VecEnv, make_vector_env, sb3_policy

    torch.set_num_threads(1)  # torch's default threads made PPO's update ~60x slower on a loaded 2-core CPU
    sb3_env = PackHuntSB3VecEnv(make_vector_env("group", num_worlds=16, decision_period=5))  # 64 sub-envs: one per UAV
    model = PPO("MlpPolicy", VecMonitor(sb3_env), n_steps=64, batch_size=1024, seed=0)  # a step: a decision held 1 s
    model.learn(total_timesteps=8192)
    env, params = packhunt.make("group")
    env = sb3_env.wrap(env)  # packhunt eval's episodes, held as in training, the actor exported to jax.numpy
    cells = evaluate_grid(env, params, sb3_policy(model, env), seed=0, n_episodes=100, enemy_max_accels=[0.45])
    print(f"greedy success at a_max 0.45: {cells[0]['success_rate']:.1%}")
    ''')

RLLIB_RECIPE = textwrap.dedent('''\
    # readme: rllib-recipe
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments
    from ray.tune.registry import register_env

    from packhunt.wrappers import parallel_env

    def make_env(config=None):
        return ParallelPettingZooEnv(parallel_env("group", render_mode="rgb_array"))

    register_env("packhunt-group", make_env)  # then e.g. PPOConfig().environment("packhunt-group")
    env = make_env()
    check_multiagent_environments(env)
    observations, infos = env.reset(seed=0)
    frame = env.render()  # uint8 [H, W, 3]
    ''')


def run_recipe(code: str) -> dict:
    namespace: dict = {}
    exec(compile(code, "README recipe", "exec"), namespace)
    return namespace


def readme_block(tag: str) -> str | None:
    for block in re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S):
        if block.startswith(f"# readme: {tag}\n"):
            return block
    return None


@pytest.mark.parametrize("tag, code", [("sb3-recipe", SB3_RECIPE), ("rllib-recipe", RLLIB_RECIPE)])
def test_readme_recipes_are_the_tested_code(tag, code):
    block = readme_block(tag)
    if block is None:
        pytest.skip(f"README.md has no python block tagged '# readme: {tag}' yet")
    assert block == code


# -- Stable-Baselines3 ----------------------------------------------------------------------------
def sb3():
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    import torch

    from packhunt.wrappers import sb3 as adapter

    torch.set_num_threads(1)
    return adapter


def success_layouts(vector):
    """World 0 about to succeed (four UAVs 2 m around the enemy), the other worlds in the paper's layout."""
    params = jax.tree_util.tree_map(lambda x: x[0] if np.ndim(x) else x, vector.params)
    line = np.array([[20.0, 35.0], [20.0, 45.0], [20.0, 55.0], [20.0, 65.0]])
    around = {"base": [10.0, 50.0], "uav_pos": [[52.0, 50.0], [48.0, 50.0], [50.0, 52.0], [50.0, 48.0]],
              "enemy_pos": [50.0, 50.0]}
    normal = {"base": [10.0, 50.0], "uav_pos": line, "enemy_pos": [90.0, 50.0]}
    states = [vector.core.reset_to(layout, params)[1] for layout in [around] + [normal] * (vector.num_worlds - 1)]
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *states)


def test_sb3_vec_env_conventions():
    """Shapes and dtypes; on a done sub-env ``terminal_observation`` and ``TimeLimit.truncated`` (False on a
    success, True on a timeout); the next observation is a new episode's."""
    adapter = sb3()
    venv = adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=4, t_max=2.0))  # 10 steps an episode
    assert venv.num_envs == 16 and venv.observation_space.shape == (12,) and venv.action_space.n == 9
    obs = venv.reset()
    assert obs.shape == (16, 12) and obs.dtype == np.float32
    venv.venv.set_states(success_layouts(venv.venv))
    obs, rewards, dones, infos = venv.step(np.zeros(16, int))
    assert rewards.shape == (16,) and rewards.dtype == np.float32 and dones.dtype == bool and len(infos) == 16
    np.testing.assert_array_equal(dones, np.repeat([True, False, False, False], 4))
    for info in infos[:4]:
        assert info["TimeLimit.truncated"] is False and info["is_success"] is True
        assert info["terminal_observation"].shape == (12,) and info["outcome"] == Outcome.SUCCESS
    assert all("terminal_observation" not in info for info in infos[4:])
    for t in range(2, 11):
        last = obs
        obs, rewards, dones, infos = venv.step(np.array([venv.action_space.sample() for _ in range(16)]))
    assert dones[4:].all() and not dones[:4].any()  # world 0 restarted at step 1: it is 9 steps into its episode
    for i in range(4, 16):
        assert infos[i]["TimeLimit.truncated"] is True and infos[i]["is_success"] is False  # a timeout: bootstrap
        assert infos[i]["outcome"] == Outcome.TIMEOUT and infos[i]["terminal_observation"].shape == (12,)
        assert not np.allclose(infos[i]["terminal_observation"], obs[i])
    assert not np.allclose(last[4:], obs[4:])
    assert venv.env_is_wrapped(object) == [False] * 16 and venv.get_attr("num_worlds") == [4] * 16
    assert venv.env_method("set_enemy_max_accel", 0.3, indices=[0]) == [None]
    venv.close()


def test_sb3_handover_is_a_truncation():
    """In the swarm, a sub-env whose UAV leaves the attack group is done with TimeLimit.truncated (SB3 bootstraps
    from the old UAV's last observation) and no is_success."""
    adapter = sb3()
    vector = make_vector_env("swarm", num_worlds=2)
    venv = adapter.PackHuntSB3VecEnv(vector)
    venv.reset()
    params = jax.tree_util.tree_map(lambda x: x[0] if np.ndim(x) else x, vector.params)
    uav = np.array([[x, 35.0 + 10 * i] for x in (20.0, 78.3, 130.0) for i in range(4)])
    crossing = {"base": [10.0, 50.0], "uav_pos": uav, "enemy_pos": [116.8, 50.0], "enemy_vel": [-1.5, 0.0]}
    still = {"base": [10.0, 50.0], "uav_pos": uav, "enemy_pos": [160.0, 50.0]}
    states = [vector.core.reset_to(layout, params)[1] for layout in (crossing, still)]
    vector.set_states(jax.tree_util.tree_map(lambda *xs: np.stack(xs), *states))
    obs, _, dones, infos = venv.step(np.zeros(8, int))
    np.testing.assert_array_equal(dones, np.repeat([True, False], 4))
    for info in infos[:4]:
        assert info["TimeLimit.truncated"] is True and info["handover"] is True and "is_success" not in info
        assert info["outcome"] == Outcome.RUNNING and info["terminal_observation"].shape == (12,)
        assert info["outcome"] is Outcome.RUNNING and info["outcome_name"] == "running"



def test_sb3_infos_carry_the_cores_outcome_code():
    """Each world plays one whole episode under the formation controller (world 0 from 2 m round the enemy, world 1
    with the enemy 2 m from the base, worlds 2 and 3 in the paper's layout; t_max 2 s). Each of its 4 SB3 envs ends
    with ``outcome`` the :class:`packhunt.Outcome` of the same episode played by the core (``evaluate.simulate``),
    equal to its name (the PettingZoo wrapper's old string) and ``outcome_name`` that name; ``is_success`` and
    ``TimeLimit.truncated`` follow from the code."""
    adapter = sb3()
    vector = make_vector_env("group", num_worlds=4, t_max=2.0)
    venv = adapter.PackHuntSB3VecEnv(vector)
    venv.reset()
    params = jax.tree_util.tree_map(lambda x: x[0] if np.ndim(x) else x, vector.params)
    line = np.array([[20.0, 35.0], [20.0, 45.0], [20.0, 55.0], [20.0, 65.0]])
    layouts = [{"base": [10.0, 50.0], "uav_pos": [[52.0, 50.0], [48.0, 50.0], [50.0, 52.0], [50.0, 48.0]],
                "enemy_pos": [50.0, 50.0]},
               {"base": [10.0, 50.0], "uav_pos": line, "enemy_pos": [12.0, 50.0]}]
    layouts += [{"base": [10.0, 50.0], "uav_pos": line, "enemy_pos": [90.0, 50.0]}] * 2
    states = [vector.core.reset_to(layout, params)[1] for layout in layouts]
    vector.set_states(jax.tree_util.tree_map(lambda *xs: np.stack(xs), *states))
    policy = get_policy("formation", vector.core)
    want = [Outcome(int(simulate(vector.core, params, policy, jax.random.PRNGKey(0), state).outcome))
            for state in states]
    assert set(want) == {Outcome.SUCCESS, Outcome.EXPOSED, Outcome.TIMEOUT}
    batched = jax.jit(jax.vmap(policy, in_axes=(None, 0, None)))
    ended: dict[int, dict] = {}
    while len(ended) < 16:
        _, _, dones, infos = venv.step(np.asarray(batched(None, vector.states, params)).reshape(-1))
        for i in np.flatnonzero(dones):
            ended.setdefault(int(i), infos[i])
    for i, info in ended.items():
        code = want[i // 4]
        assert type(info["outcome"]) is Outcome and info["outcome"] is code and info["outcome"] == int(code)
        assert info["outcome_name"] == code.name.lower() and info["outcome"] == code.name.lower()
        assert info["is_success"] is (code == Outcome.SUCCESS) and info["TimeLimit.truncated"] is (code == Outcome.TIMEOUT)
    venv.close()

def test_sb3_seed_then_reset_is_reproducible():
    adapter = sb3()
    venv = adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=4))
    assert venv.seed(3) == [3] * 16
    first = venv.reset()
    again = venv.reset()  # unseeded: the next layouts of seed 3's stream
    venv.seed(3)
    np.testing.assert_array_equal(venv.reset(), first)
    np.testing.assert_array_equal(venv.reset(), again)
    assert not np.array_equal(first, again)
    venv.seed(4)
    assert not np.array_equal(venv.reset(), first)


def test_sb3_vec_monitor_records_episodes():
    adapter = sb3()
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=2, t_max=2.0)))
    venv.reset()
    for _ in range(10):
        _, rewards, dones, infos = venv.step(np.zeros(8, int))
    assert dones.all()
    for info in infos:
        assert info["episode"]["l"] == 10 and np.isfinite(info["episode"]["r"])


def test_sb3_ppo_learns_a_few_thousand_steps():
    adapter = sb3()
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecNormalize(VecMonitor(adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=8, t_max=20.0))))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=512, n_epochs=2, seed=0)
    model.learn(total_timesteps=4096)
    assert model.num_timesteps >= 4096
    assert len(model.ep_info_buffer) > 0  # VecMonitor's episodes reached SB3's logger


def test_exported_actor_matches_torch():
    """The jax.numpy actor of sb3_policy gives the logits of SB3's torch policy, with and without VecNormalize."""
    adapter = sb3()
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    vector = make_vector_env("swarm", num_worlds=8)
    venv = VecNormalize(adapter.PackHuntSB3VecEnv(vector))
    model = PPO("MlpPolicy", venv, seed=1, policy_kwargs={"net_arch": [32, 16]})
    with torch.no_grad():
        for p in model.policy.action_net.parameters():  # spread the logits beyond SB3's 0.01-gain start
            p.mul_(100.0)
    obs = venv.reset()
    for _ in range(5):
        obs, *_ = venv.step(np.array([venv.action_space.sample() for _ in range(venv.num_envs)]))
    raw = venv.get_original_obs()
    for normalizer, seen in ((None, raw), (venv, obs)):
        logits_fn, actor = adapter.sb3_actor(model, normalizer)
        ours = np.asarray(logits_fn(actor, raw))
        policy = model.policy
        with torch.no_grad():
            features = policy.extract_features(torch.as_tensor(seen), policy.pi_features_extractor)
            want = policy.action_net(policy.mlp_extractor.forward_actor(features)).numpy()
        np.testing.assert_allclose(ours, want, rtol=1e-5, atol=1e-5)
        assert np.std(want) > 0.1


def test_sb3_policy_runs_packhunt_eval_episodes():
    adapter = sb3()
    from stable_baselines3 import PPO

    venv = adapter.PackHuntSB3VecEnv(make_vector_env("swarm", num_worlds=2))
    model = PPO("MlpPolicy", venv, seed=0)
    env, params = packhunt.make("swarm", t_max=10.0)
    cells = evaluate_grid(env, params, adapter.sb3_policy(model, env), seed=0, n_episodes=16, enemy_max_accels=[0.45])
    assert cells[0]["episodes"] == 16 and 0.0 <= cells[0]["success_rate"] <= 1.0
    with pytest.raises(packhunt.ConfigError):
        adapter.sb3_policy(model, object())


def test_sb3_recipe_runs_as_written(capsys):
    sb3()
    namespace = run_recipe(SB3_RECIPE)
    assert namespace["model"].num_timesteps >= 8192
    assert "greedy success at a_max 0.45" in capsys.readouterr().out


def test_sb3_decision_period_holds_and_sums():
    """With decision_period 5 one SB3 step is 5 steps of dt: its observation the one after them, its reward their
    sum (the same batched env deciding every step, given the action 5 times); the adapter and SB3's wrappers hand
    the period on, and ``wrap`` gives the held env that packhunt eval's episodes of such a policy run in."""
    adapter = sb3()
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from packhunt.core.env import HeldEnv

    held = adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=2, decision_period=5))
    every = adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=2))
    held.seed(7), every.seed(7)
    np.testing.assert_array_equal(held.reset(), every.reset())
    actions = np.array([1, 2, 3, 4, 5, 6, 7, 8])
    obs, rewards, dones, _ = held.step(actions)
    steps = [every.step(actions) for _ in range(5)]
    np.testing.assert_allclose(rewards, sum(step[1] for step in steps), rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(obs, steps[-1][0], rtol=1e-5, atol=1e-5)
    assert not dones.any() and not any(step[2].any() for step in steps)
    wrapped = VecNormalize(VecMonitor(held))
    assert held.decision_period == 5 and wrapped.decision_period == 5 and wrapped.get_attr("decision_period")[0] == 5
    core, _ = packhunt.make("group")
    env = wrapped.wrap(core)
    assert isinstance(env, HeldEnv) and env.decision_period == 5 and env.env is core
    assert every.wrap(core) is core
    stacked = adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=1, obs_stack=2, decision_period=3))
    assert stacked.wrap(core).decision_period == 3 and stacked.wrap(core).obs_size == 24
    with pytest.raises(packhunt.ConfigError, match="env = "):
        held.wrap(held.venv)


def test_sb3_policy_plays_the_held_env():
    """sb3_policy of the SB3 env or of its batched env is the policy of ``wrap(core)``: in that env, the same
    outcomes and steps (counted in dt) as the policy made from the held env itself."""
    adapter = sb3()
    from stable_baselines3 import PPO

    sb3_env = adapter.PackHuntSB3VecEnv(make_vector_env("group", num_worlds=2, decision_period=5))
    model = PPO("MlpPolicy", sb3_env, seed=0)
    core, params = packhunt.make("group", t_max=20.0)
    env = sb3_env.wrap(core)
    runs = [evaluate_grid(env, params, adapter.sb3_policy(model, source), seed=0, n_episodes=16,
                          enemy_max_accels=[0.45])[0] for source in (env, sb3_env, sb3_env.venv)]
    assert runs[0] == runs[1] == runs[2] and runs[0]["episodes"] == 16 and runs[0]["t_max"] == 20.0


def test_sb3_example_runs_end_to_end(capsys):
    """examples/sb3_ppo.py with its decision period on a tiny budget: it trains, keeps the best sampled policy,
    and reports sampled and greedy success at each a_max beside constant:approach."""
    sb3()
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "examples" / "sb3_ppo.py"
    spec = importlib.util.spec_from_file_location("sb3_ppo_example", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    with pytest.raises(SystemExit):
        example.parse_args(["--decision-period", "0"])
    assert "--decision-period 0 is out of range" in capsys.readouterr().err
    assert example.main(["--minutes", "0.05", "--worlds", "4", "--n-steps", "16", "--batch-size", "64",
                         "--episodes", "8", "--eval-every", "1", "--check-every", "1"]) == 0
    out = capsys.readouterr().out
    result = json.loads(next(line for line in out.splitlines() if line.startswith('{"sampled_success"')))
    assert result["decision_period"] == 5 and result["episodes"] == 8
    assert set(result["by_accel"]) == {"0.45", "0.5", "0.55", "0.6"}
    assert 0.0 <= result["sampled_success"] <= 1.0 and 0.0 <= result["best_held_out_sampled"] <= 1.0


# -- RLlib ----------------------------------------------------------------------------------------
def rllib():
    pytest.importorskip("ray.rllib")


def test_rllib_wrapper_builds_and_passes_its_checks():
    rllib()
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    from packhunt.wrappers import parallel_env

    for scenario in ("group", "swarm"):
        env = ParallelPettingZooEnv(parallel_env(scenario))
        check_multiagent_environments(env)
        observations, _ = env.reset(seed=0)
        assert set(observations) == set(env.possible_agents)


def test_rllib_recipe_runs_as_written():
    """Also renders through RLlib's wrapper, which calls ``render(mode)`` (the PettingZoo env accepts the mode)."""
    rllib()
    namespace = run_recipe(RLLIB_RECIPE)
    frame = namespace["frame"]
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
