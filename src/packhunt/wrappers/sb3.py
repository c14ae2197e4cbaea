"""Stable-Baselines3 over the batched env: a ``VecEnv`` adapter, and SB3 policies run in ``packhunt eval``'s episodes.

This module imports ``stable_baselines3`` (and so torch) at its top; nothing in packhunt imports it, and
neither is a dependency of packhunt: install them beside it (``requirements-clients.txt``, ``make
test-clients``). Use it as::

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    import packhunt
    from packhunt.core.evaluate import evaluate_grid
    from packhunt.wrappers.sb3 import PackHuntSB3VecEnv, sb3_policy
    from packhunt.wrappers.vector import make_vector_env

    torch.set_num_threads(1)
    sb3_env = PackHuntSB3VecEnv(make_vector_env("group", num_worlds=64, decision_period=5))  # a decision every 1 s
    model = PPO("MlpPolicy", VecMonitor(sb3_env), gamma=0.99, seed=0).learn(100_000)  # gamma counts decisions
    env, params = packhunt.make("group")
    env = sb3_env.wrap(env)  # packhunt eval's episodes, played as the model was trained: held for 5 steps
    cells = evaluate_grid(env, params, sb3_policy(model, env), seed=0, n_episodes=1000, enemy_max_accels=[0.45])

* :class:`PackHuntSB3VecEnv`: SB3's ``VecEnv`` over a :class:`~packhunt.wrappers.vector.PackHuntVectorEnv`, one SB3
  env per sub-env (acting UAV). ``reset()`` returns the observations only; ``step_wait()`` gives
  ``dones = terminated | truncated`` and per sub-env info dicts. A sub-env that is done has
  ``terminal_observation`` (its last observation, before the autoreset) and ``TimeLimit.truncated``: True
  for a truncation that is not a termination (the timeout, and the swarm's handover, so SB3 bootstraps
  from the last observation); an episode that ended by the task's rules also has ``is_success``, which
  SB3 logs as ``rollout/success_rate``. Every done sub-env has ``outcome``, the code as :class:`packhunt.Outcome`
  (``Outcome.RUNNING`` for a handover's truncation), ``outcome_name``, its name (``"success"``, ...), and
  ``handover``. ``seed(s)`` applies at the next ``reset()``, as
  SB3 expects. One SB3 step is one step of the batched env: with its ``decision_period`` > 1 one decision,
  the action held for up to ``decision_period`` steps of dt and the rewards summed (so SB3's ``gamma``, ``n_steps`` and
  ``num_timesteps`` count decisions). :meth:`PackHuntSB3VecEnv.wrap` gives the env a policy trained on it
  plays ``packhunt eval``'s episodes in: :func:`packhunt.core.env.actor_env` of its ``obs_stack`` and
  ``decision_period``, as :meth:`packhunt.app.trained.TrainedPolicy.wrap` does for a checkpoint.
* :func:`sb3_policy`: an SB3 ``ActorCriticPolicy`` (``MlpPolicy``) on a ``Discrete`` action space, exported
  into a pure ``jax.numpy`` function of the observation (its ``Linear`` layers as arrays, the observation
  normalisation of a ``VecNormalize`` if given), as a packhunt policy for
  :func:`packhunt.core.evaluate.evaluate_grid`'s vmapped episodes; run them in ``wrap(env)`` (for a decision
  period of 1 and no stack, ``env`` itself).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import torch
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from packhunt.core.env import ACTOR_ENVS, actor_env
from packhunt.core.evaluate import actor_policy
from packhunt.params import ConfigError
from packhunt.sim.outcome import Outcome, outcome_name
from packhunt.wrappers.vector import PackHuntVectorEnv

ACTIVATIONS = {
    torch.nn.Tanh: jnp.tanh,
    torch.nn.ReLU: jax.nn.relu,
    torch.nn.ELU: jax.nn.elu,
    torch.nn.SiLU: jax.nn.silu,
    torch.nn.Sigmoid: jax.nn.sigmoid,
}


class PackHuntSB3VecEnv(VecEnv):
    """SB3's ``VecEnv`` over ``venv`` (a :class:`~packhunt.wrappers.vector.PackHuntVectorEnv`): see the module docstring.

    The sub-envs share one batched env, so ``get_attr`` reads ``venv``'s attribute once for every index,
    ``set_attr`` sets it on ``venv`` (for all sub-envs) and ``env_method`` calls it once on ``venv`` and hands
    every index the result; no sub-env is wrapped in a gymnasium wrapper. ``obs_stack`` and ``decision_period``
    are ``venv``'s (SB3's wrappers, ``VecMonitor`` and ``VecNormalize``, hand them and :meth:`wrap` on).
    """

    def __init__(self, venv: PackHuntVectorEnv):
        if not isinstance(venv, PackHuntVectorEnv):
            raise ConfigError(f"venv = {venv!r} is not a packhunt.wrappers.vector.PackHuntVectorEnv")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None

    @property
    def obs_stack(self) -> int:
        return self.venv.obs_stack

    @property
    def decision_period(self) -> int:
        """Steps of dt one SB3 step holds the actions for (``venv.decision_period``)."""
        return self.venv.decision_period

    def wrap(self, env):
        """The env a policy trained on this one plays in, from ``env`` (a core, e.g. ``packhunt.make``'s):
        :func:`packhunt.core.env.actor_env` of ``venv``'s ``obs_stack`` and ``decision_period`` (``env``'s core itself
        for 1 and 1). Run :func:`sb3_policy`'s episodes in it."""
        if not isinstance(env, ACTOR_ENVS):
            raise ConfigError(f"env = {env!r} is not a PackHuntEnv (or its stack or held env); allowed: e.g. "
                              "packhunt.make(...)[0]")
        return actor_env(env, self.obs_stack, self.decision_period)

    def reset(self) -> np.ndarray:
        obs, infos = self.venv.reset(seed=self._seed)
        self._seed = None
        self._reset_seeds()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs).astype(np.int64)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        obs, reward, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        timeout = (truncated & ~terminated).tolist()
        out: list[dict[str, Any]] = [{"TimeLimit.truncated": t} for t in timeout]
        if dones.any():
            final, final_obs = infos["final_info"], infos["final_obs"]
            for i in np.flatnonzero(dones):
                info = out[i]
                info["terminal_observation"] = final_obs[i]
                code = Outcome(int(final["outcome"][i]))
                info.update(outcome=code, outcome_name=outcome_name(code), handover=bool(final["handover"][i]))
                if code != Outcome.RUNNING:  # an episode that ended by the task's rules
                    info["is_success"] = code == Outcome.SUCCESS
        return obs, reward.astype(np.float32), dones, out

    def seed(self, seed: int | None = None) -> list[int | None]:
        """The seed of the next ``reset()`` (worlds draw their keys from it, see :mod:`packhunt.wrappers.vector`)."""
        self._seed = None if seed is None else int(seed)
        return [self._seed] * self.num_envs

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> list[np.ndarray | None]:
        return [self.venv.render()]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """World 0's frame (``render_mode="rgb_array"`` of the batched env), or None."""
        if self.venv.render_mode is None or mode not in (None, "rgb_array"):
            return None
        return self.venv.render()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * len(list(self._get_indices(indices)))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))


# -- SB3 policies as packhunt policies --------------------------------------------------------------
def export_actor(policy) -> dict:
    """The actor of an SB3 ``ActorCriticPolicy`` on a ``Box`` observation and a ``Discrete`` action space, as
    numpy: ``{"layers": [(W [in, out], b [out]), ...], "activation": torch module class}``, the last layer
    the action net (logits)."""
    if not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise ConfigError(f"features extractor {type(policy.pi_features_extractor).__name__} is not supported; "
                          "allowed: FlattenExtractor (MlpPolicy's)")
    if not isinstance(policy.action_net, torch.nn.Linear) or not hasattr(policy.action_space, "n"):
        raise ConfigError("the policy's action space is not Discrete; allowed: a packhunt env's Discrete actions")
    layers, activation = [], None
    for module in policy.mlp_extractor.policy_net:
        if isinstance(module, torch.nn.Linear):
            layers.append(module)
        elif type(module) in ACTIVATIONS:
            activation = type(module)
        else:
            raise ConfigError(f"layer {type(module).__name__} is not supported; allowed: Linear and "
                              f"{', '.join(a.__name__ for a in ACTIVATIONS)}")
    layers.append(policy.action_net)
    weights = [(m.weight.detach().cpu().numpy().T.astype(np.float32), m.bias.detach().cpu().numpy().astype(np.float32))
               for m in layers]
    return {"layers": weights, "activation": activation}


def normalizer_params(normalizer) -> dict | None:
    """A ``VecNormalize``'s observation statistics (``mean``, ``scale`` = 1 / sqrt(var + eps), ``clip``), or None."""
    if normalizer is None or not getattr(normalizer, "norm_obs", False):
        return None
    rms = normalizer.obs_rms
    return {"mean": np.asarray(rms.mean, np.float32),
            "scale": (1.0 / np.sqrt(np.asarray(rms.var, np.float64) + normalizer.epsilon)).astype(np.float32),
            "clip": np.float32(normalizer.clip_obs)}


def make_logits_fn(activation):
    """``logits(actor, obs [..., 12 obs_stack]) -> [..., n_actions]`` for ``actor = {"layers": ..., "obs": ...}``:
    the MLP of :func:`export_actor` in ``jax.numpy``, after the ``VecNormalize`` transform when ``actor["obs"]`` is
    set."""
    act = ACTIVATIONS.get(activation, jnp.tanh)

    def logits(actor, obs):
        x = jnp.asarray(obs, jnp.float32)
        if actor["obs"] is not None:
            norm = actor["obs"]
            x = jnp.clip((x - norm["mean"]) * norm["scale"], -norm["clip"], norm["clip"])
        *hidden, (w_out, b_out) = actor["layers"]
        for w, b in hidden:
            x = act(x @ w + b)
        return x @ w_out + b_out

    return logits


def sb3_actor(model, normalizer=None):
    """``(logits_fn, actor)`` of an SB3 model (or its policy): ``logits_fn(actor, obs)`` in ``jax.numpy``."""
    policy = getattr(model, "policy", model)
    exported = export_actor(policy)
    actor = {"layers": [(jnp.asarray(w), jnp.asarray(b)) for w, b in exported["layers"]],
             "obs": None if (stats := normalizer_params(normalizer)) is None else
             {k: jnp.asarray(v) for k, v in stats.items()}}
    return make_logits_fn(exported["activation"]), actor


def sb3_policy(model, env, normalizer=None, mode: str = "greedy"):
    """A packhunt policy ``policy(key, state, params) -> actions`` from an SB3 model trained on the batched env.

    ``env`` is the core env the episodes run in: for a model trained on a :class:`PackHuntSB3VecEnv`
    ``sb3_env``, ``sb3_env.wrap(core)`` (its stack and its decision period; a :class:`~packhunt.core.env.PackHuntEnv`
    for 1 and 1), or a :class:`~packhunt.wrappers.vector.PackHuntVectorEnv` or :class:`PackHuntSB3VecEnv`, whose wrapped
    core is taken (run the episodes in that env: ``sb3_env.wrap(core)``). ``normalizer`` is the ``VecNormalize``
    the model was trained behind, if any. As :func:`packhunt.core.evaluate.actor_policy`: in the group every UAV
    runs the actor on its own observation, in a swarm the attack group's four do, ``mode`` ``"greedy"``
    (argmax) or ``"sampled"``. Pass it to :func:`packhunt.core.evaluate.evaluate_grid` with the same env.
    """
    if isinstance(env, PackHuntVectorEnv):
        env = actor_env(env.core, env.obs_stack, env.decision_period)
    elif isinstance(env, PackHuntSB3VecEnv):
        env = env.wrap(env.venv.core)
    if not isinstance(env, ACTOR_ENVS):
        raise ConfigError(f"env = {env!r} is none of a PackHuntEnv (or its stack or held env), a PackHuntVectorEnv "
                          "or a PackHuntSB3VecEnv")
    logits_fn, actor = sb3_actor(model, normalizer)
    return actor_policy(logits_fn, actor, env, mode)


__all__ = ["PackHuntSB3VecEnv", "export_actor", "make_logits_fn", "normalizer_params", "sb3_actor", "sb3_policy"]
