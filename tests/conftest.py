import os
import shutil
import subprocess
import sys
import tempfile

import pytest

# The viewer's browser tests (tests/browser) run in `make test-viewer` alone, which sets PACKHUNT_BROWSER_TESTS=1: they
# need Debian's chromium and Playwright, so `make test`, `make test-all` and CI do not collect them (as
# tests/test_clients.py needs .venv-clients). One conftest.py for the whole tree, so that `from conftest import ...`
# always finds this one.
collect_ignore_glob = [] if os.environ.get("PACKHUNT_BROWSER_TESTS") == "1" else ["browser/test_*.py"]

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1")
# One persistent compilation cache for the whole session, made by the first process that loads this file (pytest's
# controller, before it starts the xdist workers, which inherit it): a program compiled in one test or worker is
# loaded by the others. Many tests train or evaluate the same tiny shapes; the cache changes no result.
_OWN_CACHE = None
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _OWN_CACHE = os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="packhunt-test-jax-cache-")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")


def pytest_unconfigure(config):
    if _OWN_CACHE is not None and not hasattr(config, "workerinput"):  # the process that made it removes it
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


# The longest tests go first, so that the two workers do not wait on one of them at the end.
SLOW_FIRST = ("test_kill_and_resume_is_bit_identical", "test_ray_backend_equals_local", "test_report_on_a_tiny_grid",
              "test_best_checkpoint_holds_each_seeds_best_policy", "test_tiny_run_end_to_end_no_recompilation",
              "test_enemy_acceleration_spread_over_the_envs", "test_dagger_warm_start_learns_to_intercept",
              "test_local_backend_writes_each_run_folder", "test_direct_training_on_a_swarm_without_grouping",
              "test_your_runs_beside_the_paper", "test_second_ctrl_c_quits_at_once", "test_ctrl_c_stops_at_the_chunk",
              "test_extending_a_run_is_bit_identical")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: next((r for name, r in rank.items() if item.name.startswith(name)), len(rank)))


@pytest.fixture
def rerun_without_fma():
    """``rerun(test_file, flag, select, marks="") -> (returncode, output)``: pytest on ``select`` (a ``-k`` expression)
    of ``test_file`` in a process whose XLA emits no fused multiply-add (``--xla_cpu_max_isa=AVX``), with the env
    variable ``flag`` set to 1 so the file knows it is the inner run. FMA contraction depends on the fusion an
    expression lands in, so two programs computing the same float agree bit for bit only without it."""

    def rerun(test_file, flag: str, select: str, marks: str = "", timeout: int = 1200):
        env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
        env.update({flag: "1", "XLA_FLAGS": "--xla_cpu_max_isa=AVX", "JAX_PLATFORMS": "cpu"})
        command = [sys.executable, "-m", "pytest", "-o", "addopts=", "-q", "-p", "no:cacheprovider", "-k", select]
        run = subprocess.run(command + (["-m", marks] if marks else []) + [str(test_file)], env=env,
                             capture_output=True, text=True, timeout=timeout)
        return run.returncode, run.stdout[-3000:] + run.stderr[-3000:]

    return rerun


# -- helpers shared by the test modules (``from conftest import ...``) --------------------------------------------
# A tiny run: 8 envs x 16 steps an update, 2 updates a chunk, 3 chunks (768 env-steps), 16-unit networks;
# two tiny DAgger rounds of the formation teacher, one warm-up chunk, two of PPO; 8 greedy held-out episodes after each.
TINY = dict(num_envs=8, rollout_len=16, hidden=16, num_minibatches=2, num_epochs=2, updates_per_chunk=2,
            total_steps=768, checkpoint_every=1, clone_rounds=2, clone_rollout=8, clone_steps=5, clone_batch=64,
            clone_buffer_rounds=2, clone_beta_rounds=1, warmup_chunks=1, eval_episodes=8)
# A group of 4 placed by hand: the base, four UAVs in a slanted line moving, the enemy 34-40 m ahead moving back.
GROUP_LAYOUT = dict(base=[10.0, 50.0], uav_pos=[[30.0, 40.0], [32.0, 46.0], [34.0, 52.0], [36.0, 58.0]],
                    uav_vel=[[0.5, 0.1], [0.4, -0.2], [0.3, 0.0], [0.6, 0.2]],
                    enemy_pos=[70.0, 50.0], enemy_vel=[-1.0, 0.3])


def run(capsys, *argv):
    """``(exit code, stdout, stderr)`` of ``packhunt ARGV`` run in-process (argparse's exits included)."""
    from packhunt.frontends.cli import main

    try:
        rc = main(list(argv))
    except SystemExit as exit_:
        rc = exit_.code
    out, err = capsys.readouterr()
    return rc, out, err
