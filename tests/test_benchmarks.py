"""The benchmarks' shared output: result cells written by ``results.write_cells``, their tables, and the labels a
trained policy's cells carry. The tables are checked against results committed under docs/."""

import csv
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from packhunt.app import results, trained
from packhunt.core.evaluate import summarize_results
from packhunt.sim.outcome import Outcome

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str):
    """A benchmark script as a module (its folder on the path, for its own sibling imports)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))


def _cell(successes: int, n: int, accel: float, **labels) -> dict:
    outcome = np.array([Outcome.SUCCESS] * successes + [Outcome.EXPOSED] * (n - successes))
    return dict(summarize_results(outcome, np.full(n, 100), 0.2), enemy_max_accel=accel, accel_ratio=accel / 0.3,
                groups=1, uavs=4, seed=0, **labels)


def test_learned_table_rebuilds_the_committed_one(tmp_path):
    _script("learned_sweep").rebuild(ROOT / "docs/learned/learned.json", tmp_path, seed=0)
    assert (tmp_path / "learned.md").read_text() == (ROOT / "docs/learned/learned.md").read_text()


def test_baselines_table_is_the_committed_one():
    folder = ROOT / "docs/baselines/formation"
    rows = json.loads((folder / "baselines.json").read_text())
    text = (folder / "baselines.md").read_text()
    caption = text.split("\n\n", 1)[0]
    table = results.accel_table(rows, ("scenario", "policy"), _script("scripted_baselines").row)
    assert f"{caption}\n\n{table}\n" == text


def test_accel_table_keeps_the_order_and_marks_a_missing_cell():
    cells = [_cell(3, 4, 0.45, label="a"), _cell(1, 4, 0.6, label="a"), _cell(4, 4, 0.6, label="b")]
    lines = results.accel_table(cells, ("policy",), lambda c: (c["label"],)).splitlines()
    assert lines[:2] == ["| policy | 0.45 | 0.60 |", "|---|---|---|"]
    assert lines[2] == f"| a | {results.format_cell(cells[0])} | {results.format_cell(cells[1])} |"
    assert lines[3] == f"| b | - | {results.format_cell(cells[2])} |"


def test_write_cells_under_a_name_with_more_columns_and_facts(tmp_path):
    cells = [_cell(3, 4, 0.45, policy="p", mode="greedy", label="x", train_seed=2)]
    columns = results.CELL_COLUMNS + ("label", "train_seed")
    results.write_cells(tmp_path, cells, "bench --flag", "mine", table="TABLE", columns=columns,
                        meta=dict(episodes=4), head=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.csv", "mine.json", "mine.md"]
    assert (tmp_path / "mine.md").read_text() == "TABLE\n"
    assert json.loads((tmp_path / "mine.json").read_text()) == {"command": "bench --flag", "episodes": 4, "cells": cells}
    with open(tmp_path / "mine.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert (row["label"], row["train_seed"], row["success"], row["exposed"]) == ("x", "2", "3", "1")


def test_write_cells_by_default_writes_evals_files(tmp_path):
    cells = [_cell(1, 2, 0.6, policy="p", mode="sampled", checkpoint="runs/a/best.ckpt")]
    results.write_cells(tmp_path, cells, "packhunt eval --out x")
    text = (tmp_path / "eval.md").read_text()
    assert text == "`packhunt eval --out x`\n\nCheckpoint read: `runs/a/best.ckpt`\n\n" + results.cells_markdown(cells)
    with open(tmp_path / "eval.csv", newline="") as f:
        assert tuple(csv.DictReader(f).fieldnames) == results.CELL_COLUMNS


def test_reward_table_pairs_each_seeds_sampled_cell_and_names_the_episodes():
    reward = _script("reward_ablation")
    runs = [dict(cells=[_cell(k, 8, 0.45, mode="greedy", train_seed=k, first_at_s=None if k == 0 else 12.0)],
                 sampled_cells=[_cell(8 - k, 8, 0.45, mode="sampled", train_seed=k)], best_held_out=[k / 8],
                 train_s=1.0, reused=None) for k in (0, 1)]
    cells = reward.arm_cells("sparse", runs)
    assert [(c["mode"], c["train_seed"], c["reward"]) for c in cells] == [
        ("greedy", 0, "sparse"), ("sampled", 0, "sparse"), ("greedy", 1, "sparse"), ("sampled", 1, "sparse")]
    text = reward.markdown(dict(preset="fast", total_steps=10, decision_period=1, target=0.3, episodes=8), cells)
    assert "success, greedy, 8 episodes" in text
    rows = text.splitlines()[-2:]
    assert rows[1] == (f"| sparse | 1 | {results.format_cell(cells[2])} | 87.5% | 0.0% | "
                       f"{results.format_cell(cells[3])} | 12.5% | 12 s |")
    assert rows[0].endswith("| 0.0% | never |")


def test_trained_cells_are_the_grid_labelled(monkeypatch):
    seeds = trained.load_seeds(ROOT / "checkpoints/bio-scratch")
    assert [s.seed_index for s in seeds] == list(range(seeds[0].config.run.num_seeds)) and len(seeds) > 1
    assert {s.source for s in seeds} == {seeds[0].source}
    assert [s.train_seed for s in seeds] == [seeds[0].config.run.seed + i for i in range(len(seeds))]
    learned = seeds[1]
    grid = [_cell(2, 4, 0.45)]
    calls = []
    monkeypatch.setattr(trained.TrainedPolicy, "grid", lambda self, *a: calls.append(a) or [dict(c) for c in grid])

    class Swarm:
        n_groups = 3

    env = Swarm()
    (cell,) = learned.cells(env, "params", "sampled", 7, 4, [0.45], policy="mine")
    assert calls == [(env, "params", "sampled", 7, 4, [0.45], None)]
    assert cell == dict(grid[0], policy="mine", mode="sampled", scenario="swarm", action_space="bio",
                        checkpoint=str(learned.source), seed_index=1, train_seed=learned.train_seed)


def test_compile_log_tallies_the_compiles_over_the_bar():
    # three compiles, two of one program: 2.5 + 1.5 s over 1 s (4.0 s, one program), 0.25 s under; lowering 0.5 s
    log = "\n".join(["INFO Finished XLA compilation of jit(grid) in 2.5 s",
                     "INFO Finished XLA compilation of jit(step) in 0.25 s",
                     "INFO Finished jaxpr to MLIR module conversion jit(grid) in 0.5 s",
                     "INFO Finished XLA compilation of jit(grid) in 1.5 s"])
    t = _script("compile_log").tally(log)
    assert (t["compiles"], t["over_count"], t["over_s"], t["compile_s"], t["lowering_s"]) == (3, 2, 4.0, 4.25, 0.5)
    assert t["by_program"] == {"jit(grid)": [2, 4.0]}


def test_report_rows_refuses_a_bad_count(capsys):
    assert _script("report_rows").main(["--episodes", "0"]) == 2
    assert "--episodes, --lanes, --row-lanes and --iterations are out of range" in capsys.readouterr().err
    assert _script("report_rows").main(["--row-lanes", "0"]) == 2


@pytest.mark.slow
def test_report_rows_times_a_row_and_a_bare_decision(tmp_path):
    out = tmp_path / "rows.json"
    argv = ["--scenario", "group", "--rows", "heuristic", "--episodes", "2", "--row-lanes", "4", "--bare",
            "checkpoints/bio-scratch", "--lanes", "4", "--iterations", "2", "--json", str(out)]
    assert _script("report_rows").main(argv) == 0
    row, bare = json.loads(out.read_text())
    assert row["row"] == "heuristic" and row["run_s"] > 0 and row["first_s"] > 0 and row["lanes"] == 4
    assert len(row["cells_digest"]) == 12
    assert bare["decision_period"] == 5 and bare["actor_ms"] > 0 and bare["env_ms"] > 0


def test_robustness_step_refuses_bad_lanes(capsys):
    assert _script("robustness_step").main(["--lanes", "0,8"]) == 2
    assert _script("robustness_step").main(["--lanes", "many"]) == 2
    assert "--lanes (integers >= 1)" in capsys.readouterr().err


@pytest.mark.slow
def test_robustness_step_times_a_scripted_and_a_learned_step(capsys):
    argv = ["--scenario", "group", "--policies", "formation,checkpoints/bio-scratch", "--lanes", "4",
            "--iterations", "2"]
    assert _script("robustness_step").main(argv) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["policy"] for r in rows] == ["formation", "every action 0", "checkpoints/bio-scratch"]
    assert all(r["lanes"] == 4 and r["ms_per_dt"] > 0 for r in rows)


def test_scripted_digest_refuses_a_bad_count(capsys):
    assert _script("scripted_digest").main(["--episodes", "0"]) == 2
    assert "--episodes = 0 is out of range" in capsys.readouterr().err
