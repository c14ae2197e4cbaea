"""Twenty wrong invocations of ``packhunt``, as a newcomer types them: each one exits 2 with one line that names its
flag (or command), before any work (nothing on stdout, nothing written), and no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (argv after packhunt, what the error line must name)
WRONG = [
    (["train", "--resume", "--out", "runs/doesnotexist"], "--resume: runs/doesnotexist holds no checkpoint"),
    (["simulate", "--plot", "README.md/x.png"], "--plot README.md/x.png: README.md is a file"),
    (["simulate", "--html", "src"], "--html src: is a folder"),
    (["simulate", "--animate", "README.md/a.gif"], "--animate README.md/a.gif"),
    (["simulate", "--trajectory", "README.md/t.npz"], "--trajectory README.md/t.npz"),
    (["eval", "--policy", "formation", "--out", "README.md/x"], "--out README.md/x"),
    (["eval", "--policy", "formation", "--html", "README.md/e.html"], "--html README.md/e.html"),
    (["train", "--out", "README.md/x"], "--out README.md/x"),
    (["export", "--checkpoint", "checkpoints/bio", "--out", "README.md/p.onnx"], "--out README.md/p.onnx"),
    (["reproduce", "--out", "README.md/r"], "--out README.md/r"),
    (["simulate", "--enemy-acel", "3"], "--enemy-acel: did you mean --enemy-accel?"),
    (["eval", "--policy", "formation", "--enemy-accel", "0.9:0.45:0.05"], "STOP >= START"),
    (["simulat"], "invalid choice: 'simulat'"),
    (["eval", "--policy", "formation", "--episodes", "0"], "--episodes"),
    (["reproduce", "--quick", "--episodes", "0"], "--episodes 0 is out of range"),
    (["train", "--out", "runs/x", "--total-steps", "0"], "total_steps"),
    (["eval", "--checkpoint", "no/such/run"], "no/such/run"),
    (["simulate", "--steps", "0"], "--steps 0 is out of range"),
    (["eval", "--policy", "nosuch"], "nosuch"),
    (["train", "--out", "runs/x", "--param", "ppo.lr=-1"], "lr"),
]


@pytest.mark.parametrize("argv, needle", WRONG, ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_a_wrong_invocation_is_refused_at_once_naming_its_flag(argv, needle, tmp_path):
    for name in ("README.md", "src", "checkpoints"):
        (tmp_path / name).symlink_to(ROOT / name)
    proc = subprocess.run([sys.executable, "-m", "packhunt.frontends.cli", *argv], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and needle in proc.stderr, proc.stderr
    assert proc.stdout == ""  # no progress, no summary: refused before any work
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "checkpoints", "src"]  # nothing written


def test_twenty_of_them():
    assert len(WRONG) == 20 and len({tuple(a) for a, _ in WRONG}) == 20
