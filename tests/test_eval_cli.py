"""``packhunt eval``'s output and ``--help``: the checkpoint file it reads, the units and what each mean is over,
progress per cell; the defaults ``--help`` gives for each scenario."""

import json
import re
import shlex
import sys
from pathlib import Path

import pytest

from packhunt.frontends.cli import main
from packhunt.params import EnvParams, default_params, param_names

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "checkpoints" / "bio-scratch"


def _help(capsys, command: str) -> str:
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    return capsys.readouterr().out


def test_help_gives_each_scenarios_defaults_from_default_params(capsys):
    text = _help(capsys, "simulate")
    group, swarm_one, swarm = default_params("group", 1), default_params("swarm", 1), default_params("swarm", 3)
    for name in param_names():
        line = next(line for line in text.splitlines() if line.startswith(f"  {name} (default "))
        assert line.startswith(f"  {name} (default {getattr(group, name):g}")
        if getattr(swarm, name) == getattr(group, name):
            assert "swarm" not in line.split("):")[0]
    # the swarm's field follows its groups: 58.33 m a group, 175 m for the default 3 (not the group's 100)
    line = next(line for line in text.splitlines() if line.startswith("  field_length (default "))
    assert swarm.field_length != group.field_length
    assert f"{group.field_length:g} for the group" in line and "depends on its groups" in line
    assert f"{swarm_one.field_length:.4g} a group" in line and f"{swarm.field_length:g} for 3" in line
    assert f"(default {EnvParams().enemy_max_accel:g})" in text  # --enemy-accel
    assert "  dt (default 0.2)" in text and "  t_max (default 500)" in text  # EnvConfig's


def test_eval_help_says_a_run_folder_means_its_best_ckpt(capsys):
    text = " ".join(_help(capsys, "eval").split())
    assert "its best.ckpt" in text and "else its latest valid checkpoint" in text and "--no-progress" in text


def _cell_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if re.match(r"cell \d+/\d+: ", line)]


@pytest.mark.slow
def test_progress_is_one_plain_line_per_cell_when_stdout_is_not_a_terminal(capsys):
    # capsys is not a terminal (a log, a pipe): no bar, one line per cell as it ends, in the grid's order
    argv = ["eval", "--policy", "constant:approach", "--enemy-accel", "0.45,0.6", "--groups", "1,2", "--episodes", "2"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    lines = _cell_lines(out)
    assert [line.split(":")[0] for line in lines] == [f"cell {i}/4" for i in (1, 2, 3, 4)]
    expected = [("1 group = 4 UAVs", 0.45), ("1 group = 4 UAVs", 0.6), ("2 groups = 8 UAVs", 0.45),
                ("2 groups = 8 UAVs", 0.6)]
    for line, (groups, accel) in zip(lines, expected):
        assert f"scripted, {groups}, enemy a_max {accel:g} m/s²: success " in line and "ETA" in line
    assert out.index(lines[-1]) < out.index("episodes a cell")  # before the table
    assert out.splitlines()[0].startswith("eval: scripted policy constant:approach (bio actions); 4 cells x 2 episodes")
    # --no-progress says the same; with --json the lines go to stderr and stdout holds the JSON alone
    assert main(argv + ["--no-progress"]) == 0
    assert len(_cell_lines(capsys.readouterr().out)) == 4
    assert main(argv + ["--json"]) == 0
    captured = capsys.readouterr()
    assert len(json.loads(captured.out)["cells"]) == 4 and len(_cell_lines(captured.err)) == 4


def test_progress_bar_on_a_terminal(capsys, monkeypatch):
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    assert main(["eval", "--policy", "constant:approach", "--enemy-accel", "0.45,0.6", "--episodes", "2"]) == 0
    out = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", capsys.readouterr().out)  # rich's colours and cursor moves
    assert "2/2" in out and "cells" in out and len(_cell_lines(out)) == 2 and "episodes a cell" in out


def test_table_and_markdown_name_units_groups_and_what_the_times_are_over(capsys, tmp_path):
    argv = ["eval", "--policy", "constant:approach", "--scenario", "swarm", "--groups", "2", "--episodes", "2",
            "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    table = out[out.index("episodes a cell"):]
    for words in ("groups", "(UAVs)", "enemy a_max", "[m/s²]", "ratio to", "our a_max", "successes'", "mean t [s]",
                  "median t [s]", "over the successful episodes only", "UAVs in all"):
        assert words in table, words
    assert "│ 2 (8) " in table  # 2 groups of 4 = 8 UAVs
    md = (tmp_path / "eval.md").read_text()
    assert "| groups (UAVs) | enemy a_max [m/s²] | ratio to our a_max |" in md and "| 2 (8) |" in md
    assert "mean t [s] of successes" in md and "over the successful episodes only" in md
    header = (tmp_path / "eval.csv").read_text().splitlines()[0].split(",")
    assert {"groups", "uavs", "enemy_max_accel", "mean_time_s", "median_time_s"} <= set(header)  # readers' names


def test_eval_records_the_command_it_was_given(capsys, tmp_path, monkeypatch):
    # main(argv) called from Python records its own argv in eval.json and eval.md, not the process's sys.argv
    monkeypatch.setattr(sys, "argv", ["pytest", "-q", "tests"])
    argv = ["eval", "--policy", "constant:approach", "--episodes", "2", "--param", "lambda_p = 0.3", "--out",
            str(tmp_path)]
    assert main(argv) == 0
    command = "packhunt " + shlex.join(argv)
    assert json.loads((tmp_path / "eval.json").read_text())["command"] == command
    assert (tmp_path / "eval.md").read_text().startswith(f"`{command}`")
    assert "'lambda_p = 0.3'" in command


@pytest.mark.slow
def test_eval_of_a_run_folder_names_the_best_ckpt_it_reads(capsys, tmp_path):
    best = str((RUN / "best.ckpt").resolve())
    assert main(["eval", "--checkpoint", str(RUN), "--episodes", "2", "--mode", "greedy", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0]
    assert header.startswith(f"eval: checkpoint {best} (the best.ckpt of run folder {RUN})")
    assert f"{best}: 2 episodes a cell" in out  # the table's title
    assert f"Checkpoint read: `{best}`" in (tmp_path / "eval.md").read_text()
    assert main(["eval", "--checkpoint", str(RUN), "--episodes", "2", "--mode", "greedy", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["checkpoint"] == best and captured.err.startswith(f"eval: checkpoint {best}")
