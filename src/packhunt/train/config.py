"""Training configuration: a frozen dataclass whose field docstrings are the CLI's ``--help``."""

from __future__ import annotations

import dataclasses
from typing import Any

from packhunt.params import UAVS_PER_GROUP, ConfigError, field_docs


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """MAPPO hyperparameters. Presets: ``fast`` (2-core CPU) and ``paper`` (Table 2 in ML-Agents' terms)."""

    preset: str = "fast"
    """the preset these values started from ('fast' or 'paper')."""
    action_space: str = "bio"
    """'bio' (9 bio-inspired actions) or 'original' (up, down, left, right, void)."""
    enemy_accel: float = 0.45
    """enemy's maximum acceleration during training [m/s^2]."""
    seed: int = 0
    """PRNG seed of the networks, the episodes and the sampling."""
    num_seeds: int = 1
    """independent runs trained at once by vmap over seeds (seed, seed+1, ...)."""
    total_steps: int = 2_000_000
    """environment steps to train for (each step moves all 4 UAVs of one env)."""
    num_envs: int = 512
    """parallel environments in the rollout."""
    rollout_len: int = 32
    """steps per environment per update (ML-Agents' time horizon)."""
    num_epochs: int = 2
    """passes over each rollout."""
    num_minibatches: int = 2
    """minibatches per epoch."""
    lr: float = 3e-4
    """Adam learning rate."""
    anneal_lr: bool = True
    """decay the learning rate linearly to 0 over total_steps."""
    gamma: float = 0.99
    """discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_eps: float = 0.2
    """PPO clipping epsilon (policy and value)."""
    ent_coef: float = 0.01
    """entropy bonus (ML-Agents' beta)."""
    vf_coef: float = 0.5
    """weight of the value loss."""
    max_grad_norm: float = 0.5
    """global gradient-norm clip."""
    reward_scale: float = 0.1
    """factor applied to the eq. (48) reward before learning."""
    hidden: int = 64
    """units per hidden layer, actor and critic."""
    layers: int = 2
    """hidden layers, actor and critic."""
    updates_per_chunk: int = 10
    """updates per jitted chunk; logging, checkpoints and the progress bar run between chunks."""
    checkpoint_every: int = 5
    """chunks between periodic checkpoints (a final one is always written)."""

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.rollout_len

    @property
    def num_updates(self) -> int:
        return max(1, self.total_steps // self.steps_per_update)

    @property
    def num_chunks(self) -> int:
        return -(-self.num_updates // self.updates_per_chunk)

    @property
    def batch_size(self) -> int:
        """agent samples per update (4 UAVs per env step)."""
        return self.steps_per_update * UAVS_PER_GROUP

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    def validate(self) -> "TrainConfig":
        def need(ok, name, allowed):
            if not ok:
                raise ConfigError(f"{name} = {getattr(self, name)!r} is out of range; allowed: {allowed}")

        need(self.preset in PRESETS, "preset", " or ".join(PRESETS))
        need(self.action_space in ("bio", "original"), "action_space", "'bio' or 'original'")
        need(self.enemy_accel > 0, "enemy_accel", "> 0")
        for name in ("num_seeds", "total_steps", "num_envs", "rollout_len", "num_epochs", "num_minibatches",
                     "hidden", "layers", "updates_per_chunk", "checkpoint_every"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, "an integer >= 1")
        need(self.seed >= 0, "seed", ">= 0")
        need(self.lr > 0, "lr", "> 0")
        need(0 < self.gamma <= 1, "gamma", "> 0 and <= 1")
        need(0 <= self.gae_lambda <= 1, "gae_lambda", ">= 0 and <= 1")
        need(self.clip_eps > 0, "clip_eps", "> 0")
        need(self.ent_coef >= 0, "ent_coef", ">= 0")
        need(self.vf_coef >= 0, "vf_coef", ">= 0")
        need(self.max_grad_norm > 0, "max_grad_norm", "> 0")
        need(self.reward_scale > 0, "reward_scale", "> 0")
        need(self.batch_size % self.num_minibatches == 0, "num_minibatches",
             f"a divisor of num_envs * rollout_len * 4 = {self.batch_size}")
        return self


PRESETS: dict[str, dict[str, Any]] = {
    "fast": {},
    # Table 2 read in Unity ML-Agents' terms: buffer 10240 agent samples = 40 envs x 64 steps x 4 UAVs,
    # minibatch 1024 -> 10 minibatches; ML-Agents' PPO defaults for the rest.
    "paper": dict(
        num_envs=40, rollout_len=64, num_epochs=3, num_minibatches=10, lr=5e-5, anneal_lr=True, gamma=0.99,
        gae_lambda=0.95, clip_eps=0.2, ent_coef=5e-3, hidden=512, layers=2, reward_scale=1.0,
    ),
}


def make_config(preset: str = "fast", **overrides: Any) -> TrainConfig:
    if preset not in PRESETS:
        raise ConfigError(f"preset = {preset!r} is not known; allowed: {', '.join(PRESETS)}")
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(overrides) - known
    if unknown:
        raise ConfigError(f"training parameter {sorted(unknown)[0]!r} is not known; allowed: {', '.join(sorted(known))}")
    return TrainConfig(preset=preset, **{**PRESETS[preset], **overrides}).validate()


def coerce(name: str, text: str) -> Any:
    """Parse a ``--param NAME=VALUE`` string into the field's type."""
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    if name not in fields:
        raise ConfigError(f"training parameter {name!r} is not known; allowed: {', '.join(sorted(fields))}")
    field = fields[name]
    kind = type(field.default)
    try:
        if kind is bool:
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if kind is int:
            return int(float(text)) if float(text).is_integer() else int(text)
        return kind(text)
    except ValueError:
        raise ConfigError(f"{name} = {text!r} is not a valid {kind.__name__}") from None


def help_text() -> str:
    docs = field_docs(TrainConfig)
    return "\n".join(f"  {f.name} (default {f.default!r}): {docs.get(f.name, '')}" for f in dataclasses.fields(TrainConfig))
