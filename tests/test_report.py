"""The reproduction report on a tiny grid: every stage runs, every image it names exists and is not blank."""

import re

import numpy as np
import pytest
from PIL import Image

from packhunt.params import ConfigError
from packhunt.report import PAPER_TABLE4, PAPER_TABLE5, ReportConfig, build_report, scale_t_max


def test_paper_tables_are_the_papers():
    # Tables 4 and 5 of the paper, a_max 0.45 ... 0.9: the first, 0.75 and last rows.
    assert (PAPER_TABLE4[0.45], PAPER_TABLE4[0.75], PAPER_TABLE4[0.9]) == (0.97, 0.50, 0.02)
    assert (PAPER_TABLE5[0.45], PAPER_TABLE5[0.75], PAPER_TABLE5[0.9]) == (1.00, 0.91, 0.53)


def test_scale_t_max_grows_past_three_groups():
    # 500 s up to the 175 m field of 3 groups, then in proportion: 6 groups (350 m) -> 1000 s.
    assert scale_t_max(2) == 500.0 and scale_t_max(3) == 500.0 and scale_t_max(6) == 1000.0 and scale_t_max(12) == 2000.0


def test_report_config_rejects_bad_values(tmp_path):
    with pytest.raises(ConfigError, match="episodes"):
        ReportConfig(episodes=0).validate()
    with pytest.raises(ConfigError, match="bio_stack_045"):
        ReportConfig(bio_stack_045=str(tmp_path / "missing")).validate()
    with pytest.raises(ConfigError, match="off_table_enemy_max_accels"):
        ReportConfig(off_table_enemy_max_accels=()).validate()
    with pytest.raises(ConfigError, match="scale_groups"):
        ReportConfig(scale_groups=(1, 3)).validate()


@pytest.mark.slow
def test_report_on_a_tiny_grid(tmp_path):
    # The training ablations' committed tables go in as they are; one is missing here, so the report says how to
    # make it.
    ablations = tmp_path / "ablations"
    ablations.mkdir()
    (ablations / "reward.md").write_text("| reward | seed |\n|---|---|\n| sparse | 7 |\n")
    (ablations / "reward.json").write_text('{"command": "benchmarks/reward_ablation.py --seeds 1"}')
    cfg = ReportConfig(out=str(tmp_path / "r"), episodes=6, enemy_max_accels=(0.45, 0.75, 0.9), scale_groups=(2,),
                       beyond_teacher_enemy_max_accels=(0.8,), off_table_enemy_max_accels=(1.0,),
                       scale_enemy_max_accels=(0.75,), scale_episodes=3, demo_seeds=1, gif_frames=6, baselines=("heuristic",), ablations=str(ablations))
    lines = []
    path = build_report(cfg, echo=lines.append, command="test")
    text = path.read_text()
    for section in ("Table 3", "with teacher", "Table 4", "Table 5", "Beyond the teacher", "Off the paper's table",
                    "Figure 17", "Figures 20-23", "Scale", "Stage times"):
        assert section in text
    # every learned row of Tables 4 and 5 in both modes (ours: every seed), the paper's row, the targets and margins
    for label in ("| **paper** |", "ours: from scratch, bio-inspired space, seed index 0 [sampled]",
                  "ours: from scratch, original space, seed index 2 [greedy]", "ours: from scratch, original space, seed index 0, sampled",
                  "flagship (stacked, group + swarm states, a_max spread) [sampled]", "worst margin",
                  "at or above the flagship in every cell", "≥ 99% at every a_max from 0.45 to 0.75", "≥ 95% at 0.9",
                  "≥ 90% at every a_max from 0.45 to 0.9", "compared with the paper on sampled actions",
                  # Table 3's "ours" from scratch, its targets in both modes, and Figure 17 from the runs' episodes
                  "from scratch (no teacher) (`checkpoints/bio-scratch`)", "Targets from scratch (issue 22)",
                  "original, sampled: ≥ 89% in every seed", "on the seed means at 0.45",
                  "ours: fresh sampled at a_max 0.45", "training curves, from scratch", "bio-inspired slower early"):
        assert label in text, label
    assert any("Table 5" in line and " s" in line for line in lines)  # each stage prints its time
    assert "| sparse | 7 |" in text and "`benchmarks/reward_ablation.py --seeds 1`" in text
    assert "no results in" in text and "make ablation-grouping" in text
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) == 10
    for name in images:
        img = Image.open(tmp_path / "r" / name)
        img.verify()
        frame = np.asarray(Image.open(tmp_path / "r" / name).convert("L"), dtype=float)
        assert frame.std() > 5, f"{name} looks blank"
        if name.endswith(".gif"):
            assert Image.open(tmp_path / "r" / name).n_frames > 1
    assert (tmp_path / "r" / "report.json").exists()
