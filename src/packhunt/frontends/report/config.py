"""The report's configuration: :class:`ReportConfig` (what ``packhunt reproduce`` evaluates), the run folders it reads,
the modes it plays, and the labels of its rows."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from packhunt.app.paper import PAPER_ACCELS
from packhunt.fields import FieldError, check_all, field
from packhunt.params import ConfigError, EnvParams, value_text, world_value
from packhunt.train import checkpoint
from packhunt.train.config import from_dict


@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """What ``packhunt reproduce`` evaluates; the defaults are the report's."""

    out: str = "results"
    """folder of REPORT.md and its images."""
    episodes: int = field(1000, int, ge=1, allowed="an integer >= 1")
    """fresh episodes per cell of Tables 3-5 and the ablations."""
    seed: int = field(0, int, ge=0)
    """PRNG seed of the evaluation episodes (the same episodes for every policy)."""
    bio: str = "checkpoints/bio"
    """run folder of the flagship bio-inspired policy (stacked observations, trained on the group and the swarm's
    attack-group states with the enemy's a_max spread); its seed index 0 is the one every table shows."""
    original: str = "checkpoints/original"
    """run folder of the flagship's recipe in the original action space."""
    bio_eq40: str = "checkpoints/bio-eq40"
    """run folder of the paper-faithful bio-inspired policy: eq. (40) alone, trained on the group at a_max 0.45."""
    original_eq40: str = "checkpoints/original-eq40"
    """run folder of the same in the original action space."""
    bio_scratch: str = "checkpoints/bio-scratch"
    """run folder of the bio-inspired policy learned from scratch (no teacher, a curriculum on the enemy):
    Table 3's "ours" and Figure 17 (its episodes.csv)."""
    original_scratch: str = "checkpoints/original-scratch"
    """run folder of the same recipe in the original action space."""
    bio_stack_045: str = "checkpoints/bio-stack-045"
    """run folder of the stacked policy trained on the group at a_max 0.45 alone: does seeing motion alone carry
    over to faster enemies?"""
    enemy_max_accels: tuple = field(PAPER_ACCELS, float, many=True, gt=0)
    """enemy a_max of Tables 4 and 5 [m/s^2]."""
    beyond_teacher_enemy_max_accels: tuple = field((0.75, 0.8, 0.9), float, many=True, gt=0)
    """enemy a_max at which the flagship run's stages (the end of DAgger, the end of PPO) face its teacher [m/s^2]."""
    off_table_enemy_max_accels: tuple = field((0.95, 1.0), float, many=True, gt=0)
    """enemy a_max past the paper's tables at which the flagship plays the swarm of 12 [m/s^2]."""
    scale_groups: tuple = field((2, 3, 4, 5, 6, 7, 8), int, many=True, ge=2)
    """swarm sizes of the scale study, in groups of 4."""
    scale_enemy_max_accels: tuple = field((0.6, 0.75, 0.9), float, many=True, gt=0)
    """enemy a_max of the scale study and of the backup ablation [m/s^2]."""
    scale_episodes: int = field(100, int, ge=1, allowed="an integer >= 1")
    """episodes per cell of the scale study."""
    demo_seeds: int = field(40, int, ge=1, allowed="an integer >= 1")
    """seeds searched for the swarm demo's handover episode."""
    gif_frames: int = field(120, int, ge=1, allowed="an integer >= 1")
    """frames of each animated GIF at most."""
    baselines: tuple = ("formation", "formation-tuned", "heuristic")
    """scripted policies evaluated beside ours (bio-inspired space)."""
    ablations: str = "docs/ablations"
    """folder of the training ablations' results (``make ablation-reward``, ``make ablation-grouping``): they
    need training runs of their own, so the report shows their committed tables rather than rerunning them."""
    runs: tuple = ()
    """your checkpoints (files, or run folders: their best.ckpt), each a row of Tables 3-5 beside the paper's and the
    shipped ones, on the same episodes and in the paper's world (``packhunt reproduce --checkpoint PATH``)."""
    run_seed_index: int | None = None
    """the seed index of each of ``runs`` to show (None: every seed)."""
    preview: bool = False
    """a preview (``packhunt reproduce --quick``): its header says so, and Tables 4 and 5 show every cell's interval."""
    tables_only: bool = False
    """Tables 3-5 and Figures 17-19 only: no demonstrations, stages, off-table cells, scale study or backup ablation."""

    def validate(self) -> "ReportConfig":
        """``self``, checked before anything runs: every ranged field, the run folders, and your runs and their seed
        index; :class:`ConfigError` naming what is wrong."""
        try:
            check_all(self)  # every ranged field against its fields.Rule
        except FieldError as err:
            raise ConfigError(str(err)) from None
        for name in RUN_FOLDERS:
            if not Path(getattr(self, name)).exists():
                raise ConfigError(f"{name} = {getattr(self, name)!r}: no such run folder or checkpoint")
        if self.run_seed_index is not None and not self.runs:
            raise ConfigError("run_seed_index picks a seed of your runs; give runs too")
        for path in self.runs:
            _, _, config = run_header(path)
            if self.run_seed_index is not None and not 0 <= self.run_seed_index < config.run.num_seeds:
                raise ConfigError(f"--seed-index {self.run_seed_index} is out of range for {path}; allowed: 0 to "
                                  f"{config.run.num_seeds - 1}")
        return self


# The run folders of ReportConfig (each must exist) and the labels of the report's rows.
RUN_FOLDERS = ("bio", "original", "bio_eq40", "original_eq40", "bio_stack_045", "bio_scratch", "original_scratch")
SCRATCH = "from scratch (no teacher)"
OURS = "ours: from scratch"
YOURS = "your run"
FLAGSHIP = "flagship (stacked, group + swarm states, a_max spread)"
TEACHER_LABELS = {"formation": "scripted formation (the teacher)",
                  "formation-tuned": "scripted formation-tuned (its gains for fast enemies)"}

# The modes every learned policy plays in Tables 3-5: sampled, the mode compared with the paper (ML-Agents samples at
# inference unless DeterministicInference is set; decision T23), and greedy beside it.
COMPARED_MODE = "sampled"
"""the mode in which a learned policy's cells are compared with the paper's."""
REPORT_MODES = (COMPARED_MODE, "greedy")
"""the modes every learned policy plays in the report, the compared one first (the order of its cells and columns)."""
UNCOMPARED_MODES = tuple(mode for mode in REPORT_MODES if mode != COMPARED_MODE)
"""the modes shown beside the compared one, not compared with the paper."""

REPORT_WORLD = "paper"
"""the world every policy plays in here, whatever world it was trained in (:data:`packhunt.train.play.WORLDS`)."""

HARDER_TABLE3 = (0.55, 0.65, 0.75)  # where Table 3's spaces are compared when both are at >= 99% at 0.45


def run_header(path) -> tuple[Path, dict, object]:
    """``(checkpoint file, header, TrainConfig)`` of one of your runs (a file, or a run folder: its best.ckpt);
    :class:`ConfigError` naming it if it is missing or unreadable."""
    if not Path(path).exists():
        raise ConfigError(f"checkpoint {path}: no such file or folder")
    source = checkpoint.resolve(path)
    meta, _ = checkpoint.read_header(source)
    return source, meta, from_dict(meta["config"])


def other_world(overrides: dict) -> dict:
    """The fields of a run's EnvParams overrides whose value is not the paper's (Table 1, :class:`EnvParams`'
    defaults): {} for a run trained in the paper's world. A sensing field's per-episode range stays ``(low, high)``
    (:func:`packhunt.params.world_value`), never the paper's world."""
    paper = EnvParams()
    values = {name: world_value(name, value) for name, value in sorted(overrides.items())}
    return {name: value for name, value in values.items() if isinstance(value, tuple) or not hasattr(paper, name)
            or not np.isclose(value, float(getattr(paper, name)))}


def world_text(world: dict) -> str:
    """``attack_range=8, weight_encircle=5``; a range as ``--param`` writes it, ``sensing_delay=0:0.6``."""
    return ", ".join(f"{name}={value_text(value)}" for name, value in world.items())


def ours_label(space: str, index: int) -> str:
    """Ours in Tables 4 and 5: a seed of the run from scratch in ``space``."""
    return f"{OURS}, {'bio-inspired' if space == 'bio' else 'original'} space, seed index {index}"


def mode_label(label: str, mode: str) -> str:
    """A learned policy's column in Tables 4 and 5 for one mode: 'LABEL [sampled]' or 'LABEL [greedy]'."""
    return f"{label} [{mode}]"


def compared(curves: dict) -> dict:
    """The policies compared with the paper: each learned one's cells in :data:`COMPARED_MODE`, and the scripted
    ones."""
    return {label: cells for label, cells in curves.items()
            if not label.endswith(tuple(f"[{mode}]" for mode in UNCOMPARED_MODES))}
