"""The reproduction report on a tiny grid: every stage runs; report.json holds every cell under the keys that join it
and the targets that follow from the cells; Tables 4 and 5 are short tables with a legend; every image it names exists
and is not blank. And benchmarks/report_invariant.py, which compares two report.json files cell by cell."""

import importlib.util
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from env_helpers import with_world

from packhunt.app import targets, trained
from packhunt.core.factory import make
from packhunt.params import ConfigError, EnvParams
from packhunt.frontends.report import (PAPER_TABLE4, PAPER_TABLE5, ReportConfig, build_report, mode_label, scale_t_max,
                                      user_runs, verdict)
from packhunt.frontends.report.config import other_world, world_text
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


def _invariant():
    """benchmarks/report_invariant.py as a module."""
    spec = importlib.util.spec_from_file_location("report_invariant", ROOT / "benchmarks" / "report_invariant.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _short_tables(text: str, title: str) -> tuple[list[list[str]], list[str]]:
    """The short tables of a section of REPORT.md (each: its header's keys, then a row per a_max) and its legend's
    keys."""
    section = text[text.index(f"## {title}"):].split("\n## ")[0]
    tables, legend = [], re.findall(r"^- `([^`]+)`: ", section.split("<details>")[0], re.M)
    for line in section.split("<details>")[0].splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == "a_max (ratio)":
            tables.append([cells[2:]])
        elif tables and re.fullmatch(r"\d\.\d\d \(\d\.\d\d\)", cells[0]):
            tables[-1].append(cells)
    return tables, legend


def _seeds(cfg) -> dict:
    """The seeds of each run from scratch: {folder: count}."""
    return {folder: trained.load(folder).config.run.num_seeds for folder in (cfg.bio_scratch, cfg.original_scratch)}


def _check_tables_4_and_5(cfg, data, text):
    """Every policy of Tables 4 and 5 has a cell per a_max in report.json's cells, with its interval and its margin
    to the paper; REPORT.md shows them as short tables, a legend key for each column, and ours over its seeds."""
    seeds = _seeds(cfg)
    learned = {(folder, mode, i) for folder, n in seeds.items() for i in range(n)
               for mode in ("sampled", "greedy")} | {(cfg.bio, mode, 0) for mode in ("sampled", "greedy")}
    keys = [f"bio{i}" for i in range(seeds[cfg.bio_scratch])] + [f"orig{i}" for i in range(seeds[cfg.original_scratch])]
    for table, paper, title in (("table4", PAPER_TABLE4, "Table 4"), ("table5", PAPER_TABLE5, "Table 5")):
        cells = [c for c in data["cells"] if c["table"] == table]
        by = {}
        for c in cells:
            by.setdefault((c["policy"], c["mode"], c["seed_index"]), []).append(c["enemy_max_accel"])
            assert c["ci95"][0] <= c["success_rate"] <= c["ci95"][1] and c["episodes"] == cfg.episodes
            assert c["paper"] == paper[c["enemy_max_accel"]]
            assert c["margin_points"] == pytest.approx(100 * (c["success_rate"] - c["paper"]))
        assert set(by) == learned | {("heuristic", None, None)}
        assert all(accels == list(cfg.enemy_max_accels) for accels in by.values())
        (sampled, greedy, over_sampled, over_greedy), legend = _short_tables(text, title)
        assert sampled[0] == keys + ["flag", "heur"]
        assert greedy[0] == keys + ["flag"] and legend == sampled[0]
        for table_rows in (sampled, greedy, over_sampled, over_greedy):
            assert len(table_rows) == len(cfg.enemy_max_accels) + 1
        rate = {c["enemy_max_accel"]: c["success_rate"] for c in cells if c["policy"] == cfg.bio_scratch
                and c["mode"] == "sampled" and c["seed_index"] == 2}
        assert [row[4] for row in sampled[1:]] == [f"{100 * rate[a]:.1f}%" for a in cfg.enemy_max_accels]
        # ours over its seeds: the IQM of the seeds' cells (rliable's: the mean of the middle half), the worst seed
        for space, folder in (("bio", cfg.bio_scratch), ("original", cfg.original_scratch)):
            for mode in ("sampled", "greedy"):
                rows = data["seeds"][table][space][mode]
                for row, a in zip(rows, cfg.enemy_max_accels):
                    values = sorted(c["success_rate"] for c in cells if c["policy"] == folder and c["mode"] == mode
                                    and c["enemy_max_accel"] == a)
                    cut = len(values) // 4
                    assert row["iqm"] == pytest.approx(np.mean(values[cut:len(values) - cut]))
                    assert row["worst"] == values[0] and row["ci95"][0] <= row["iqm"] <= row["ci95"][1]


def _meets(cell, paper):
    """The report's rule: the upper end of the Wilson interval at or above the paper's value (100% as 99%)."""
    return cell["ci95"][1] >= min(paper, 0.99)


def _check_targets(cfg, data):
    """The targets in report.json follow from the cells: Table 3's bar for the runs from scratch (every seed meets
    the paper), each compared row of Tables 4 and 5 against the paper's, and ours over its seeds."""
    cells, seeds = data["cells"], _seeds(cfg)
    for space, folder, paper in (("bio", cfg.bio_scratch, 0.97), ("original", cfg.original_scratch, 0.89)):
        for mode in ("sampled", "greedy"):
            mine = [c for c in cells if c["table"] == "table3" and c["policy"] == folder and c["mode"] == mode]
            assert len(mine) == seeds[folder] and {c["paper"] for c in mine} == {paper}
            (t,) = [t for t in data["targets"] if t["kind"] == "table3" and t["policy"] == folder and t["mode"] == mode]
            assert t["met"] == all(_meets(c, paper) for c in mine)
            assert t["margin_points"] == pytest.approx(min(100 * (c["ci95"][1] - paper) for c in mine))
    rows = [t for t in data["targets"] if t["kind"] == "paper"]
    compared = [(f, "sampled", i) for f, n in seeds.items() for i in range(n)]
    assert sorted((t["table"], t["policy"], t["mode"], t["seed_index"]) for t in rows) == sorted(
        (table, *who) for table in ("table4", "table5") for who in compared + [(cfg.bio, "sampled", 0),
                                                                               ("heuristic", None, None)])
    for t in rows:
        row = [c for c in cells if c["table"] == t["table"] and (c["policy"], c["mode"], c["seed_index"])
               == (t["policy"], t["mode"], t["seed_index"])]
        assert t["met"] == all(_meets(c, c["paper"]) for c in row)
        assert t["margin_points"] == pytest.approx(min(100 * (c["ci95"][1] - min(c["paper"], 0.99)) for c in row))
        assert t["missed_at"] == [c["enemy_max_accel"] for c in row if not _meets(c, c["paper"])]
    for t in (t for t in data["targets"] if t["kind"] == "iqm" and t["table"] != "table3"):
        iqm = {r["enemy_max_accel"]: r["iqm"] for r in data["seeds"][t["table"]][
            "bio" if t["policy"] == cfg.bio_scratch else "original"][t["mode"]]}
        paper = PAPER_TABLE4 if t["table"] == "table4" else PAPER_TABLE5
        assert t["met"] == all(v >= min(paper[a], 0.99) for a, v in iqm.items())
    flagship = [t for t in data["targets"] if t["kind"] == "flagship" and t["table"] == "table4"]
    assert {(t["policy"], t["mode"]) for t in flagship} == {
        (f, m) for f in (cfg.bio_scratch, cfg.original_scratch) for m in ("sampled", "greedy")}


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
    data = json.loads((tmp_path / "r" / "report.json").read_text())
    assert {"table3", "table4", "table5", "figure17", "beyond_teacher", "off_table", "demos", "scale", "backups"} <= set(data)
    assert any("Table 5" in line and " s" in line for line in lines)  # each stage prints its time
    _check_tables_4_and_5(cfg, data, text)
    _check_targets(cfg, data)
    # every table's cells are in the flat list, and they are the cells an older report.json (no flat list) gives
    tables = {c["table"] for c in data["cells"]}
    assert {"table3", "off_table", "beyond_teacher/group", "beyond_teacher/swarm", "scale"} <= tables
    assert {t for t in tables if t.startswith("backups/")} == {f"backups/{label}" for label in data["backups"]}
    older = {k: v for k, v in data.items() if k not in ("cells", "targets")}
    assert _invariant().compare(older, data) == (len(data["cells"]), [], [])
    assert not re.search(r"issue \d", text, re.I)  # no issue numbers in the report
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


def _tiny_report(ci95=(0.9, 0.99), label="ours: from scratch, bio-inspired space, seed index 0 [sampled]") -> dict:
    """A report.json of one Table 4 cell, as a report without the flat list of cells writes it."""
    cell = dict(success_rate=0.95, ci95=list(ci95), groups=1, enemy_max_accel=0.45, episodes=100)
    config = dict(bio="checkpoints/bio", bio_scratch="checkpoints/bio-scratch", original_scratch="o")
    return dict(config=config, times={"Table 4": 1.0}, table3=[], table4={label: [cell]}, table5={})


def test_the_invariant_compares_every_cell(tmp_path, capsys):
    inv = _invariant()
    old, new = tmp_path / "old.json", tmp_path / "new.json"
    old.write_text(json.dumps(_tiny_report()))
    # the same cell in the flat list of a newer report, its timings changed: no difference
    flat = dict(_tiny_report(), times={"Table 4": 9.0}, cells=[dict(
        table="table4", policy="checkpoints/bio-scratch", mode="sampled", seed_index=0, groups=1, enemy_max_accel=0.45,
        success_rate=0.95, ci95=[0.9, 0.99])])
    new.write_text(json.dumps(flat))
    assert inv.main([str(old), str(new)]) == 0
    assert "compared 1 cells" in capsys.readouterr().out
    new.write_text(json.dumps(_tiny_report(ci95=(0.9, 0.98))))
    assert inv.main([str(old), str(new)]) == 1
    assert "table4 | checkpoints/bio-scratch | sampled | seed index 0 | groups 1 | a_max 0.45: ci95 [0.9, 0.99] -> " \
           "[0.9, 0.98]" in capsys.readouterr().out
    new.write_text(json.dumps(_tiny_report(label="ours: from scratch, bio-inspired space, seed index 0 [greedy]")))
    assert inv.main([str(old), str(new)]) == 1
    out = capsys.readouterr().out
    assert "only in OLD: table4 | checkpoints/bio-scratch | sampled" in out and "only in NEW: table4 | " \
           "checkpoints/bio-scratch | greedy" in out
    # --allow-new-keys: the keys in one file only are listed apart, and only a changed value fails
    assert inv.main(["--allow-new-keys", str(old), str(new)]) == 0
    out = capsys.readouterr().out
    assert "2 key(s) in one file only" in out and "no changed value" in out and "only in NEW: table4" in out
    both = dict(_tiny_report(ci95=(0.9, 0.98)))
    both["table4"]["ours: from scratch, bio-inspired space, seed index 1 [sampled]"] = both["table4"][
        "ours: from scratch, bio-inspired space, seed index 0 [sampled]"]
    new.write_text(json.dumps(both))
    assert inv.main(["--allow-new-keys", str(old), str(new)]) == 1
    out = capsys.readouterr().out
    assert "1 key(s) in one file only" in out and "ci95 [0.9, 0.99] -> [0.9, 0.98]" in out and "1 changed value(s)" in out
    # a missing file, or one that is not JSON: exit 2 naming it, no traceback
    assert inv.main([str(old), str(tmp_path / "nowhere.json")]) == 2
    err = capsys.readouterr().err
    assert "cannot read a report.json" in err and "nowhere.json" in err
    new.write_text("{not json")
    assert inv.main([str(old), str(new)]) == 2


def test_report_targets_say_met_or_missed_with_the_margin():
    met = dict(met=True, margin_points=0.4, worst=0.974, worst_at="seed index 2", missed_at=[])
    assert verdict(met) == "met (worst 97.4% at seed index 2, +0.4 points)"
    assert verdict(dict(met, met=False, margin_points=-4.7, worst=0.923, worst_at="seed index 1")) == \
        "missed by 4.7 points (worst 92.3% at seed index 1)"
    assert verdict(dict(met, met=False, margin_points=-12.9, worst=None, missed_at=[0.45, 0.5])) == \
        "missed by 12.9 points (below at 0.45, 0.5)"
    assert verdict(dict(met, worst=None, margin_points=1.7)) == "met (worst margin +1.7 points)"



def _rliable_iqm(values, reps):
    """The seeds' IQM and interval as rliable 1.2 computes them (the report's code until the vectorised
    ``targets.iqm``): numpy's global generator seeded with 0, ``reps`` resamples, the percentile interval."""
    import warnings

    from rliable import library as rly
    from rliable import metrics

    saved = np.random.get_state()
    np.random.seed(0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            point, interval = rly.get_interval_estimates(
                {"row": np.asarray(values, np.float64).reshape(-1, 1)}, lambda x: np.array([metrics.aggregate_iqm(x)]),
                reps=reps, random_state=np.random.RandomState(0))
    finally:
        np.random.set_state(saved)
    return float(point["row"][0]), [float(v) for v in interval["row"][:, 0]]


@pytest.mark.parametrize("seeds", [2, 3, 5, 8])
def test_seeds_iqm_is_rliables_bit_for_bit(seeds):
    # targets.iqm draws rliable's resamples once and takes their trimmed means at once: the same IQM and interval,
    # ==, for success rates of 1000 episodes (ties included) and for any floats, and numpy's global generator kept.
    rng = np.random.default_rng(seeds)
    rows = [np.round(rng.uniform(0.3, 1.0, seeds), 3), np.full(seeds, 0.999), rng.uniform(0, 1, seeds)]
    before = np.random.get_state()[1].copy()
    for values in rows:
        got = targets.iqm(values, reps=300)
        assert (got["iqm"], got["ci95"]) == _rliable_iqm(values, 300)
        assert got["seeds"] == seeds and got["worst"] == values.min()
    assert np.array_equal(np.random.get_state()[1], before)
    assert targets.iqm([0.7]) == dict(seeds=1, worst=0.7, iqm=0.7, ci95=None)

# -- your runs beside the paper (packhunt reproduce --checkpoint PATH) -------------------------------------------
def _reproduce(monkeypatch, capsys, *argv):
    """``packhunt reproduce ARGV`` with build_report and build_robustness replaced: ``(exit code, stderr, {cfg,
    command, robustness} they were given)``, ``robustness`` the RobustnessConfig where the robustness report ran."""
    import packhunt.frontends.cli as cli
    import packhunt.frontends.report as report
    import packhunt.frontends.robustness as robustness

    given = {}
    monkeypatch.setattr(report, "build_report", lambda cfg, echo, command: given.update(cfg=cfg, command=command))
    monkeypatch.setattr(robustness, "build_robustness", lambda cfg, echo, command: given.update(robustness=cfg))
    rc = cli.main(["reproduce", *argv])
    return rc, capsys.readouterr().err, given


def test_reproduce_passes_your_runs_and_keeps_its_defaults(monkeypatch, capsys):
    rc, _, given = _reproduce(monkeypatch, capsys)
    assert rc == 0 and given["cfg"] == ReportConfig()  # make reproduce: the report's defaults, no run of yours
    assert "robustness" not in given  # make robustness is its own job; REPORT.md links what it wrote
    rc, _, given = _reproduce(monkeypatch, capsys, "--checkpoint", "checkpoints/bio-eq40", "--checkpoint",
                              "checkpoints/bio-scratch/best.ckpt", "--seed-index", "2", "--tables-only")
    cfg = given["cfg"]
    assert rc == 0 and cfg.runs == ("checkpoints/bio-eq40", "checkpoints/bio-scratch/best.ckpt")
    assert cfg.run_seed_index == 2 and cfg.tables_only and cfg.episodes == 1000
    assert given["command"].endswith("--checkpoint checkpoints/bio-eq40 --checkpoint checkpoints/bio-scratch/best.ckpt "
                                     "--seed-index 2 --tables-only")


def test_reproduce_quick_is_a_preview_beside_the_report(monkeypatch, capsys):
    from packhunt.frontends.robustness import RobustnessConfig

    rc, _, given = _reproduce(monkeypatch, capsys, "--quick")
    assert rc == 0 and given["cfg"] == ReportConfig(out="results-quick", episodes=100, preview=True)
    # the preview has ROBUSTNESS.md too, at its 100 episodes, written before REPORT.md (which links it)
    assert given["robustness"] == RobustnessConfig(out="results-quick", episodes=100, preview=True)
    rc, _, given = _reproduce(monkeypatch, capsys, "--quick", "--out", "elsewhere", "--episodes", "50")
    assert rc == 0 and (given["cfg"].out, given["cfg"].episodes, given["cfg"].preview) == ("elsewhere", 50, True)
    assert (given["robustness"].out, given["robustness"].episodes) == ("elsewhere", 50)
    rc, _, given = _reproduce(monkeypatch, capsys, "--quick", "--tables-only")
    assert rc == 0 and "robustness" not in given
    rc, err, given = _reproduce(monkeypatch, capsys, "--quick", "--episodes", "0")
    assert rc == 2 and "--episodes" in err and given == {}


def test_a_preview_says_so_and_shows_its_intervals():
    from packhunt.frontends.report import markdown

    cell = dict(success_rate=0.9, ci95=[0.8256, 0.9448], enemy_max_accel=0.45, episodes=100)
    # 100 episodes: a Wilson interval at 50% spans about 1.96 * 0.5 / 10 = +-9.8 points, +-3.1 at 1000
    note = markdown._preview_note(ReportConfig(episodes=100, preview=True))
    assert note.startswith("**A preview**") and "±10 points" in note and "±3.1 at the full report's 1000" in note
    assert "90.0% [82.6%, 94.5%]" in markdown._short_table({"bio": [cell]}, {0.45: 0.97}, with_interval=True)[2]
    assert "[" not in markdown._short_table({"bio": [cell]}, {0.45: 0.97})[2]


def test_reproduce_records_the_command_it_was_given(monkeypatch, capsys):
    # main(argv) called from Python records its own argv, not the process's sys.argv
    monkeypatch.setattr(sys, "argv", ["pytest", "-q", "tests"])
    rc, _, given = _reproduce(monkeypatch, capsys, "--episodes", "20", "--out", "my results", "--tables-only")
    assert rc == 0 and given["command"] == "packhunt reproduce --episodes 20 --out 'my results' --tables-only"
    rc, _, given = _reproduce(monkeypatch, capsys)
    assert rc == 0 and given["command"] == "packhunt reproduce"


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


def test_your_runs_are_labelled_with_their_world(tmp_path):
    # attack_range differs from the paper's; weight_dis is set to the paper's own value, so it is no difference
    other = with_world(ROOT / "checkpoints" / "bio-eq40" / "best.ckpt", tmp_path / "other.ckpt",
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
    from conftest import TINY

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
    # report.json's flat cells: yours in both modes and every seed, margins for the paper's world only; the shipped
    # run given as yours repeats the cells of its shipped row of Table 3, under the same keys
    for table in ("table4", "table5"):
        for run in (other, shipped):
            cells = [c for c in data["cells"] if c["table"] == table and c["policy"] == run["path"]]
            assert sorted((c["mode"], c["seed_index"]) for c in cells) == sorted(
                (m, i) for m in ("sampled", "greedy") for i in run["seed_indices"] for _ in cfg.enemy_max_accels)
            assert all((c["margin_points"] is None) == (run is other) for c in cells)
    inv = _invariant()
    count, problems, _ = inv.compare({k: v for k, v in data.items() if k not in ("cells", "targets")}, data)
    assert problems == [] and count == len({inv.key_of(c) for c in data["cells"]}) < len(data["cells"])


def test_a_world_with_a_sensing_range_is_other_and_written_as_the_param_parser_reads_it():
    # a checkpoint's header holds a range as a list, a TrainConfig as a pair; both a range, never the paper's world
    world = other_world({"sensing_delay": [0.0, 0.6], "position_noise": (1.0, 2.0), "message_loss": 0.0,
                         "attack_range": 8})
    assert world == {"attack_range": 8.0, "position_noise": (1.0, 2.0), "sensing_delay": (0.0, 0.6)}
    assert world_text(world) == "attack_range=8, position_noise=1:2, sensing_delay=0:0.6"
    assert other_world({"weight_dis": float(EnvParams().weight_dis)}) == {} and world_text({}) == ""
