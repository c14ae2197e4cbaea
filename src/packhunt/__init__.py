"""packhunt: the bio-inspired UAV-swarm attack-defense world of Wang et al. (Biomimetics 2023) in JAX."""

import os as _os

# XLA's CPU runtime (jaxlib 0.10.2) can deadlock at random, idle in every thread, when a vmapped while_loop
# (our batched episodes, vmapped again over seeds or parameters) runs under its concurrency-optimised scheduler;
# the default scheduler does not (docs/decisions.md, R1). Set before the backend starts; an explicit choice wins.
_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler"
if _FLAG not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + f" {_FLAG}=false").strip()

from packhunt.env import AutoResetWrapper, PackHuntEnv, StackedEnv, make, stack
from packhunt.params import ConfigError, EnvConfig, EnvParams
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState
from packhunt.version import __version__

__all__ = ["AutoResetWrapper", "ConfigError", "EnvConfig", "EnvParams", "EnvState", "Outcome", "PackHuntEnv", "StackedEnv",
           "make", "stack"]
