"""Typed TOML tables: one generic reader from a TOML table to a frozen dataclass of settings.

A field's type comes from its annotation (bool, int, float, str, fixed or variadic tuples,
``Dict[str, float]``, nested dataclasses and lists of them); its unit, meaning and choices from
the metadata of ``bimanual.sim.settings.setting``; what else is checked (a number's range, a
required key, distinct entries) from ``key``. So the check of every key and its error message
come from one place, and every message names the file, the key, the expectation and the value::

    scenarios/x.toml: [plant] step_s: expected a positive number, got -1

The scenario's tables are in ``bimanual.study.schema``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import reprlib
import typing
from pathlib import Path
from typing import Any, Dict, Optional

try:
    import tomllib  # noqa: F401  Python >= 3.11 (re-exported to the scenario modules)
except ModuleNotFoundError:  # Python 3.9, 3.10: the same parser as a package
    import tomli as tomllib  # type: ignore  # noqa: F401

from bimanual._core import InvalidArgumentError
from bimanual.systems import INPUT_BOUND
from bimanual.sim.settings import setting

# A number's range: (">", bound) or (">=", bound); no range = any finite number.
POSITIVE = (">", 0)
NONNEGATIVE = (">=", 0)


def at_least(n: int) -> tuple:
    return (">=", n)


def between(low, high) -> tuple:
    """A closed range [low, high]: a bound on a resource, with its reason where it is used."""
    return ("in", low, high)


def _in_domain(x: float, domain) -> bool:
    if not domain:
        return True
    if domain[0] == ">":
        return x > domain[1]
    if domain[0] == ">=":
        return x >= domain[1]
    return domain[1] <= x <= domain[2]


class ScenarioError(InvalidArgumentError):
    """A scenario that cannot be used: the message names the file, the key, the expectation."""


def key(default, unit: str = "", doc: str = "", choices: Optional[tuple] = None, *,
        domain: Optional[tuple] = None, required: bool = False, expected: str = "", unique: bool = False):
    """``setting`` with what the reader checks besides the type: a number's range, a required key,
    distinct list entries, and a phrase for ``expected ...`` where the type's own is not clear."""
    f = setting(default, unit, doc, choices)
    extra = {"domain": domain, "required": required, "expected": expected, "unique": unique}
    meta = {**f.metadata, **{k: v for k, v in extra.items() if v}}
    return dataclasses.field(default=f.default, default_factory=f.default_factory, metadata=meta)


# --- naming keys and values -------------------------------------------------------------------------
def dotted(path: tuple) -> str:
    """``trajectory.waypoints[0]``."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def key_name(path: tuple, table: bool = False) -> str:
    """``[plant.mujoco] weld_solref`` for a key, ``[plant.mujoco]`` for a table, ``name`` at the top."""
    if table or (path and isinstance(path[-1], int)):
        return f"[{dotted(path)}]"
    return f"[{dotted(path[:-1])}] {path[-1]}" if len(path) > 1 else str(path[0])


_repr = reprlib.Repr()
_repr.maxlevel, _repr.maxlist, _repr.maxdict, _repr.maxstring, _repr.maxother = 3, 6, 4, 60, 40


def show(value: Any) -> str:
    """A received value for a message: short, and safe for deeply nested input."""
    return _repr.repr(value)


class Source:
    """The file being read and the overrides applied to it: every error names both."""

    def __init__(self, path, overrides: Optional[dict] = None, domains: Optional[dict] = None,
                 moved: Optional[dict] = None):
        self.path = Path(path)
        self.overrides = dict(overrides or {})  # key path -> the override's text
        self.domains = dict(domains or {})  # "Class.field" -> range, for fields without "domain"
        self.moved = dict(moved or {})  # key path of an earlier layout -> its path now

    def error(self, path: tuple, message: str, table: bool = False, also: tuple = ()) -> ScenarioError:
        def touches(p: tuple, q: tuple) -> bool:  # one path holds the other
            return p[:len(q)] == q or q[:len(p)] == p

        related = [text for q in (path, *also) for p, text in self.overrides.items() if touches(p, q)]
        via = f"override {related[0]!r}: " if related else ""
        return ScenarioError(f"{self.path}: {via}{key_name(path, table)}: {message}")


# --- types of fields --------------------------------------------------------------------------------
def unoptional(hint):
    """X of Optional[X]."""
    if typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return args[0]
    return hint


def is_table(hint) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def domain_of(owner: type, f: dataclasses.Field, domains: Optional[dict] = None):
    """A number field's range: its own ("domain" metadata), else ``domains["Class.field"]``."""
    return f.metadata.get("domain") or (domains or {}).get(f"{owner.__name__}.{f.name}")


def tuple_parts(hint, default):
    """A tuple type's element types: (types, variadic)."""
    if hint is tuple:  # bare ``tuple`` (bimanual.sim.settings): as many numbers as the default
        return (float,) * len(default), False
    args = typing.get_args(hint)
    if len(args) == 2 and args[1] is Ellipsis:
        return (args[0],), True
    return args, False


def _number_phrase(kind, domain, plural=False) -> str:
    word = "integer" if kind is int else "number"
    if domain == POSITIVE:
        return f"positive {word}s" if plural else f"a positive {word}"
    if domain and domain[0] == "in":
        suffix = f" in [{domain[1]:g}, {domain[2]:g}]"
    else:
        suffix = f" {domain[0]} {domain[1]:g}" if domain else ""
    return f"{word}s{suffix}" if plural else f"{'an' if kind is int else 'a'} {word}{suffix}"


def expected(hint, domain=None, default=None, meta=None, where: tuple = ()) -> str:
    """The phrase after ``expected`` for a value of this type."""
    if meta and meta.get("expected"):
        return meta["expected"]
    hint = unoptional(hint)
    if meta and meta.get("choices"):
        if meta.get("or_numbers"):
            return f"one of {list(meta['choices'])} or a list of numbers > 0"
        return f"one of {list(meta['choices'])}"
    if hint is bool:
        return "true or false"
    if hint in (int, float):
        phrase = _number_phrase(hint, domain)
        return phrase + " or inf" if meta and meta.get("allow_inf") else phrase
    if hint is str:
        return "a string"
    if is_table(hint):
        return f"a table [{dotted(where)}]" if where else "a table"
    if typing.get_origin(hint) in (dict, Dict):
        return "a table of name = number"
    if hint is tuple or typing.get_origin(hint) is tuple:
        parts, variadic = tuple_parts(hint, default)
        if variadic and is_table(parts[0]):
            return f"a list of tables [[{dotted(where)}]]"
        if variadic:
            inner = expected(parts[0], domain, None, None)
            return "a list of " + (inner[2:] + "s" if inner.startswith("a ") else inner)
        if all(p in (int, float) for p in parts):
            return f"a list of {len(parts)} {_number_phrase(parts[0], domain, plural=True)}"
        return f"a list of {len(parts)} entries"
    raise TypeError(f"no reader for the type {hint!r}")  # a schema bug, not a user's mistake


class _Mismatch(Exception):
    pass


class _TooLarge(_Mismatch):
    """A finite number above INPUT_BOUND: no physical setting is that large, and the dynamics
    would overflow."""


def _convert(hint, value, domain, default, meta):
    """``value`` as the field's type, or _Mismatch."""
    hint = unoptional(hint)
    if hint is bool:
        if not isinstance(value, bool):
            raise _Mismatch
        return value
    if hint in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Mismatch
        if hint is int and not isinstance(value, int):
            raise _Mismatch
        try:
            x = float(value)
        except OverflowError:
            raise _Mismatch from None
        if x == math.inf and (meta or {}).get("allow_inf") and _in_domain(x, domain):
            return x  # no bound
        if not math.isfinite(x) or not _in_domain(x, domain):
            raise _Mismatch
        if abs(x) > INPUT_BOUND:
            raise _TooLarge
        choices = (meta or {}).get("choices")
        if choices and x not in choices:
            raise _Mismatch
        return int(value) if hint is int else x
    if hint is str:
        choices = (meta or {}).get("choices")
        if (meta or {}).get("or_numbers") and isinstance(value, list):  # e.g. torque limits
            numbers = tuple(_convert(float, v, POSITIVE, None, {"allow_inf": True}) for v in value)
            if not numbers:
                raise _Mismatch
            return numbers
        if not isinstance(value, str) or (choices and value not in choices):
            raise _Mismatch
        return value
    if typing.get_origin(hint) in (dict, Dict):
        if not isinstance(value, dict):
            raise _Mismatch
        return {str(k): _convert(float, v, domain, None, None) for k, v in value.items()}
    parts, variadic = tuple_parts(hint, default)
    if variadic and (meta or {}).get("scalar_ok") and isinstance(value, (int, float)) \
            and not isinstance(value, bool):
        value = [value]  # one number for a list of numbers, e.g. squeeze_des = 20.0
    if not isinstance(value, list) or (not variadic and len(value) != len(parts)):
        raise _Mismatch
    types = parts * len(value) if variadic else parts
    return tuple(_convert(t, v, domain, None, None) for t, v in zip(types, value))


# --- the reader --------------------------------------------------------------------------------------
def fields_of(cls: type) -> list:
    """The fields of a table that are keys of the file."""
    return [f for f in dataclasses.fields(cls) if f.metadata.get("key", True)]


def default_of(f: dataclasses.Field):
    return f.default_factory() if f.default is dataclasses.MISSING else f.default


def _unknown_key(cls: type, name: str, where: tuple, src: Source) -> ScenarioError:
    path = where + (name,)
    if path in src.moved:
        return src.error(path, f"not a key of [{dotted(where)}] any more; it is "
                               f"{key_name(src.moved[path])} now")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in fields_of(cls)]
    for f in fields_of(cls):
        sub = unoptional(hints[f.name])
        if is_table(sub) and name in [g.name for g in fields_of(sub)]:
            return src.error(path, f"not a key of [{dotted(where)}]; it belongs in "
                                   f"{key_name(where + (f.name, name))} ({f.metadata['doc']})")
    close = difflib.get_close_matches(name, names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return src.error(path, f"unknown key{hint}; expected one of {names}")


def read_value(owner: type, f: dataclasses.Field, hint, value, path: tuple, src: Source):
    """One key's value, checked against its field."""
    hint = unoptional(hint)
    if is_table(hint):
        return read_table(hint, value, path, src)
    if typing.get_origin(hint) is tuple:
        parts, variadic = tuple_parts(hint, None)
        if variadic and is_table(parts[0]):
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise src.error(path, f"expected {expected(hint, where=path)}, got {show(value)}")
            return tuple(read_table(parts[0], v, path + (i,), src) for i, v in enumerate(value))
    domain, default = domain_of(owner, f, src.domains), default_of(f)
    try:
        out = _convert(hint, value, domain, default, f.metadata)
    except _TooLarge:
        raise src.error(path, f"expected numbers of magnitude <= {INPUT_BOUND:g} (larger values "
                              f"overflow the dynamics), got {show(value)}") from None
    except _Mismatch:
        raise src.error(path, f"expected {expected(hint, domain, default, f.metadata)}, "
                              f"got {show(value)}") from None
    if f.metadata.get("unique"):
        twice = sorted({x for x in out if out.count(x) > 1})
        if twice:
            raise src.error(path, f"expected distinct entries, got {twice} more than once")
    return out


def read_table(cls: type, table, where: tuple, src: Source):
    """The dataclass ``cls`` from a TOML table; every key checked, unknown keys refused."""
    if not isinstance(table, dict):
        raise src.error(where, f"expected a table, got {show(table)}", table=True)
    hints = typing.get_type_hints(cls)
    fields = fields_of(cls)
    names = {f.name for f in fields}
    for name in table:
        if name not in names:
            raise _unknown_key(cls, name, where, src)
    values = {}
    for f in fields:
        path = where + (f.name,)
        if f.name in table:
            values[f.name] = read_value(cls, f, hints[f.name], table[f.name], path, src)
        elif f.metadata.get("required"):
            phrase = expected(hints[f.name], domain_of(cls, f, src.domains), default_of(f),
                              f.metadata, path)
            raise src.error(path, f"missing; expected {phrase}", table=is_table(
                unoptional(hints[f.name])))
    return cls(**values)
