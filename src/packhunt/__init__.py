"""packhunt: the bio-inspired UAV-swarm attack-defense world of Wang et al. (Biomimetics 2023) in JAX."""

import os as _os

# XLA CPU defaults, set before the backend starts; an explicit choice in XLA_FLAGS wins (docs/decisions.md).
# R1: the concurrency-optimised scheduler can deadlock at random, idle in every thread, when a vmapped while_loop
#     (our batched episodes, vmapped again over seeds or parameters) runs under it (jaxlib 0.10.2).
# R12: YNNPACK fusions of the small reductions of a vmapped step (norms, sums over 4 UAVs) cost more than the rest of
#     the step: 256 worlds' core step took about 2x as long with them.
_DEFAULTS = {"--xla_cpu_enable_concurrency_optimized_scheduler": "false", "--xla_cpu_experimental_ynn_fusion_type": ""}
for _flag, _value in _DEFAULTS.items():
    if _flag not in _os.environ.get("XLA_FLAGS", ""):
        _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + f" {_flag}={_value}").strip()

# The one home of each name a user imports (the wrappers for other libraries: packhunt.wrappers).
from packhunt.core.env import AutoResetWrapper, PackHuntEnv, StackedEnv, actor_env, hold, make, stack
from packhunt.core.evaluate import evaluate_grid
from packhunt.params import ConfigError, EnvConfig, EnvParams, batch_axes
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState
from packhunt.version import __version__

__all__ = ["AutoResetWrapper", "ConfigError", "EnvConfig", "EnvParams", "EnvState", "Outcome", "PackHuntEnv", "StackedEnv",
           "actor_env", "batch_axes", "evaluate_grid", "hold", "make", "stack"]
