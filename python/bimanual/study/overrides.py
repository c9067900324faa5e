"""Overrides of a scenario's keys: ``section.key=value`` with a TOML value
(``bimanual simulate FILE --set section.key=value``), applied to the document before it is checked,
so an override is checked exactly like the file."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

from bimanual.study.reader import ScenarioError, key_name, show, tomllib

_OVERRIDE_KEY = re.compile(r"[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*")
_BARE_WORD = re.compile(r"[^\s\"'\[\]{}=#,]+")


def parse_override(text: str) -> Tuple[Tuple[str, ...], Any]:
    """``"plant.mujoco.weld_solref=[0.001, 1.0]"`` -> (("plant", "mujoco", "weld_solref"), [0.001, 1.0]).

    The value is TOML (numbers, true/false, "strings", [lists], {inline tables}); a bare word that
    is not TOML, such as ``mujoco``, is a string. A list entry is named by its index:
    ``trajectory.waypoints.0.duration_s=2``."""
    def fail(message: str) -> ScenarioError:
        return ScenarioError(f"override {text!r}: {message}")

    if not isinstance(text, str):
        raise ScenarioError(f"override: expected a string section.key=value, got {show(text)}")
    name, eq, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not eq:
        raise fail("expected section.key=value (a TOML value), e.g. plant.step_s=5e-4; no '=' found")
    if not _OVERRIDE_KEY.fullmatch(name):
        raise fail(f"expected a key path of names joined by '.' before '=', e.g. plant.step_s, "
                   f"got {name!r}")
    if not value:
        raise fail("expected a value after '=' (TOML syntax, e.g. 5e-4, \"rk4\", [0.002, 1.0])")
    if "\n" in value or "\r" in value:
        raise fail("expected a value on one line")
    try:
        parsed, problem = tomllib.loads(f"v = {value}"), ""
    except tomllib.TOMLDecodeError as e:
        parsed, problem = {}, str(e)
    except RecursionError:
        parsed, problem = {}, "nested too deeply"
    if set(parsed) != {"v"}:  # not TOML, or more than one value ("1 w = 2" cannot pass)
        if not _BARE_WORD.fullmatch(value):
            raise fail(f"expected a TOML value (a number, true or false, a \"string\", a [list] or "
                       f"an {{inline table}}), got {value!r}" + (f": {problem}" if problem else ""))
        parsed = {"v": value}  # a bare word is a string
    return tuple(name.split(".")), parsed["v"]


def apply_overrides(doc: dict, overrides: Sequence[str], path) -> Tuple[dict, Dict[tuple, str]]:
    """(the document with the overrides set, {key path: override text}); ``doc`` is not modified
    (the tables on an override's path are copied)."""
    if isinstance(overrides, str):
        overrides = [overrides]  # one override, not its characters
    overrides = overrides or ()
    applied: Dict[tuple, str] = {}
    for text in overrides:
        names, value = parse_override(text)
        doc, key = _set(doc, names, value, text, Path(path))
        applied[key] = text
    return doc, applied


def _set(doc: dict, names: tuple, value: Any, text: str, path: Path):
    def fail(where: tuple, message: str) -> ScenarioError:
        return ScenarioError(f"{path}: override {text!r}: {key_name(where, table=True)} {message}")

    root = dict(doc)
    node: Any = root
    key: List[Any] = []
    for i, name in enumerate(names):
        last = i == len(names) - 1
        if isinstance(node, list):
            if not name.isdigit() or int(name) >= len(node):
                raise fail(tuple(key), f"is a list of {len(node)}; expected an index 0..{len(node) - 1}"
                                       f", got {name!r}")
            name = int(name)
        elif not isinstance(node, dict):
            raise fail(tuple(key), f"is {show(node)}, not a table: it has no key {name!r}")
        key.append(name)
        if last:
            node[name] = value
            break
        child = node[name] if (isinstance(node, list) or name in node) else {}
        child = dict(child) if isinstance(child, dict) else list(child) if isinstance(child, list) \
            else child
        node[name] = child
        node = child
    return root, tuple(key)
