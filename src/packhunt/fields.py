"""Dataclass fields that say how an input table fills them, and how one value becomes a field's type: the one
validator of every configuration's fields (the world's :class:`~packhunt.params.EnvParams` and ``EnvConfig``, the
training groups, the sweep file's tables, the report's, the CLI's flags).

A field made with :func:`field` carries a :class:`Rule` in its metadata: the key a table spells it with (and
the other spellings still read, e.g. old names), its kind, its range or choices, the text of what it allows,
and whether it holds a list. :func:`check` checks one value against a rule (an array rule: every element of a
number or an array of numbers, as a swept ``EnvParams`` field is), :func:`check_all` every rule field of a
dataclass, :func:`store_checked_fields` sets them to what their rules store (a config's ``__post_init__``), and
:func:`check_flag` a command-line flag's value. :func:`coerce_rule` turns one value, a command-line string or a typed
(TOML) value, into its rule's kind and checks it: the training parameters' ``--param NAME=VALUE`` (by the rule
:func:`packhunt.train.config.parameter_rule` finds) and a sweep's ``[train]`` table both go through it.
:func:`read_tables` fills such dataclasses from a parsed TOML document, checking its tables, unknown keys (naming the
table a misplaced key belongs in), kinds, ranges, empty lists and repeated values; :func:`to_table` writes a
dataclass back as its table; :func:`field_docs` reads the docstring under each field.

Plain Python: it imports only :mod:`packhunt.choices` (for ``ConfigError``), and numpy only to check an array rule's
value. Its errors are :class:`FieldError`, a ``ConfigError`` without the file's name; a caller that reads a file
re-raises them saying where the value came from.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import numbers
import os
import tempfile
import textwrap
from pathlib import Path
from typing import Any, Callable

from packhunt.choices import ConfigError

RULE = "packhunt.rule"
"""the metadata key of a field's :class:`Rule`."""
KIND_TEXT = {bool: ("true or false", "true or false"), int: ("an integer", "integers"), float: ("a number", "numbers"),
             str: ("a string", "strings"), dict: ("a table", "tables")}
"""how messages name a kind: (one value, a list of them)."""
TRUE_TEXT = ("1", "true", "yes", "on")
FALSE_TEXT = ("0", "false", "no", "off")


class FieldError(ConfigError):
    """A table, key or value outside what its dataclass field allows (the message names the key)."""


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a table may hold under one field's key."""

    kind: type | None
    """bool, int, float, str or dict (an int counts as a float; a bool as neither; numpy's scalars as Python's);
    None: whatever ``check`` takes."""
    key: str | None = None
    """the key in the table (None: the field's name)."""
    aliases: tuple[str, ...] = ()
    """other keys read as this one (old names); a table may give only one of them."""
    choices: tuple | None = None
    """the allowed values, if only these."""
    ge: float | None = None
    """values >= ge."""
    gt: float | None = None
    """values > gt."""
    le: float | None = None
    """values <= le."""
    lt: float | None = None
    """values < lt."""
    check: Callable[[Any], bool] | None = None
    """a further condition on a value of the kind."""
    convert: Callable[[Any], Any] | None = None
    """the stored value of an accepted one (default: the value as its kind, e.g. float() for a float)."""
    allowed: str | None = None
    """what messages say is allowed (default: from the kind, range and choices)."""
    many: bool = False
    """a non-empty list of distinct values, stored as a tuple."""
    bare: bool = True
    """with ``many``: a bare value counts as a list of one."""
    size: int | None = None
    """with ``many``: exactly this many values, which may repeat (e.g. a pair); None: any number, distinct."""
    off: bool = False
    """None is allowed and means off; the old spellings of off, 0 and '' (and ``none`` in a command line's text),
    read as None."""
    array: bool = False
    """a number or an array of numbers of any shape (an EnvParams field swept as an array): read as float64, every
    element within the bounds, the value shown as read (``0.0``, ``[0.45, -0.6]``) and kept as given."""
    finite: bool = False
    """NaN and the infinities refused (``is not a finite number``)."""
    terse: bool = False
    """messages give the bounds alone (``> 0``, ``>= 0 and < 1``; ``finite`` for a finite rule without bounds), as the
    world's fields and the CLI's flags say them, not the kind's words (``a number > 0``)."""

    def accepts(self, value) -> bool:
        """Whether one value (one item of a list) is of the kind and within the range, choices and check."""
        if self.off and value is None:
            return True
        if self.kind is not None and not _is_kind(value, self.kind):
            return False
        if self.choices is not None and value not in self.choices:
            return False
        for bound, ok in ((self.ge, lambda b: value >= b), (self.gt, lambda b: value > b),
                          (self.le, lambda b: value <= b), (self.lt, lambda b: value < b)):
            if bound is not None and not ok(bound):
                return False
        return self.check is None or bool(self.check(value))

    def stored(self, value):
        """The value kept for an accepted one."""
        if self.convert is not None:
            return self.convert(value)
        return self.kind(value) if self.kind in (bool, int, float) else value

    def describe(self) -> str:
        """What is allowed, e.g. ``an integer from 0 to 100``, ``numbers > 0``, ``'bio' or 'original'``, ``>= 0 and
        < 1`` (terse)."""
        if self.off:
            return "none (off) or " + dataclasses.replace(self, off=False).describe()
        if self.allowed is not None:
            return self.allowed
        if self.choices is not None:
            return one_of(self.choices)
        words = KIND_TEXT.get(self.kind, ("a value", "values"))[1 if self.many else 0]
        limits = [f"{op} {_number(b)}" for op, b in ((">=", self.ge), (">", self.gt), ("<=", self.le), ("<", self.lt))
                  if b is not None]
        if self.terse:
            return " and ".join(limits) or ("finite" if self.finite else words)
        if self.ge is not None and self.le is not None:
            return f"{words} from {_number(self.ge)} to {_number(self.le)}"
        return " ".join([words, " and ".join(limits)]) if limits else words


def one_of(choices) -> str:
    """``'a'``, ``'a' or 'b'``, ``'a', 'b' or 'c'``: the allowed values in a message."""
    words = [repr(c) for c in choices]
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def field(default, kind: type | None, **rule) -> Any:
    """A dataclass field read from a table by :class:`Rule` ``(kind, **rule)``; a dict field is left out of
    the dataclass's hash."""
    return dataclasses.field(default=default, hash=False if kind is dict else None,
                             metadata={RULE: Rule(kind, **rule)})


def rules(cls) -> dict[str, tuple[dataclasses.Field, Rule]]:
    """``{key: (field, rule)}`` of the fields of ``cls`` that carry a rule, in field order."""
    out = {}
    for f in dataclasses.fields(cls):
        rule = f.metadata.get(RULE)
        if rule is not None:
            out[rule.key or f.name] = (f, rule)
    return out


def keys(cls) -> tuple[str, ...]:
    """Every key a table of ``cls`` may hold: the primary keys, then their aliases."""
    primary = tuple(rules(cls))
    return primary + tuple(a for _, rule in rules(cls).values() for a in rule.aliases)


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of the dataclass ``cls`` and of the dataclasses it is built on, for ``--help``
    and error messages."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if "__dataclass_fields__" in vars(klass):
            docs.update(_own_field_docs(klass))
    return docs


def _own_field_docs(cls: type) -> dict[str, str]:
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr):
            value = getattr(nxt, "value", None)
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                docs[node.target.id] = value.value  # type: ignore[attr-defined]
    return docs


# --------------------------------------------------------------------------------------------- one value


def is_off(value) -> bool:
    """Whether ``value`` spells off: None, ``''``, ``'none'`` or a number 0 (not False)."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "none")):
        return True
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0


def check(rule: Rule, name: str, value):
    """``value`` of the key ``name`` (e.g. ``eval.accels``) checked against ``rule``; returns what is stored
    (None for an off value of a rule that allows off; an array rule's value as given)."""
    if rule.off and is_off(value):
        return None
    if rule.array:
        return _check_array(rule, name, value)
    if rule.many and isinstance(value, tuple):
        value = list(value)
    if not rule.many:
        if not rule.accepts(value):
            raise FieldError(f"{name} = {value!r} is out of range; allowed: {rule.describe()}")
        return rule.stored(value)
    if isinstance(value, list):
        items = value
    elif rule.bare:
        items = [value]
    else:
        raise FieldError(f"{name} = {value!r} is out of range; allowed: a list of {rule.describe()}")
    if not items:
        raise FieldError(f"{name} = [] is empty; allowed: a list of {rule.describe()}")
    if rule.size is not None and len(items) != rule.size:
        raise FieldError(f"{name} = {value!r} is out of range; allowed: {rule.describe()}")
    for i, item in enumerate(items):
        if not rule.accepts(item):
            raise FieldError(f"{name}[{i}] = {item!r} is out of range; allowed: {rule.describe()}")
    stored = [rule.stored(item) for item in items]
    if rule.size is not None:
        return tuple(stored)
    seen = set()
    for item in stored:
        if item in seen:
            raise FieldError(f"{name} holds {item!r} twice; allowed: distinct values")
        seen.add(item)
    return tuple(stored)


def _check_array(rule: Rule, name: str, value):
    """An array rule's value (a number, or an array of numbers of any shape), every element checked."""
    if isinstance(value, numbers.Real):  # one number (numpy's scalars too): no array to read
        shown = float(value)
        extremes = [shown]
    else:
        import numpy as np  # only where a value is an array, which numpy (or jax) made

        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise FieldError(f"{name} = {value!r} is not a number; allowed: {rule.describe()}") from None
        shown = arr.item() if arr.size == 1 else arr.tolist()
        extremes = [float(arr.min()), float(arr.max())] if arr.size else []  # NaN, if any, in both
    if rule.finite and not all(math.isfinite(x) for x in extremes):
        raise FieldError(f"{name} = {shown} is not a finite number; allowed: {rule.describe()}")
    # the bounds hold for every element if they hold for the smallest and the largest
    if not all(rule.accepts(x) for x in extremes):
        raise FieldError(f"{name} = {shown} is out of range; allowed: {rule.describe()}")
    return value


def check_flag(rule: Rule, flag: str, value):
    """A command-line flag's ``value`` checked against ``rule`` and returned (None, a flag not given, passes);
    :class:`FieldError` ``FLAG VALUE is out of range; allowed: ...`` otherwise (e.g. ``--episodes 0``)."""
    if value is not None and not rule.accepts(value):
        raise FieldError(f"{flag} {value} is out of range; allowed: {rule.describe()}")
    return value


def check_output(flag: str, path, folder: bool = False):
    """An output path checked before any work, and returned (None, a flag not given, passes): a file's path must not
    be a folder, and its folder (``folder``: the path itself) must be one that exists or can be made, by this user;
    :class:`FieldError` naming ``flag`` otherwise. Nothing is left: the test writes a probe file and removes it."""
    if path is None:
        return path
    target = Path(path)
    if not folder and target.is_dir():
        raise FieldError(f"{flag} {path}: is a folder; allowed: a file's path")
    if folder and target.exists() and not target.is_dir():
        raise FieldError(f"{flag} {path}: is a file; allowed: a folder, or a path where one can be made")
    existing = target if folder else target.parent
    existing = existing if str(existing) else Path(".")
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise FieldError(f"{flag} {path}: {existing} is a file, so no folder can be made there")
    try:  # a probe file, removed at once: os.access says yes to root, also where nothing can be written
        handle, probe = tempfile.mkstemp(prefix=".packhunt-probe-", dir=existing)
        os.close(handle)
        os.unlink(probe)
    except OSError as err:
        raise FieldError(f"{flag} {path}: nothing can be written in {existing} ({err.strerror or err})") from None
    return path


def coerce_rule(rule: Rule, value, name: str, *, text: bool = False):
    """``value`` for a field of ``rule``, checked (:func:`check`): with ``text`` a command-line string, parsed first
    (``1e5`` is an int, ``yes``/``off`` a bool, ``none`` is off where the rule allows off; a list is comma-separated,
    e.g. ``0.45,0.75``); without, a typed (TOML) value: an int counts as a float, nothing else converts (``'0.1'`` is
    no number)."""
    if text:
        raw = str(value).strip()
        if rule.off and is_off(raw):
            return None
        kind = rule.kind or float
        try:
            value = [_parse(x.strip(), kind) for x in raw.split(",")] if rule.many else _parse(raw, kind)
        except ValueError:
            raise FieldError(f"{name} = {raw!r} is not a valid {kind.__name__}" + (" list" if rule.many else "")) from None
    elif rule.many and isinstance(value, str) and not (rule.off and is_off(value)):  # a list written as text, e.g. an old config's "0.45,0.75"
        try:
            value = [float(x) for x in value.split(",")]
        except ValueError:
            raise FieldError(f"{name} = {value!r} is out of range; allowed: {rule.describe()}") from None
    return check(rule, name, value)


def check_all(obj, prefix: str = "") -> None:
    """Every rule field of the dataclass ``obj`` checked against its rule (:class:`FieldError` naming
    ``prefix + name``); the one range check of a config."""
    for key, (f, rule) in rules(type(obj)).items():
        value = getattr(obj, f.name)
        if rule.many and isinstance(value, tuple):
            value = list(value)
        check(rule, prefix + key, value)


def store_checked_fields(obj, prefix: str = "") -> None:
    """Every rule field of the frozen dataclass ``obj`` checked (:func:`coerce_rule`, a typed value; :class:`FieldError`
    naming ``prefix + key``) and set to what its rule stores: an old spelling of off as None, a list as a tuple, an
    int as a float where the kind is float. What a config's ``__post_init__`` does."""
    for key, (f, rule) in rules(type(obj)).items():
        object.__setattr__(obj, f.name, coerce_rule(rule, getattr(obj, f.name), prefix + key))


def _parse(text: str, kind: type):
    if kind is bool:
        if text.lower() in TRUE_TEXT:
            return True
        if text.lower() in FALSE_TEXT:
            return False
        raise ValueError(text)
    if kind is int:
        return int(float(text)) if float(text).is_integer() else int(text)
    return kind(text)


def _is_kind(value, kind: type) -> bool:
    if kind is bool:
        return isinstance(value, bool) or _is_numpy_bool(value)
    if isinstance(value, bool) or _is_numpy_bool(value):
        return False
    if kind is float:
        return isinstance(value, numbers.Real)  # numpy's floats and ints too
    if kind is int:
        return isinstance(value, numbers.Integral)  # numpy's ints too
    return isinstance(value, kind)


def _is_numpy_bool(value) -> bool:
    dtype = getattr(value, "dtype", None)
    return dtype is not None and dtype.kind == "b" and getattr(value, "ndim", None) == 0


def _number(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


# --------------------------------------------------------------------------------------------- tables


def read_tables(data: dict, schema: dict[str, type | None], required: dict[str, str] | None = None) -> dict[str, dict]:
    """The tables of a parsed TOML document, each checked against its dataclass in ``schema`` (None: a table
    whose keys the caller checks; returned as it is). Returns ``{table: {field name: value}}`` (absent keys
    absent: the dataclass's defaults) for every table of ``schema``; ``required`` maps tables that must be
    there to why (the message's end)."""
    names = ", ".join(f"[{t}]" for t in schema)
    for table, value in data.items():
        if not isinstance(value, dict):
            raise FieldError(f"{table} = {value!r} stands outside any table; allowed tables: {names}")
        if table not in schema:
            raise FieldError(f"[{table}] is not known; allowed tables: {names}")
    for table, why in (required or {}).items():
        if table not in data:
            raise FieldError(f"[{table}] is missing; {why}")
    for table, cls in schema.items():
        if cls is not None:
            _check_keys(table, data.get(table, {}), schema)
    return {table: read_table(cls, table, data.get(table, {})) if cls is not None else dict(data.get(table, {}))
            for table, cls in schema.items()}


def read_table(cls, table: str, values: dict) -> dict[str, Any]:
    """``{field name: value}`` of the keys of one table of ``cls`` (its keys known: see :func:`read_tables`)."""
    out = {}
    for key, (f, rule) in rules(cls).items():
        given = [k for k in (key, *rule.aliases) if k in values]
        if len(given) > 1:
            raise FieldError(f"{table}.{given[0]} and {table}.{given[1]} are one key; give one of them")
        if not given:
            continue
        value = values[given[0]]
        if value is None and f.default is None:  # a to_table() dict read back: the default None
            out[f.name] = None
        else:
            out[f.name] = check(rule, f"{table}.{given[0]}", value)
    return out


def _check_keys(table: str, values: dict, schema: dict[str, type | None]) -> None:
    allowed = keys(schema[table])
    for key in values:
        if key in allowed:
            continue
        hint = ""
        for other, cls in schema.items():
            if cls is not None and other != table and key in keys(cls):
                hint = f" ({key} belongs in [{other}])"
        raise FieldError(f"{table}.{key} is not known; allowed: {', '.join(rules(schema[table]))}{hint}")


def to_table(obj) -> dict[str, Any]:
    """The table of a dataclass's rule fields under their primary keys, tuples as lists (JSON/TOML values)."""
    return {key: _plain(getattr(obj, f.name)) for key, (f, _) in rules(type(obj)).items()}


def _plain(value):
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value
