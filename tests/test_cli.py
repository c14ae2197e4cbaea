import json
import subprocess
import sys

import numpy as np
import pytest

from packhunt.frontends.cli import main

from conftest import run


def test_simulate_json_group(capsys):
    rc, out, _ = run(capsys, "simulate", "--scenario", "group", "--policy", "heuristic", "--seed", "0", "--json")
    assert rc == 0
    res = json.loads(out)
    assert res["outcome"] in ("success", "exposed", "timeout")
    assert res["time_s"] == pytest.approx(res["steps"] * 0.2)
    assert np.asarray(res["final"]["uav_pos"]).shape == (4, 2)
    assert np.asarray(res["final"]["enemy_vel"]).shape == (2,)


def test_simulate_steps_and_params(capsys):
    rc, out, _ = run(capsys, "simulate", "--scenario", "swarm", "--policy", "constant:approach", "--steps", "7",
                     "--param", "dt=0.1", "--param", "lambda_p=0.25", "--enemy-accel", "0.6", "--json")
    assert rc == 0
    res = json.loads(out)
    assert (res["outcome"], res["steps"], res["time_s"], res["enemy_max_accel"]) == ("running", 7, pytest.approx(0.7), 0.6)
    assert np.asarray(res["final"]["uav_pos"]).shape == (12, 2)


@pytest.mark.slow
def test_simulate_json_prints_the_episodes_drawn_sensing_values(capsys):
    argv = ("simulate", "--scenario", "group", "--policy", "constant:approach", "--steps", "3", "--json", "--param",
            "sensing_delay=0:0.6", "--param", "position_noise=1:2", "--param", "message_loss=0.1")
    rc, out, _ = run(capsys, *argv)
    res = json.loads(out)
    assert rc == 0 and res["sensing_ranges"] == {"position_noise": "1:2", "sensing_delay": "0:0.6"}
    drawn = res["sensing_drawn"]
    assert sorted(drawn) == ["position_noise", "sensing_delay"] and 1 <= drawn["position_noise"] <= 2
    assert round(drawn["sensing_delay"] / 0.2, 4) in (0, 1, 2, 3)  # a whole number of steps of dt in the range
    assert json.loads(run(capsys, *argv)[1])["sensing_drawn"] == drawn  # the seed's draw
    rc, out, _ = run(capsys, "simulate", "--policy", "constant:approach", "--steps", "3", "--json")
    assert rc == 0 and "sensing_drawn" not in json.loads(out)  # no ranges: nothing new


@pytest.mark.slow
def test_simulate_trajectory_and_init(capsys, tmp_path):
    init = {"base": [10, 50], "uav_pos": [[30, 40], [30, 45], [30, 55], [30, 60]], "uav_vel": [[0.5, 0]] * 4,
            "enemy_pos": [60, 50], "enemy_vel": [-1, 0]}
    (tmp_path / "init.json").write_text(json.dumps(init))
    out_npz = tmp_path / "traj.npz"
    rc, out, _ = run(capsys, "simulate", "--init", str(tmp_path / "init.json"), "--policy", "random", "--steps", "20",
                     "--trajectory", str(out_npz), "--json")
    assert rc == 0
    steps = json.loads(out)["steps"]
    data = np.load(out_npz)
    assert data["uav_pos"].shape == (steps + 1, 4, 2) and data["uav_vel"].shape == (steps + 1, 4, 2)
    assert data["enemy_pos"].shape == (steps + 1, 2) and data["enemy_vel"].shape == (steps + 1, 2)
    assert data["actions"].shape == (steps, 4) and data["reward"].shape == (steps, 4)
    assert data["attack_group"].shape == (steps,)
    np.testing.assert_allclose(data["uav_pos"][0], init["uav_pos"])
    np.testing.assert_allclose(data["enemy_vel"][0], init["enemy_vel"])
    # one step of the enemy from (60, 50) at (-1, 0): it moved left
    assert data["enemy_pos"][1, 0] < 60
    assert not list(tmp_path.glob(".traj.npz*"))  # no temporary file left behind


@pytest.mark.slow
def test_simulate_same_seed_same_result(capsys):
    a = run(capsys, "simulate", "--policy", "random", "--seed", "3", "--steps", "50", "--json")[1]
    b = run(capsys, "simulate", "--policy", "random", "--seed", "3", "--steps", "50", "--json")[1]
    c = run(capsys, "simulate", "--policy", "random", "--seed", "4", "--steps", "50", "--json")[1]
    assert a == b and a != c


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--enemy-accel", "-1"], "enemy_max_accel = -1.0 is out of range; allowed: > 0"),
        (["--param", "drag=0"], "drag = 0.0 is out of range"),
        (["--param", "dt=-0.2"], "dt = -0.2 is out of range"),
        (["--param", "t_max=0"], "t_max = 0.0 is out of range"),
        (["--param", "attack_range=-5"], "attack_range = -5.0"),
        (["--param", "max_accel=0"], "max_accel = 0.0"),
        (["--param", "nonsense=1"], "parameter 'nonsense' is not known"),
        (["--param", "lambda_p"], "--param 'lambda_p' is malformed"),
        (["--policy", "constant:fly"], "action 'fly' is not in the bio action space"),
        (["--policy", "smart"], "policy 'smart' is not known"),
        (["--action-space", "original", "--policy", "constant:approach"], "not in the original action space"),
        (["--steps", "0"], "--steps 0 is out of range"),
        (["--scenario", "group", "--groups", "3"], "--groups 3 is out of range for the group scenario"),
        (["--scenario", "swarm", "--groups", "0"], "groups = 0 is out of range"),
        (["--init", "/nonexistent/init.json"], "no such file"),
        (["--scenario", "cube"], "invalid choice"),
        (["--seed", "x"], "invalid int value"),
    ],
)
def test_bad_input_exits_2_without_traceback(capsys, argv, needle):
    rc, out, err = run(capsys, "simulate", *argv)
    assert rc == 2
    assert needle in err
    assert "Traceback" not in err + out


@pytest.mark.parametrize(
    "content,needle",
    [
        ("{oops", "malformed JSON"),
        (json.dumps({"base": [10, 50], "uav_pos": [[20, 35]], "enemy_pos": [90, 50]}), "expected [4, 2] (4 UAVs)"),
        (json.dumps({"base": [10, 50], "uav_pos": [[20, 35]] * 4, "enemy_pos": [90, 150]}), "enemy_pos = [90.0, 150.0] is outside the field"),
    ],
)
def test_bad_init_files(capsys, tmp_path, content, needle):
    path = tmp_path / "bad.json"
    path.write_text(content)
    rc, _, err = run(capsys, "simulate", "--init", str(path))
    assert rc == 2 and needle in err and "Traceback" not in err


@pytest.mark.parametrize("argv", [["simulate", "--help"], ["simulate", "--enemy-acel", "1"], ["simulate", "--steps", "0"],
                                  ["train", "--out", "runs/x", "--preset", "slow"], ["--help"]])
def test_simulate_and_train_parsers_load_no_jax(argv):
    # the parsers read the world's fields and the presets' names in plain Python (packhunt.param_fields, train.presets)
    code = (f"import sys\nfrom packhunt.frontends.cli import main\ntry:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('jax', 'flax', 'numpy') if m in sys.modules), file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stderr.splitlines()[-1] == "[]", proc.stderr


def test_console_script_exit_code_and_stderr():
    proc = subprocess.run([sys.executable, "-m", "packhunt", "simulate", "--param", "drag=-1"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "drag = -1.0 is out of range" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_plot_and_animate_from_the_cli(capsys, tmp_path):
    rc, _, _ = run(capsys, "simulate", "--scenario", "swarm", "--steps", "40", "--plot", str(tmp_path / "t.png"),
                   "--curves", str(tmp_path / "c.png"), "--animate", str(tmp_path / "a.gif"))
    assert rc == 0
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "a.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_eval_table_is_not_cut_when_stdout_is_not_a_terminal(capsys):
    # capsys is not a terminal, like `packhunt eval ... | tee log`: rich would cut the table to 80 columns
    # ("succ…"); the full header must come through.
    rc, out, _ = run(capsys, "eval", "--policy", "constant:approach", "--episodes", "2", "--enemy-accel", "0.45")
    assert rc == 0
    header = next(line for line in out.splitlines() if "mode" in line)
    assert "success" in header and "median t [s]" in header and "…" not in out
    assert len(header) > 80


def test_eval_help_gives_the_default_mode(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    assert "or both (the default: a cell each)" in " ".join(capsys.readouterr().out.split())


@pytest.mark.slow
def test_simulate_says_which_files_it_wrote(capsys, tmp_path):
    plot, page = tmp_path / "run.png", tmp_path / "run.html"
    rc, out, _ = run(capsys, "simulate", "--steps", "20", "--plot", str(plot), "--html", str(page))
    assert rc == 0 and plot.is_file() and page.is_file()
    assert out.splitlines()[-2:] == [f"wrote {plot}", f"wrote {page}"]
    rc, out, _ = run(capsys, "simulate", "--steps", "20", "--plot", str(plot), "--json")
    assert rc == 0 and json.loads(out)["files"] == [str(plot)]


@pytest.mark.parametrize("argv", [["--help"], ["simulate", "--enemy-acel", "3"], ["train", "--resume", "--out", "nope"]],
                         ids=["help", "typo", "refusal"])
def test_the_cli_answers_within_a_second(argv, tmp_path):
    # the median of 5 fresh processes (measured: 0.07 s on the 2-core CPU); jax, matplotlib and the report load only
    # in the commands that use them, after the flags' checks
    import statistics
    import time

    def once() -> float:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "packhunt", *argv], cwd=tmp_path, capture_output=True, timeout=60)
        return time.perf_counter() - t0

    assert statistics.median(once() for _ in range(5)) <= 1.0
