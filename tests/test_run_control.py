"""Runs you can extend, interrupt and read: --resume with a larger total, Ctrl-C, the progress lines, TensorBoard."""

import os
import re
import signal
import subprocess
import sys
import time

import optax
import pytest

from packhunt.app import training
from packhunt.params import ConfigError
from packhunt.train import checkpoint
from packhunt.train.config import make_config
from packhunt.train.mappo import learning_rate
from packhunt.train.progress import plan_line
from packhunt.train.runner import lr_segments, train

# PPO alone (no teacher): 8 envs x 16 steps an update, 2 updates a chunk, 16-unit networks, 8 held-out episodes.
PPO_ONLY = dict(teacher="none", num_envs=8, rollout_len=16, hidden=16, num_minibatches=2, num_epochs=1,
                updates_per_chunk=2, checkpoint_every=1, eval_episodes=8, anneal_lr=False)
CHUNK = 8 * 16 * 2  # env-steps a chunk
# With a warm start of 2 tiny DAgger rounds of the formation teacher.
WARM = dict(PPO_ONLY, teacher="formation", clone_rounds=2, clone_rollout=8, clone_steps=5, clone_batch=64,
            clone_buffer_rounds=2, clone_beta_rounds=1, warmup_chunks=0)


def _args(values: dict, total: int) -> list[str]:
    return [f"--param={k}={v}" for k, v in values.items()] + ["--total-steps", str(total)]


def _final_payload(folder):
    return checkpoint.read_header(checkpoint.list_checkpoints(folder)[0])[1]


def _as_text(rows):
    """Metrics rows as metrics.csv writes them (a resume reads its earlier rows back as text), timings left out."""
    return [{k: str(v) for k, v in r.items() if k not in ("wall_s", "env_steps_per_s")} for r in rows]


@pytest.mark.slow
def test_extending_a_run_is_bit_identical_to_the_longer_run(tmp_path):
    longer = make_config("fast", **PPO_ONLY, total_steps=3 * CHUNK)
    whole = train(longer, tmp_path / "whole", progress=False)
    train(make_config("fast", **PPO_ONLY, total_steps=2 * CHUNK), tmp_path / "grown", progress=False)
    grown = train(longer, tmp_path / "grown", resume=True, progress=False)
    assert grown["result"].status == "finished" and grown["result"].chunk == 3
    assert _final_payload(tmp_path / "grown") == _final_payload(tmp_path / "whole")
    assert _as_text(grown["rows"]) == _as_text(whole["rows"])  # the rows, as metrics.csv holds them, but the timings
    # resuming the finished run with its total: nothing to do, its final checkpoint named
    again = train(longer, tmp_path / "grown", resume=True, progress=False)
    assert again["result"].status == "already finished"
    assert again["checkpoint"] == checkpoint.list_checkpoints(tmp_path / "grown")[0]


@pytest.mark.slow
def test_refused_resumes_name_each_field_and_anneal_restart_extends(tmp_path):
    annealed = dict(PPO_ONLY, anneal_lr=True)
    # a 2-chunk annealed run stopped after its first chunk (8 optimiser steps in all: 2 updates x 1 epoch x 2
    # minibatches a chunk)
    train(make_config("fast", **annealed, total_steps=2 * CHUNK), tmp_path / "run", progress=False, max_chunks=1)
    newest = checkpoint.list_checkpoints(tmp_path / "run")[0]
    # one line per field that differs (the CLI prints the message as it is)
    with pytest.raises(ConfigError, match=r"ppo.lr = 0.0003 there, 0.001 here\n  ppo.hidden = 16 there, 32 here$"):
        train(make_config("fast", **dict(annealed, lr=1e-3, hidden=32), total_steps=2 * CHUNK), tmp_path / "run",
              resume=True, progress=False)
    # a resume's config is the run's own, with the options given on top: none given, the stored one
    stored = checkpoint.read_config(newest)
    assert training.run_config(tmp_path / "run", None, {}, resume=True) == stored
    assert training.run_config(tmp_path / "run", None, {"total_steps": 3 * CHUNK}, resume=True) == make_config(
        "fast", **annealed, total_steps=3 * CHUNK)
    with pytest.raises(ConfigError, match=r"--resume: .*nowhere holds no checkpoint to resume.*leave out --resume"):
        training.run_config(tmp_path / "nowhere", None, {}, resume=True)
    with pytest.raises(ConfigError, match=r"--resume: .*nowhere holds no checkpoint to resume"):
        train(stored, tmp_path / "nowhere", resume=True, progress=False)
    assert not (tmp_path / "nowhere").exists()
    with pytest.raises(ConfigError, match=rf"total_steps = {3 * CHUNK} differs .* with anneal_lr = True.*anneal_restart"):
        train(make_config("fast", **annealed, total_steps=3 * CHUNK), tmp_path / "run", resume=True, progress=False)
    with pytest.raises(ConfigError, match=rf"total_steps = {CHUNK} is below checkpoint {newest}'s {2 * CHUNK}"):
        train(make_config("fast", **annealed, total_steps=CHUNK), tmp_path / "run", resume=True, progress=False)
    # anneal_restart extends to 3 chunks (12 steps): from the rate at count 4, 3e-4 x (1 - 4/8) = 1.5e-4, to 0 at 12
    res = train(make_config("fast", **annealed, anneal_restart=True, total_steps=3 * CHUNK), tmp_path / "run",
                resume=True, progress=False)
    assert res["result"].status == "finished" and res["result"].chunk == 3
    segments = checkpoint.read_header(res["checkpoint"])[0]["lr_segments"]
    assert segments == [[0, 3e-4, 8], [4, pytest.approx(1.5e-4), 12]]


def test_lr_segments_anneal_on_from_the_current_rate():
    config = make_config("fast", **dict(PPO_ONLY, anneal_lr=True), total_steps=4 * CHUNK, anneal_restart=True)
    # a checkpoint after chunk 1 of a 2-chunk run: its rate fell linearly from 3e-4 to 0 over 8 optimiser steps,
    # so at count 4 it is 1.5e-4; the extension to 4 chunks (16 steps) anneals 1.5e-4 -> 0 over counts 4..16
    meta = {"chunk": 1, "config": make_config("fast", **dict(PPO_ONLY, anneal_lr=True), total_steps=2 * CHUNK).__dict__,
            "lr_segments": [[0, 3e-4, 8]]}
    segments = lr_segments(config, meta)
    assert segments == ((0, 3e-4, 8), (4, 1.5e-4, 16))
    schedule = learning_rate(segments, 3e-4)
    assert float(schedule(0)) == pytest.approx(3e-4)
    assert float(schedule(4)) == pytest.approx(1.5e-4)
    assert float(schedule(10)) == pytest.approx(1.5e-4 * (1 - 6 / 12))
    assert float(schedule(16)) == pytest.approx(0.0)
    # one segment is optax's own linear decay, bit for bit
    assert float(learning_rate(((0, 3e-4, 8),), 3e-4)(3)) == float(optax.linear_schedule(3e-4, 0.0, 8)(3))
    assert learning_rate((), 3e-4) == 3e-4


def _start_run(out, values, total, resume=False):
    command = [sys.executable, "-m", "packhunt", "train", "--out", str(out), *_args(values, total)]
    return subprocess.Popen(command + (["--resume"] if resume else []), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))


def _wait_for_line(proc, prefix, timeout=240):
    """The lines of ``proc``'s stdout up to the first that starts with ``prefix``."""
    lines, deadline = [], time.time() + timeout
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if line.startswith(prefix):
            return lines
    raise AssertionError(f"no line {prefix!r}: {lines} {proc.stderr.read() if proc.poll() is not None else ''}")


@pytest.mark.slow
def test_ctrl_c_stops_at_the_chunk_with_a_checkpoint_and_exit_130(tmp_path):
    out = tmp_path / "run"
    proc = _start_run(out, PPO_ONLY, 40 * CHUNK)
    lines = _wait_for_line(proc, "PPO chunk 1/40")
    assert lines[0].startswith(f"train: {40 * CHUNK:,} env-steps in all")  # the plan, up front
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "Ctrl-C: stopping after the current PPO chunk" in stderr
    final = stdout.strip().splitlines()[-1]
    newest = checkpoint.list_checkpoints(out)[0]
    chunks = int(checkpoint.read_header(newest)[0]["chunk"])
    assert final.startswith(f"interrupted after PPO chunk {chunks} of 40")
    assert f"saved {newest}; resume with: packhunt train --out {out}" in final and final.endswith("--resume")
    # every chunk run said one plain line, in order (stdout is a pipe, not a terminal)
    said = [line.split(":")[0] for line in lines + stdout.splitlines() if line.startswith("PPO chunk")]
    assert said == [f"PPO chunk {i}/40" for i in range(1, chunks + 1)]


@pytest.mark.slow
def test_second_ctrl_c_quits_at_once_and_a_warm_start_says_it_restarts(tmp_path):
    out = tmp_path / "run"
    proc = _start_run(out, dict(WARM, clone_rounds=200), CHUNK)
    _wait_for_line(proc, "warm start round 1/200")
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    assert re.fullmatch(r"interrupted during the warm start after [\d,]+ env-steps: no checkpoint written \(the warm "
                        r"start restarts on resume\); resume with: .* --resume", stdout.strip().splitlines()[-1])
    assert checkpoint.list_checkpoints(out) == []
    # PPO under way, in chunks of a few seconds; two presses: the second quits inside the chunk, writes nothing
    # and names the last checkpoint
    long_chunks = dict(PPO_ONLY, num_envs=256, rollout_len=64, updates_per_chunk=8)
    proc = _start_run(tmp_path / "ppo", long_chunks, 40 * 256 * 64 * 8)
    _wait_for_line(proc, "PPO chunk 1/")
    out = tmp_path / "ppo"
    on_disk = sorted(p.name for p in out.iterdir())
    proc.send_signal(signal.SIGINT)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr
    newest = checkpoint.list_checkpoints(out)[0]
    assert f"Ctrl-C again: quit without writing; the last checkpoint on disk is {newest}" in stderr
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".ckpt-")) == on_disk


@pytest.mark.slow
def test_tensorboard_after_a_kill_and_resume_holds_every_step_once(tmp_path):
    event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    config = make_config("fast", **WARM, total_steps=3 * CHUNK)
    out = tmp_path / "run"
    train(config, out, progress=False)
    # a kill before the last checkpoint was written: the resume goes on from the one before and redoes chunk 2
    checkpoint.list_checkpoints(out)[0].unlink()
    res = train(config, out, resume=True, progress=False)
    files = list((out / "tb").glob("events.*"))
    assert len(files) == 1
    events = event_accumulator.EventAccumulator(str(out / "tb"))
    events.Reload()
    steps = [e.step for e in events.Scalars("seed0/eval_success")]
    # the warm start's 2 rounds (64, 128 env-steps) and 3 PPO chunks, once each, on one axis
    assert steps == [64, 128, 128 + CHUNK, 128 + 2 * CHUNK, 128 + 3 * CHUNK]
    assert steps == [int(float(r["env_steps"])) for r in res["rows"]]
    for tag in events.Tags()["scalars"]:
        tag_steps = [e.step for e in events.Scalars(tag)]
        assert len(tag_steps) == len(set(tag_steps)), tag


def test_plan_line_counts_the_warm_start_on_top():
    # --total-steps 200000 of the fast preset with 1 update a chunk: 200,000 // (512 envs x 32 steps = 16,384) = 12
    # updates, 12 chunks, 196,608 PPO env-steps; the warm start's 12 rounds x 512 envs x 128 steps = 786,432 on top
    config = make_config("fast", total_steps=200_000, updates_per_chunk=1)
    line = plan_line(config, 0, True)
    assert line.startswith(f"train: {786_432 + 196_608:,} env-steps in all; warm start 786,432 (12 DAgger rounds x 512 "
                           "envs x 128 steps)")
    assert "PPO 196,608 (12 chunks x 1 updates x 16,384 steps; total_steps 200,000 rounded up to whole chunks)" in line
    assert plan_line(config, 3, False).endswith("resuming at chunk 3 of 12")


def test_a_progress_line_shows_the_curriculums_level():
    from packhunt.train.progress import RunProgress

    lines = []
    progress = RunProgress("lines", say=lines.append)
    progress.start_ppo(4, 0)
    row = dict(success_rate=1.0, episodes=10, eval_success=float("nan"), curriculum_level=0.2)
    progress.ppo_chunk(0, 1000, 50.0, [row])
    progress.ppo_chunk(1, 2000, 50.0, [dict(row, curriculum_level=float("nan"))])  # no curriculum: no level
    assert "success 100% at the curriculum's a_max 0.20, ETA" in lines[0]
    assert "success 100%, ETA" in lines[1]
