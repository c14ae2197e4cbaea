"""The one validator (packhunt.fields): every field of every configuration carries its Rule, and a Rule checks numpy
arrays element by element, as an EnvParams field swept as an array is checked."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys

import numpy as np
import pytest

from packhunt.choices import ConfigError
from packhunt.fields import RULE, FieldError, Rule, check, check_flag, rules
from packhunt.param_fields import EnvConfig, EnvParamFields
from packhunt.params import EnvParams


def _without_rule(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if RULE not in f.metadata]


def test_every_field_of_every_config_has_a_rule():
    from packhunt.frontends.sweep import TABLES
    from packhunt.train.config import GROUPS, TrainConfig

    for cls in (EnvParams, EnvParamFields, EnvConfig, *GROUPS.values()):
        assert _without_rule(cls) == [], cls.__name__
    assert _without_rule(TrainConfig) == list(GROUPS)  # the groups are tables of fields with rules, not values
    for table, cls in TABLES.items():
        if cls is None:  # [train] and [env]: TrainConfig's and EnvParams' fields, each read by its own rule
            assert table in ("train", "env")
            continue
        # a table's dataclass may hold the other tables and where it was read from; every key has its rule
        assert set(_without_rule(cls)) <= set(TABLES) | {"source"}, table
        assert set(rules(cls)).isdisjoint(TABLES), table


def test_envparams_is_its_fields_as_traced_leaves():
    import jax

    assert [f.name for f in dataclasses.fields(EnvParams)] == [f.name for f in dataclasses.fields(EnvParamFields)]
    assert all(f.metadata.get("pytree_node", True) for f in dataclasses.fields(EnvParams))
    assert len(jax.tree_util.tree_leaves(EnvParams())) == len(dataclasses.fields(EnvParams))
    assert dataclasses.asdict(EnvParams()) == dataclasses.asdict(EnvParamFields())


def test_an_array_rule_checks_every_element():
    rule = Rule(float, gt=0, lt=1, array=True, finite=True, terse=True)
    assert check(rule, "x", np.array([[0.2, 0.5], [0.7, 0.9]])) is not None
    for bad, shown in ((np.array([0.45, -0.6]), "[0.45, -0.6]"), (np.float32(1.5), "1.5"), (0, "0.0"), ([0.5, 1.0], "[0.5, 1.0]")):
        with pytest.raises(FieldError, match="^" + re.escape(f"x = {shown} is out of range; allowed: > 0 and < 1") + "$"):
            check(rule, "x", bad)
    with pytest.raises(ConfigError, match=r"^x = \[0.5, nan\] is not a finite number; allowed: > 0 and < 1$"):
        check(rule, "x", np.array([0.5, np.nan]))
    with pytest.raises(ConfigError, match="^x = 'a' is not a number"):
        check(rule, "x", "a")
    assert Rule(float, array=True, finite=True, terse=True).describe() == "finite"


def test_numpy_scalars_count_as_their_kind_and_are_stored_as_python_values():
    for rule, value, stored in ((Rule(int, ge=1), np.int64(3), 3), (Rule(bool), np.bool_(True), True),
                                (Rule(float, gt=0), np.float32(0.5), 0.5)):
        assert check(rule, "x", value) == stored and type(check(rule, "x", value)) is type(stored)
    for rule, value in ((Rule(int), np.bool_(True)), (Rule(int), True), (Rule(float), np.bool_(False)), (Rule(bool), 1)):
        with pytest.raises(FieldError, match="is out of range"):
            check(rule, "x", value)


def test_a_flag_is_checked_by_its_rule():
    rule = Rule(int, ge=1, terse=True)
    assert check_flag(rule, "--episodes", 3) == 3 and check_flag(rule, "--episodes", None) is None
    with pytest.raises(ConfigError, match=r"^--episodes 0 is out of range; allowed: >= 1$"):
        check_flag(rule, "--episodes", 0)
    assert Rule(float, ge=0, lt=1).describe() == "a number >= 0 and < 1"


def test_the_fields_of_the_world_load_no_jax():
    code = ("import sys, packhunt.param_fields as f, packhunt.fields; f.EnvConfig().validate(); "
            "print(sorted(m for m in ('jax', 'numpy', 'flax') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
