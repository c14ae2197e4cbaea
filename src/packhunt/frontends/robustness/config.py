"""What ``packhunt robustness`` evaluates (:class:`RobustnessConfig`): the policies, the scenarios and a_max, and
the rows of sensing settings, one factor at a time and the combined setting (decision R13)."""

from __future__ import annotations

import dataclasses

from packhunt.fields import check_all, field
from packhunt.param_fields import COMBINED  # noqa: F401 (the combined setting, re-exported)

COMPARED_MODE = "sampled"
"""a learned policy's mode here: the report's compared mode (decision T23)."""

FACTORS = {
    "delay": dict(title="Sensing delay", axis="delay [s]", key="sensing_delay",
                  rows=[{"sensing_delay": v} for v in (0.0, 0.2, 0.6, 1.0)]),
    "noise": dict(title="Position and velocity noise", axis="position noise σ [m] (velocity noise σ/10 [m/s])",
                  key="position_noise",
                  rows=[{"position_noise": p, "velocity_noise": v} for p, v in ((0.0, 0.0), (1.0, 0.1), (2.0, 0.2),
                                                                                 (5.0, 0.5))]),
    "loss": dict(title="Message loss", axis="message loss [probability per step and mate]", key="message_loss",
                 rows=[{"message_loss": v} for v in (0.0, 0.1, 0.3, 0.5)]),
}
"""one factor at a time: its rows (the first the paper's world), the key its figure's x axis reads."""


def all_rows() -> list[dict]:
    """Every distinct row, in order: the paper's world ({}: all four 0), each factor's others, the combined one."""
    out = [{}]
    for factor in FACTORS.values():
        out += [row for row in factor["rows"] if any(row.values())]
    return out + [dict(COMBINED)]


@dataclasses.dataclass(frozen=True)
class RobustnessConfig:
    """What ``packhunt robustness`` evaluates; the defaults are the report's."""

    out: str = "results"
    """folder of ROBUSTNESS.md, robustness.json and the figures."""
    episodes: int = field(1000, int, ge=1, allowed="an integer >= 1")
    """fresh episodes per cell."""
    seed: int = field(0, int, ge=0)
    """PRNG seed of the episodes (the same episodes for every policy and row)."""
    preview: bool = False
    """a preview (``--quick``): its header says so."""
    flagship: str = "checkpoints/bio"
    """run folder of the flagship (the report's)."""
    bio_scratch: str = "checkpoints/bio-scratch"
    """run folder of the bio-inspired policy from scratch (its seed 0)."""
    original_scratch: str = "checkpoints/original-scratch"
    """run folder of the original space's policy from scratch (its seed 0)."""
    bio_robust: str = "checkpoints/bio-robust"
    """run folder of the bio-inspired robust policies (``--preset robust``, every seed; left out if absent)."""
    original_robust: str = "checkpoints/original-robust"
    """run folder of the original space's robust policies (every seed; left out if absent)."""
    scripted: tuple = ("formation",)
    """the scripted policies."""
    enemy_max_accels: tuple = field((0.45, 0.75), float, many=True, gt=0)
    """enemy a_max [m/s^2]."""
    swarm_groups: int = field(3, int, ge=2)
    """groups of the swarm (3: the swarm of 12)."""

    def validate(self) -> "RobustnessConfig":
        check_all(self)
        return self

    def learned(self) -> dict[str, str]:
        """``{label: run folder}`` of the learned policies played at every row, each at its seed 0."""
        return {"flagship (bio)": self.flagship, seed_label("bio", "scratch", 0): self.bio_scratch,
                seed_label("original", "scratch", 0): self.original_scratch}

    def runs(self, recipe: str) -> dict[str, str]:
        """``{space: run folder}`` of ``recipe``: 'scratch' or 'robust'."""
        return {"bio": getattr(self, f"bio_{recipe}"), "original": getattr(self, f"original_{recipe}")}


RECIPE_NAMES = {"scratch": "from scratch", "robust": "robust"}


def seed_label(space: str, recipe: str, seed_index: int) -> str:
    """A learned run's seed as the robustness report labels it: ``bio from scratch, seed 0``, ``bio robust, seed 1``."""
    return f"{space} {RECIPE_NAMES[recipe]}, seed {seed_index}"
