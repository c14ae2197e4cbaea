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

# The one home of each name a user imports (the wrappers for other libraries: packhunt.wrappers), each loaded when it
# is first read (PEP 562): importing a light module of the package (packhunt.assignments, the CLI's parsers) loads no jax.
_HOMES = {"AutoResetWrapper": "packhunt.core.env", "PackHuntEnv": "packhunt.core.env", "StackedEnv": "packhunt.core.env",
          "actor_env": "packhunt.core.env", "hold": "packhunt.core.env", "make": "packhunt.core.factory",
          "stack": "packhunt.core.env", "evaluate_grid": "packhunt.core.evaluate", "ConfigError": "packhunt.params",
          "EnvConfig": "packhunt.params", "EnvParams": "packhunt.params", "batch_axes": "packhunt.params",
          "Outcome": "packhunt.sim.outcome", "EnvState": "packhunt.sim.state", "load": "packhunt.app.trained"}

from packhunt.version import __version__

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    """``packhunt.NAME`` of :data:`__all__`, imported from its home on first use."""
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES})
