import subprocess
import sys

import jax.numpy as jnp
import numpy as np
import pytest

from packhunt.sim.outcome import OUTCOME_NAMES, Outcome, outcome, outcome_name, uavs_in_range

ENEMY = jnp.array([50.0, 50.0])
BASE = jnp.array([10.0, 50.0])


def ring(radius, n=4):
    # n UAVs on a circle of the given radius round the enemy
    ang = jnp.arange(n) * 2 * jnp.pi / n
    return ENEMY + radius * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)


def test_attack_range_is_inclusive():
    # eq. (1) uses <=: four UAVs at 4.999 m count; one pushed to 5.5 m leaves three
    assert int(uavs_in_range(ring(4.999), ENEMY, 5.0)) == 4
    pos = ring(4.999).at[0].set(ENEMY + jnp.array([5.5, 0.0]))
    assert int(uavs_in_range(pos, ENEMY, 5.0)) == 3
    assert int(outcome(pos, ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING


def test_success_needs_four():
    assert int(outcome(ring(3.0), ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.SUCCESS
    assert int(outcome(ring(3.0, 3), ENEMY, BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING


def test_exposure_is_strict_and_loses_to_success():
    far = ring(30.0)
    # enemy exactly 5 m from the base: eq. (2) holds (>=), not exposed
    assert int(outcome(far, BASE + jnp.array([5.0, 0.0]), BASE, 1, 100, 5.0, 5.0)) == Outcome.RUNNING
    assert int(outcome(far, BASE + jnp.array([4.9, 0.0]), BASE, 1, 100, 5.0, 5.0)) == Outcome.EXPOSED
    # both on the same step: success wins
    enemy = BASE + jnp.array([4.9, 0.0])
    around = enemy + ring(2.0) - ENEMY
    assert int(outcome(around, enemy, BASE, 1, 100, 5.0, 5.0)) == Outcome.SUCCESS


def test_timeout_at_max_steps():
    far = ring(30.0)
    assert int(outcome(far, ENEMY, BASE, 99, 100, 5.0, 5.0)) == Outcome.RUNNING
    assert int(outcome(far, ENEMY, BASE, 100, 100, 5.0, 5.0)) == Outcome.TIMEOUT
    # success on the last step is success, not timeout
    assert int(outcome(ring(3.0), ENEMY, BASE, 100, 100, 5.0, 5.0)) == Outcome.SUCCESS


# -- the codes and their names ----------------------------------------------------------------------
def test_outcome_is_one_exported_enum_of_codes_and_names():
    import packhunt

    assert packhunt.Outcome is Outcome and "Outcome" in packhunt.__all__
    assert [(o.name, int(o)) for o in Outcome] == [("RUNNING", 0), ("SUCCESS", 1), ("EXPOSED", 2), ("TIMEOUT", 3)]
    for o in Outcome:
        assert outcome_name(o) == outcome_name(int(o)) == outcome_name(np.int32(o)) == o.name.lower()
        assert OUTCOME_NAMES[int(o)] == o.name.lower() and Outcome(o.name.lower()) is o and Outcome(int(o)) is o
    with pytest.raises(ValueError):
        outcome_name(4)
    with pytest.raises(ValueError):
        Outcome("SUCCESS")  # the names are lower case, as every string of an outcome is


def test_a_code_equals_its_int_and_its_name():
    """The old string compare (PettingZoo's ``infos[a]["outcome"] == "success"``) keeps working; a code hashes as
    its int, so ``OUTCOME_NAMES[code]`` and sets of codes work, and arrays compare element-wise either way round."""
    for o in Outcome:
        others = [p for p in Outcome if p is not o]
        assert o == int(o) and o == o.name.lower() and not o != o.name.lower() and o != "SUCCESS"
        assert all(o != p.name.lower() and not o == p.name.lower() and o != int(p) for p in others)
        assert hash(o) == hash(int(o)) and {o: 1}[int(o)] == 1 and o.name.lower() in (o,)
        assert o == np.int32(o) and np.int32(o) == o and str(o) == str(int(o))
    codes = np.array([0, 1, 2, 3], np.int32)
    np.testing.assert_array_equal(codes == Outcome.EXPOSED, [False, False, True, False])
    np.testing.assert_array_equal(Outcome.EXPOSED == codes, [False, False, True, False])
    np.testing.assert_array_equal(Outcome.EXPOSED != jnp.asarray(codes), [True, True, False, True])


def test_import_packhunt_stays_light():
    """``import packhunt`` (and so ``packhunt.Outcome``) loads neither a wrapper's dependencies nor torch."""
    code = ("import sys, packhunt; packhunt.Outcome; "
            "print(sorted(m for m in ('pettingzoo', 'gymnasium', 'torch', 'stable_baselines3', 'ray') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert result.stdout.strip() == "[]"
