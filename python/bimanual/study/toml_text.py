"""TOML text from the values a TOML file was read into: an override's value, a whole scenario.

The sweep writes each run's overrides as ``section.key=value`` text and the worst cases as
scenario files; reading either back (``tomllib``) gives the same values (tests hold this)."""

from __future__ import annotations

import json
import math
import re
from typing import List

import numpy as np

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def value(v) -> str:
    """A TOML value: numbers (inf, nan), booleans, strings, lists, inline tables."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        return ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"not a TOML value: {type(v).__name__}")


def key(k) -> str:
    k = str(k)
    return k if _BARE.fullmatch(k) else json.dumps(k)


def _is_table_list(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def document(doc: dict) -> str:
    """A TOML document: the top level's keys, then each table and array of tables."""
    lines: List[str] = []
    _table(doc, (), lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def _table(t: dict, path: tuple, lines: List[str], header: str = "") -> None:
    if header:
        lines += ["", header]
    for k, v in t.items():
        if not isinstance(v, dict) and not _is_table_list(v):
            lines.append(f"{key(k)} = {value(v)}")
    for k, v in t.items():
        sub = path + (key(k),)
        if isinstance(v, dict):
            _table(v, sub, lines, f"[{'.'.join(sub)}]")
        elif _is_table_list(v):
            for x in v:
                _table(x, sub, lines, f"[[{'.'.join(sub)}]]")
