"""The wrappers for other libraries, over one shared module of spaces (:mod:`packhunt.wrappers.spaces`): PettingZoo
(:func:`parallel_env`), JaxMARL (:func:`jaxmarl_env`, a ``MultiAgentEnv``; jaxmarl is optional, imported only when
asked for), the Gymnasium vector env (:func:`make_vector_env`) and its Stable-Baselines3 adapter
(:class:`PackHuntSB3VecEnv`, :func:`sb3_policy`; they import torch and SB3, so only when asked for).

    from packhunt.wrappers import jaxmarl_env, make_vector_env, parallel_env

Each name is imported on first use, so ``import packhunt.wrappers`` loads none of those libraries.
"""

import importlib

_HOMES = {"parallel_env": "pettingzoo", "PackHuntParallelEnv": "pettingzoo", "make_vector_env": "vector",
          "PackHuntVectorEnv": "vector", "PackHuntSB3VecEnv": "sb3", "sb3_policy": "sb3", "sb3_actor": "sb3",
          "jaxmarl_env": "jaxmarl", "PackHuntJaxMARLEnv": "jaxmarl"}


def __getattr__(name):
    if name not in _HOMES:
        raise AttributeError(f"module 'packhunt.wrappers' has no attribute {name!r}")
    return getattr(importlib.import_module(f"packhunt.wrappers.{_HOMES[name]}"), name)


__all__ = sorted(_HOMES)
