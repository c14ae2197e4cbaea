"""packhunt sweep: the TOML grid, the local and the Ray backends (equal results), retries from a checkpoint, the CLI.

Every run here is test_train's tiny run (8 envs x 16 steps an update, 2 updates a chunk, 3 chunks: 768 env-steps,
16-unit networks) without the warm start (teacher = "none": two programs fewer to compile); the runs share a
persistent JAX compilation cache, so each program compiles once for the module and the Ray workers load it.
"""

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import pytest

from packhunt.frontends.cli import main
from packhunt.params import ConfigError
from packhunt.frontends.sweep import expand, load_config, parse_config, run_one, run_sweep, worker_env

# One worker runs the whole module (make test: --dist loadgroup), so the module's fixtures run once.
pytestmark = pytest.mark.xdist_group("sweep")
ROOT = Path(__file__).resolve().parents[1]
# test_train's TINY run
TINY = dict(num_envs=8, rollout_len=16, hidden=16, num_minibatches=2, num_epochs=2, updates_per_chunk=2,
            total_steps=768, checkpoint_every=1, clone_rounds=2, clone_rollout=8, clone_steps=5, clone_batch=64,
            clone_buffer_rounds=2, clone_beta_rounds=1, warmup_chunks=1, eval_episodes=8, teacher="none")
NAMES = ["bio-fast-a0.45-s0", "bio-fast-a0.45-s1"]


def tiny_toml(cache, **train) -> str:
    overrides = "\n".join(f"{k} = {json.dumps(v)}" for k, v in {**TINY, **train}.items())
    return f"""
[sweep]
seeds = [0, 1]
action_spaces = ["bio"]
enemy_accel = [[0.45, 0.0]]
presets = ["fast"]
retries = 2
compile_cache = "{cache}"
[train]
{overrides}
[eval]
episodes = 16
accels = [0.45, 0.9]
groups = [1]
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    path = folder / "tiny.toml"
    path.write_text(tiny_toml(folder / "jaxcache"))
    return path


@pytest.fixture(scope="module")
def local(tiny):
    out = tiny.parent / "local"
    return out, run_sweep(load_config(tiny), out, backend="local", echo=lambda m: None)


@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip("ray")
    with warnings.catch_warnings():  # Ray starts its processes by fork + exec: JAX's fork warning is a false alarm
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        ray.init(num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()


# ------------------------------------------------------------------------------------------- the TOML grid


def test_example_parses_and_expands_in_a_fixed_order():
    config = load_config(ROOT / "examples" / "sweep.toml")
    names = [s.name for s in expand(config)]
    assert len(names) == 2 * 2 * 2 * 1 == len(set(names))
    assert names[:4] == ["bio-fast-a0.45-s0", "bio-fast-a0.45-s1", "bio-fast-a0.45-0.9-s0", "bio-fast-a0.45-0.9-s1"]
    spec = expand(config)[2]
    train = spec.train_config()
    assert (train.action_space, train.enemy_max_accel, train.enemy_max_accel_spread, train.run.seed) == ("bio", 0.45, (0.0, 0.45), 0)
    assert train.run.total_steps == 100000 and config.eval.groups == (1, 3) and config.retries == 2
    # its header says how long its runs take, as measured (a run cold and compiled, times the runs)
    header = (ROOT / "examples" / "sweep.toml").read_text().split("[sweep]")[0]
    assert re.search(r"# Time: 6 to 11 min .* 84 s .* 45 s .*8 x 45 s .* 8 x 84 s", " ".join(header.split()))
    tiny = expand(load_config(ROOT / "examples" / "sweep-tiny.toml"))  # the timings' sweep of docs/cluster.md
    assert [s.name for s in tiny] == [f"bio-fast-a0.45-s{i}" for i in range(4)]
    assert tiny[3].train_config().run.total_steps == 768 and tiny[3].train_config().warm_start.teacher == "none"
    # a bare number means no randomisation; defaults fill the rest
    config = parse_config("[sweep]\nenemy_accel = [0.6]\n")
    assert [s.name for s in expand(config)] == ["bio-fast-a0.6-s0"] and config.eval.modes == ("greedy",)


@pytest.mark.parametrize("text, message", [
    ("[sweep]\nseeds = [0, -1]", "sweep.seeds[1] = -1 is out of range; allowed: integers >= 0"),
    ("[sweep]\nseeds = [0, 0]", "sweep.seeds holds 0 twice"),
    ("[sweep]\naction_spaces = ['bio', 'quantum']", "sweep.action_spaces[1] = 'quantum' is out of range; allowed: 'bio' or 'original'"),
    ("[sweep]\npresets = ['slow']", "sweep.presets[0] = 'slow' is out of range; allowed: 'fast', 'flagship', 'scratch', 'paper' or 'robust'"),
    ("[sweep]\nenemy_accel = [[0.45, 0.3]]", "sweep.enemy_accel[0] = [0.45, 0.3] is out of range; allowed: A (> 0) or a pair"),
    ("[sweep]\nenemy_accel = [[0.45]]", "sweep.enemy_accel[0] = [0.45] is out of range"),
    ("[sweep]\nretries = -1", "sweep.retries = -1 is out of range; allowed: an integer from 0 to 100"),
    ("[sweep]\nsteps = 3", "sweep.steps is not known; allowed: seeds, action_spaces, enemy_accel, presets, retries"),
    ("[sweep]\n[eval]\nretries = 2", "eval.retries is not known; allowed: episodes, accels, groups, modes, seed (retries belongs in [sweep])"),
    ("[sweep]\n[eval]\nepisodes = 0", "eval.episodes = 0 is out of range; allowed: an integer from 1 to 1000000"),
    ("[sweep]\n[eval]\naccels = [0.45, -1]", "eval.accels[1] = -1 is out of range; allowed: numbers > 0"),
    ("[sweep]\n[eval]\nmodes = ['greedy', 'best']", "eval.modes[1] = 'best' is out of range; allowed: 'greedy' or 'sampled'"),
    ("[sweep]\n[train]\nlr = 'fast'", "train.lr = 'fast' is out of range; allowed: a number"),
    ("[sweep]\n[train]\nnum_envs = 8.5", "train.num_envs = 8.5 is out of range; allowed: an integer"),
    ("[sweep]\n[train]\nwarp = 1", "train.warp is not a training parameter; allowed: enemy_max_accel_spread, layout, reward, groups, ppo.num_envs"),
    ("[sweep]\n[train]\nseed = 3", "train.seed is set by the grid; use sweep.seeds"),
    ("[sweep]\n[train]\nlr = -1", "train.lr = -1 is out of range; allowed: a number > 0"),
    ("[sweep]\naction_spaces = ['original']\n[train]\nteacher = 'heuristic'", "run original-fast-a0.45-s0: warm_start.teacher"),
    ("[sweep]\n[ray]\nnum_cpus = 0", "ray.num_cpus = 0 is out of range; allowed: a number > 0"),
    ("[swept]\nseeds = [0]", "[swept] is not known; allowed tables: [sweep], [train], [env], [eval], [ray]"),
    ("[eval]\nepisodes = 3", "[sweep] is missing"),
    ("[sweep\n", "not valid TOML"),
])
def test_bad_configs_name_the_key_and_its_allowed_values(text, message):
    with pytest.raises(ConfigError) as err:
        parse_config(text, source="bad.toml")
    assert str(err.value).startswith("bad.toml: ") and message in str(err.value), str(err.value)


def test_cli_bad_config_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nseeds = ['zero']\n")
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"packhunt sweep: error: {bad}: sweep.seeds[0] = 'zero' is out of range; allowed: integers >= 0\n"
    assert main(["sweep", "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "o"), "--address", "auto"]) == 2
    assert capsys.readouterr().err == "packhunt sweep: error: --address is for --backend ray\n"
    # the installed command: exit code 2, one line on stderr, no traceback, nothing trained
    proc = subprocess.run([sys.executable, "-m", "packhunt", "sweep", "--backend", "ray", "--config", str(bad),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_worker_env_forwards_the_numerics_settings(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=1")
    monkeypatch.setenv("JAX_ENABLE_X64", "0")
    monkeypatch.setenv("HOME_OF_SOMETHING", "x")
    monkeypatch.delenv("JAX_PLATFORMS", raising=False)
    env = worker_env({"OMP_NUM_THREADS": 1})
    assert env["XLA_FLAGS"] == "--xla_force_host_platform_device_count=1" and env["JAX_ENABLE_X64"] == "0"
    assert env["JAX_PLATFORMS"] == "cpu" and env["OMP_NUM_THREADS"] == "1" and "HOME_OF_SOMETHING" not in env


# ------------------------------------------------------------------------------------------- running it


@pytest.mark.slow
def test_local_backend_writes_each_run_folder(local):
    out, summary = local
    assert list(summary["runs"]) == NAMES and not summary["failed"]
    for name in NAMES:
        folder = out / name
        assert (folder / "DONE").exists() and (folder / "best.ckpt").exists() and (folder / "metrics.csv").exists()
        result = json.loads((folder / "result.json").read_text())
        assert result == summary["runs"][name]
        assert json.loads((folder / "eval.json").read_text())["cells"] == result["cells"]
        assert (folder / "eval.csv").exists() and (folder / "eval.md").exists()
        assert [c["enemy_max_accel"] for c in result["cells"]] == [0.45, 0.9]
        assert all(c["episodes"] == 16 and c["mode"] == "greedy" and c["groups"] == 1 for c in result["cells"])
        assert result["env_steps"] == 768 and result["chunks"] == 3 and result["policy"] == "best.ckpt"
        attempts = json.loads((folder / "attempts.json").read_text())
        assert [(a["attempt"], a["status"], a["resumed_from"]) for a in attempts] == [(1, "done", None)]
    # the seeds differ
    assert summary["runs"][NAMES[0]]["final_sha256"] != summary["runs"][NAMES[1]]["final_sha256"]
    sweep = json.loads((out / "sweep.json").read_text())
    assert [r["name"] for r in sweep["runs"]] == NAMES and all(r["status"] == "done" for r in sweep["runs"])
    assert sweep["runs"][0]["result"] == summary["runs"][NAMES[0]]


@pytest.mark.slow
def test_done_runs_are_skipped_and_the_cli_prints_the_table(local, tiny, capsys):
    out, summary = local
    t0 = time.perf_counter()
    assert main(["sweep", "--config", str(tiny), "--out", str(out)]) == 0
    assert time.perf_counter() - t0 < 10  # nothing trained again
    text = capsys.readouterr().out
    assert "2 runs, 2 done already, 0 to run" in text and NAMES[0] in text and "greedy 1g a=0.9" in text
    sweep = json.loads((out / "sweep.json").read_text())
    assert all(r["skipped"] for r in sweep["runs"])
    assert {r["name"]: r["result"] for r in sweep["runs"]} == summary["runs"]


@pytest.mark.slow
def test_a_folder_of_another_configuration_fails_without_retries(local, tiny, tmp_path):
    # same run name, another lr: the checkpoints do not fit; the run fails at once (no retry), the others run on
    import shutil

    out = tmp_path / "other"
    shutil.copytree(local[0] / NAMES[0], out / NAMES[0], ignore=shutil.ignore_patterns("DONE"))
    cache = tiny.parent / "jaxcache"
    config = parse_config(tiny_toml(cache, lr=1e-4).replace("seeds = [0, 1]", "seeds = [0]"), source="other.toml")
    summary = run_sweep(config, out, echo=lambda m: None)
    assert not summary["runs"] and "was made with another configuration" in summary["failed"][NAMES[0]]
    assert summary["info"][NAMES[0]]["attempts"] == 2  # the copied run's attempt, and this one
    assert json.loads((out / "sweep.json").read_text())["runs"][0]["status"] == "failed"


@pytest.mark.slow
def test_ray_backend_equals_local_and_retries_a_killed_run_from_its_checkpoint(local, tiny, ray_cluster, tmp_path):
    out = tmp_path / "ray"
    victim = out / NAMES[1]
    killed = {}

    def kill_after_first_checkpoint():
        # SIGKILL the worker of the second run once its first checkpoint (after chunk 0 of 3) is on disk
        deadline = time.time() + 300
        while time.time() < deadline and not killed:
            attempts = victim / "attempts.json"
            if (victim / "ckpt-00000002.ckpt").exists() and attempts.exists():
                pid = json.loads(attempts.read_text())[0]["pid"]
                if pid != os.getpid():
                    os.kill(pid, signal.SIGKILL)
                    killed["pid"] = pid
                return
            time.sleep(0.005)

    killer = threading.Thread(target=kill_after_first_checkpoint, daemon=True)
    killer.start()
    summary = run_sweep(load_config(tiny), out, backend="ray", echo=lambda m: None)
    killer.join(timeout=5)
    assert killed, "the killer never found the run's first checkpoint"
    assert not summary["failed"], summary["failed"]
    # bit for bit: the same checkpoints (payload SHA-256), best policies and evaluation cells as the local backend
    assert summary["runs"] == local[1]["runs"]
    attempts = json.loads((victim / "attempts.json").read_text())
    assert len(attempts) == 2 and attempts[0]["pid"] == killed["pid"] and attempts[0]["status"] == "running"
    assert attempts[1]["pid"] != killed["pid"] and attempts[1]["status"] == "done"
    assert attempts[1]["resumed_from"]["chunk"] in (1, 2, 3)  # from a checkpoint, not from scratch
    # the resumed run's metrics hold every chunk once
    import csv

    with open(victim / "metrics.csv") as f:
        assert [int(r["chunk"]) for r in csv.DictReader(f)] == [0, 1, 2]
    assert summary["info"][NAMES[1]]["attempts"] == 2 and summary["info"][NAMES[0]]["attempts"] == 1


@pytest.mark.slow
def test_run_one_reads_a_done_folder_back(local):
    out, summary = local
    spec = expand(load_config(out.parent / "tiny.toml"))[0]
    assert run_one(spec, out) == summary["runs"][spec.name]


def test_env_table_sets_the_world_of_every_run_and_its_name():
    text = tiny_toml("/tmp/unused") + "[env]\nattack_range = 8\nweight_encircle = 5.0\n"
    config = parse_config(text)
    specs = expand(config)
    assert [s.name for s in specs] == [n + "-attack_range8-weight_encircle5" for n in NAMES]
    assert specs[0].train_config().env_overrides == {"attack_range": 8.0, "weight_encircle": 5.0}
    assert config.to_dict()["env"] == {"attack_range": 8.0, "weight_encircle": 5.0}
    with pytest.raises(ConfigError, match="env.attack_rang is not a field of the world; allowed: drag"):
        parse_config(tiny_toml("/tmp/unused") + "[env]\nattack_rang = 8\n")
    with pytest.raises(ConfigError, match=r"run bio-fast-a0.45-s0-attack_range-1: env.attack_range = -1.0 is out of "
                                          r"range; allowed: > 0"):
        parse_config(tiny_toml("/tmp/unused") + "[env]\nattack_range = -1\n")


def test_env_table_takes_a_sensing_range_as_the_param_parser_reads_it():
    config = parse_config(tiny_toml("/tmp/unused") + '[env]\nsensing_delay = "0:0.6"\nposition_noise = [1, 1]\n')
    specs = expand(config)
    assert [s.name for s in specs] == [n + "-position_noise1-sensing_delay0:0.6" for n in NAMES]
    assert specs[0].train_config().env_overrides == {"position_noise": 1.0, "sensing_delay": (0.0, 0.6)}
    assert parse_config(config.to_dict()).env == config.env  # sweep.json's config reads back
    for table, needle in [('attack_range = "1:2"', "env.attack_range = '1:2' is a range; allowed: a number"),
                          ('message_loss = "0:1"', "env.message_loss = 0:1 is out of range"),
                          ('position_noise = "2:x"', "env.position_noise = '2:x'"),
                          ("position_noise = true", "env.position_noise = True is not a number")]:
        with pytest.raises(ConfigError, match=needle):
            parse_config(tiny_toml("/tmp/unused") + f"[env]\n{table}\n")


@pytest.mark.slow
def test_a_done_run_of_another_config_is_refused_and_a_larger_total_extends_it(local, tiny, tmp_path):
    import shutil

    out = tmp_path / "changed"
    shutil.copytree(local[0] / NAMES[0], out / NAMES[0])  # DONE included
    cache = tiny.parent / "jaxcache"
    one_seed = lambda **train: parse_config(tiny_toml(cache, **train).replace("seeds = [0, 1]", "seeds = [0]"))  # noqa: E731
    summary = run_sweep(one_seed(lr=1e-4), out, echo=lambda m: None)
    assert not summary["runs"] and "\n  ppo.lr = 0.0003 there, 0.0001 here" in summary["failed"][NAMES[0]]
    summary = run_sweep(one_seed(total_steps=1024, anneal_restart=True), out, echo=lambda m: None)
    result = summary["runs"][NAMES[0]]
    assert not summary["info"][NAMES[0]]["skipped"] and result["chunks"] == 4 and result["env_steps"] == 1024
