"""packhunt: the bio-inspired UAV-swarm attack-defense world of Wang et al. (Biomimetics 2023) in JAX."""

from packhunt.env import AutoResetWrapper, PackHuntEnv, make
from packhunt.params import ConfigError, EnvConfig, EnvParams
from packhunt.sim.outcome import Outcome
from packhunt.sim.state import EnvState

__version__ = "0.1.0"

__all__ = ["AutoResetWrapper", "ConfigError", "EnvConfig", "EnvParams", "EnvState", "Outcome", "PackHuntEnv", "make"]
