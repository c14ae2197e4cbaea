"""The reproduction report on a tiny grid: every stage runs, every image it names exists and is not blank."""

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from packhunt.app import trained
from packhunt.core.env import make
from packhunt.params import ConfigError, EnvParams
from packhunt.frontends.report import (PAPER_TABLE4, PAPER_TABLE5, ReportConfig, build_report, mode_label, scale_t_max,
                             user_runs)
from packhunt.train import checkpoint
from packhunt.train.config import make_config
from packhunt.train.runner import train

ROOT = Path(__file__).resolve().parents[1]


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


# -- your runs beside the paper (packhunt reproduce --checkpoint PATH) -------------------------------------------
def _reproduce(monkeypatch, capsys, *argv):
    """``packhunt reproduce ARGV`` with build_report replaced: ``(exit code, stderr, {cfg, command} it was given)``."""
    import packhunt.frontends.cli as cli

    given = {}
    monkeypatch.setattr(cli, "build_report", lambda cfg, echo, command: given.update(cfg=cfg, command=command))
    rc = cli.main(["reproduce", *argv])
    return rc, capsys.readouterr().err, given


def test_reproduce_passes_your_runs_and_keeps_its_defaults(monkeypatch, capsys):
    rc, _, given = _reproduce(monkeypatch, capsys)
    assert rc == 0 and given["cfg"] == ReportConfig()  # make reproduce: the report's defaults, no run of yours
    rc, _, given = _reproduce(monkeypatch, capsys, "--checkpoint", "checkpoints/bio-eq40", "--checkpoint",
                              "checkpoints/bio-scratch/best.ckpt", "--seed-index", "2", "--tables-only")
    cfg = given["cfg"]
    assert rc == 0 and cfg.runs == ("checkpoints/bio-eq40", "checkpoints/bio-scratch/best.ckpt")
    assert cfg.run_seed_index == 2 and cfg.tables_only and cfg.episodes == 1000
    assert given["command"].endswith("--checkpoint checkpoints/bio-eq40 --checkpoint checkpoints/bio-scratch/best.ckpt "
                                     "--seed-index 2 --tables-only")


@pytest.mark.parametrize("argv, needle", [
    (["--seed-index", "0"], "--seed-index picks a seed of each --checkpoint"),
    (["--checkpoint", "no/such/run"], "checkpoint no/such/run: no such file or folder"),
    (["--checkpoint", "checkpoints/bio", "--seed-index", "1"], "--seed-index 1 is out of range for checkpoints/bio; "
                                                               "allowed: 0 to 0"),
    (["--checkpoint", "README.md"], "not a packhunt checkpoint"),
], ids=["seed-index-alone", "missing", "seed-index-high", "foreign-file"])
def test_reproduce_refuses_bad_runs_before_anything_runs(monkeypatch, capsys, argv, needle):
    rc, err, given = _reproduce(monkeypatch, capsys, *argv)
    assert rc == 2 and needle in err and given == {}


def _with_world(source, out, world: dict):
    """A copy of checkpoint ``source`` whose header says it trained in ``world`` (EnvParams overrides)."""
    meta, payload = checkpoint.read_header(source)
    meta["config"]["env"] = world
    head = json.dumps(meta, sort_keys=True).encode()
    out.write_bytes(checkpoint.MAGIC + struct.pack(">Q", len(head)) + head + payload)
    return out


def test_your_runs_are_labelled_with_their_world(tmp_path):
    # attack_range differs from the paper's; weight_dis is set to the paper's own value, so it is no difference
    other = _with_world(ROOT / "checkpoints" / "bio-eq40" / "best.ckpt", tmp_path / "other.ckpt",
                        {"attack_range": 8.0, "weight_dis": float(EnvParams().weight_dis)})
    runs = user_runs(ReportConfig(runs=(str(other), "checkpoints/bio-eq40"), run_seed_index=1))
    assert [r["world"] for r in runs] == [{"attack_range": 8.0}, {}]
    assert [r["compared"] for r in runs] == [False, True] and [r["seed_indices"] for r in runs] == [[1], [1]]
    assert runs[0]["labels"] == {1: f"your run {other} (bio space), seed index 1, trained in another world "
                                    "(attack_range=8)"}
    assert runs[1]["labels"] == {1: "your run checkpoints/bio-eq40 (bio space), seed index 1"}
    assert [r["seed_indices"] for r in user_runs(ReportConfig(runs=("checkpoints/bio-eq40",)))] == [[0, 1, 2]]


def _cells(cells):
    return [(c["enemy_max_accel"], c["outcomes"]) for c in cells]


@pytest.mark.slow
def test_your_runs_beside_the_paper(tmp_path):
    """A tiny run of two seeds trained with attack_range 8, and a shipped run given as yours, in Tables 3-5 (the
    tables only): every seed in both modes, the paper's world, the same episodes, margins for the paper's world only."""
    from test_train import TINY

    mine = tmp_path / "mine"
    train(make_config("fast", **dict(TINY, num_seeds=2, env={"attack_range": 8.0})), mine, progress=False)
    cfg = ReportConfig(out=str(tmp_path / "r"), episodes=6, enemy_max_accels=(0.45, 0.75, 0.9), baselines=("heuristic",),
                       runs=(str(mine), "checkpoints/bio-eq40"), tables_only=True)
    build_report(cfg, echo=lambda m: None, command="test")
    data = json.loads((tmp_path / "r" / "report.json").read_text())
    other, shipped = data["runs"]
    assert (other["world"], other["compared"], other["margin_points"]) == ({"attack_range": 8.0}, False, None)
    assert other["seed_indices"] == [0, 1] and other["checkpoint"] == str(mine / "best.ckpt")
    assert (shipped["world"], shipped["compared"], shipped["seed_indices"]) == ({}, True, [0, 1, 2])
    assert "demos" not in data and "scale" not in data and "backups" not in data  # the tables only
    # Table 3: each in its action space's rows, every seed; the shipped run given as yours plays the shipped row's
    # episodes, so its cells are that row's; the run from another world has no paper to be compared with
    rows = {r["folder"]: r for r in data["table3"] if r["recipe"] == "your run"}
    assert rows[str(mine)]["space"] == "bio" and rows[str(mine)]["paper"] is None and rows[str(mine)]["seeds"] == 2
    assert rows[str(mine)]["world"] == {"attack_range": 8.0} and rows[str(mine)]["logged"]  # its metrics.csv
    ours = next(r for r in data["table3"] if r["folder"] == cfg.bio_eq40 and r["recipe"] != "your run")
    for key in ("fresh", "sampled"):
        assert _cells(rows["checkpoints/bio-eq40"][key]) == _cells(ours[key])
    assert shipped["margin_points"]["table3"]["sampled"] == pytest.approx(
        [100 * (c["success_rate"] - 0.97) for c in ours["sampled"]])
    # Tables 4 and 5: every seed in both modes; margins (sampled) for the paper's world only
    for table, paper in (("table4", PAPER_TABLE4), ("table5", PAPER_TABLE5)):
        for run in (other, shipped):
            for i, label in run["labels"].items():
                assert {mode_label(label, m) for m in ("sampled", "greedy")} <= set(data[table])
        for i, label in shipped["labels"].items():
            want = [100 * (c["success_rate"] - paper[round(c["enemy_max_accel"], 4)]) for c in data[table][mode_label(label, "sampled")]]
            assert shipped["margin_points"][table][i] == pytest.approx(want)
    # the run from another world plays in the paper's world (attack_range 10), on the report's episodes
    env, params = make("group", action_space="bio")
    want = trained.load(mine, 1).grid(env, params, "greedy", cfg.seed, cfg.episodes, cfg.enemy_max_accels)
    assert _cells(data["table4"][mode_label(other["labels"]["1"], "greedy")]) == _cells(want)
