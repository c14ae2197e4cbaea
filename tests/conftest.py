import os
import shutil
import tempfile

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
              "test_local_backend_writes_each_run_folder", "test_direct_training_on_a_swarm_without_grouping")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: next((r for name, r in rank.items() if item.name.startswith(name)), len(rank)))
