"""The one reader of ``--param NAME=VALUE`` items and of ``LOW:HIGH`` ranges (packhunt.assignments): what it reads,
the one-line errors naming the flag or the field, and that it loads no jax."""

import subprocess
import sys

import pytest

from packhunt.assignments import parse_assignments, parse_range
from packhunt.params import ConfigError


def test_assignments_are_read_in_order_stripped_the_last_winning():
    assert parse_assignments(None) == {} and parse_assignments([]) == {}
    got = parse_assignments(["lambda_p=0.25", " dt = 0.1 ", "env.weight_dis=2", "curriculum.start=", "lambda_p=0.3",
                             "name=a=b"])
    assert got == {"lambda_p": "0.3", "dt": "0.1", "env.weight_dis": "2", "curriculum.start": "", "name": "a=b"}
    assert list(got) == ["lambda_p", "dt", "env.weight_dis", "curriculum.start", "name"]


@pytest.mark.parametrize("item", ["lambda_p", "=0.25", " =1", ""])
def test_a_malformed_assignment_names_the_flag(item):
    with pytest.raises(ConfigError) as err:
        parse_assignments(["dt=0.1", item])
    assert str(err.value) == f"--param {item!r} is malformed; expected NAME=VALUE, e.g. lambda_p=0.25"
    with pytest.raises(ConfigError, match="^--set "):
        parse_assignments([item], flag="--set")


@pytest.mark.parametrize("text,expected", [("0.45:1.0", (0.45, 1.0)), (" 0.45 : 1 ", (0.45, 1.0)),
                                           ("0.6:0.6", (0.6, 0.6)), ("-1:2e-1", (-1.0, 0.2))])
def test_a_range_is_two_numbers_low_first(text, expected):
    low, high = parse_range("enemy_max_accel", text)
    assert (low, high) == expected and type(low) is type(high) is float


@pytest.mark.parametrize("text,needle", [
    ("1.0:0.45", "enemy_max_accel = '1.0:0.45' is out of range; allowed: LOW:HIGH, finite numbers with LOW <= HIGH"),
    ("0:inf", "enemy_max_accel = '0:inf' is out of range"),
    ("nan:1", "enemy_max_accel = 'nan:1' is out of range"),
    ("0.45", "enemy_max_accel = '0.45' is malformed; expected LOW:HIGH, two numbers, e.g. 0.45:1.0"),
    ("0.45:1:2", "enemy_max_accel = '0.45:1:2' is malformed"),
    ("a:1", "enemy_max_accel = 'a:1' is malformed"),
    (":1", "enemy_max_accel = ':1' is malformed"),
])
def test_a_bad_range_names_the_field(text, needle):
    with pytest.raises(ConfigError) as err:
        parse_range("enemy_max_accel", text)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_it_loads_no_jax():
    code = "import sys, packhunt.assignments; print(sorted(m for m in ('jax', 'numpy') if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "[]\n"
