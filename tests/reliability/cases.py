"""The reliability cases: one bad, extreme or valid input to one public entry point each.

A ``Case`` carries what the classification needs (``runner.classify``): its category (the kind of
input: shape, non-finite, wrong type, ...), the entry point it targets, a short text of the call,
whether the input is valid (``True``: must succeed with a finite answer; ``False``: must be
rejected by an error that names ``expect``; ``None``: either is acceptable, e.g. 1e300 in a
projector or an archive with one number changed that may still be consistent), and the argument
names of which the error must mention one. Its id is derived from category and call text only, so
it is stable across runs and machines (``baseline.json`` is keyed by it).

The variants below are the generic part of the generator: given one valid argument, they yield
the bad and extreme versions of it with the expected validity. The entry-point modules
(``api_cases``, ``singular_cases``, ``whole_body_cases``, ``model_cases``, ``scenario_cases``,
``cli_cases``) combine
them with valid arguments; ``generate(seed)`` collects all of them in a fixed order.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional, Sequence, Tuple

import numpy as np

API_TIMEOUT_S = 10.0  #: a Python call that takes longer hangs (a control step takes microseconds)
CLI_TIMEOUT_S = 60.0  #: a command that takes longer hangs (the valid ``--short`` runs take ~3 s)

#: Categories in the order of the report.
CATEGORIES = (
    "control",            # valid inputs: must succeed with a finite answer
    "convertible type",   # lists, tuples, float32, ints, Fortran or big-endian arrays, numpy scalars
    "wrong type",         # strings, complex, None, object arrays, dicts
    "shape",              # empty, one too many or too few, transposed, wrong number of dimensions
    "non-finite",         # NaN, +inf, -inf
    "extreme value",      # 1e300 entries, values scaled by 1e150
    "out of range",       # negative or zero where the quantity must be positive, out-of-domain ints
    "resource bomb",      # inputs whose honest treatment needs unbounded time or memory
    "impossible model",   # negative masses, inertias breaking the triangle inequality, mass "nan"
    "singular configuration",
    "corrupted archive",  # one number of a Pinocchio text archive changed
    "name",               # frames, joints, variants, keys that do not exist or repeat
    "call order",         # a method called before the state it reads exists
    "file",               # missing, a folder, empty, binary, not UTF-8, not TOML, nested too deep
    "flag",               # CLI flags with bad values
    "output path",        # --out / --json under a file, unwritable, an existing file
)


class WrongAnswer(Exception):
    """Raised by a case's own check when a finite answer violates the equation it claims to
    satisfy (e.g. J_g a_des + Jdot_g v = 0, [Shahbazi] eq. (6) differentiated)."""


@dataclass(frozen=True)
class Case:
    """One input to one entry point.

    run: for an API case, a function of no argument that makes the call and returns the answer
    (checked for finiteness). argv: for a CLI case, the arguments after ``python -m``, where
    ``{tmp}`` is the case's scratch folder (also its working directory) and ``{repo}`` the
    repository; files: (name, bytes) written into the scratch folder before the run."""

    category: str
    target: str
    call: str
    valid: Optional[bool]
    expect: Tuple[str, ...] = ()
    run: Optional[Callable[[], Any]] = field(default=None, compare=False, repr=False)
    argv: Optional[Tuple[str, ...]] = None
    files: Tuple[Tuple[str, bytes], ...] = field(default=(), repr=False)

    def __post_init__(self):
        assert self.category in CATEGORIES, self.category
        assert (self.run is None) != (self.argv is None), self.call
        assert self.valid is True or self.expect, f"{self.call}: an invalid case names what to expect"

    @property
    def id(self) -> str:
        return hashlib.sha1(f"{self.category}|{self.call}".encode()).hexdigest()[:12]

    @property
    def kind(self) -> str:
        return "cli" if self.argv is not None else "api"

    @property
    def timeout_s(self) -> float:
        return CLI_TIMEOUT_S if self.kind == "cli" else API_TIMEOUT_S


# --- generic variants of one argument --------------------------------------------------------------
#: A variant: (category, label, value, valid). The label goes into the call text.
Variant = Tuple[str, str, Any, Optional[bool]]


def _with(x: np.ndarray, index, value) -> np.ndarray:
    y = np.array(x, dtype=float, copy=True)
    y.flat[index] = value
    return y


def array_variants(x, huge: Optional[bool] = None, negated: Optional[bool] = "skip",
                   zeros: Optional[bool] = "skip", square: bool = False,
                   free_shape: bool = False, optional: bool = False,
                   number: bool = False) -> Iterator[Variant]:
    """Bad and extreme versions of a valid float64 array x.

    huge: validity of a 1e300 entry and of x scaled by 1e150 (None: either; False for physical
    quantities, which the library promises to reject by name). negated, zeros: validity of -x and
    of zeros (``"skip"``: not generated, e.g. a sign is meaningless for q). square: x must stay
    square (a wrong size changes both dimensions). free_shape: a matrix of another size is a valid
    input if the other arguments agree (the free functions take any J_g), so a size change is
    either accepted or rejected naming one of the arguments. optional: None means the default.
    number: a plain number is valid too (a gain, a number or a matrix)."""
    x = np.asarray(x, dtype=float)
    n = x.shape
    resized = None if free_shape else False
    yield "control", "valid", x.copy(), True
    # shape
    if x.ndim == 1:
        yield "shape", "empty (0,)", np.zeros(0), False
        yield "shape", f"size {n[0] + 1}", np.append(x, 0.0), False
        if n[0] > 1:
            yield "shape", f"size {n[0] - 1}", x[:-1].copy(), False
        yield "shape", f"shape (1, {n[0]})", x[None, :].copy(), False
    else:
        yield "shape", "empty (0, 0)", np.zeros((0, 0)), False
        yield "shape", f"empty ({n[0]}, 0)", np.zeros((n[0], 0)), False
        yield "shape", f"empty (0, {n[1]})", np.zeros((0, n[1])), False
        if square:
            big = np.eye(n[0] + 1)
            big[:-1, :-1] = x
            yield "shape", f"shape {(n[0] + 1, n[1] + 1)}", big, resized
        else:
            yield "shape", f"rows {n[0] + 1}", np.vstack([x, x[:1]]), resized
            yield "shape", f"cols {n[1] + 1}", np.hstack([x, x[:, :1]]), resized
            if n[0] != n[1]:
                yield "shape", "transposed", x.T.copy(), resized
        yield "shape", "flattened", x.ravel().copy(), False
        yield "shape", "3-d", x[None].copy(), False
    yield "shape", "0-d", np.float64(1.0), True if number else False
    # values
    for label, value in (("nan", np.nan), ("+inf", np.inf), ("-inf", -np.inf)):
        yield "non-finite", f"{label} at [0]", _with(x, 0, value), False
    yield "non-finite", "nan at [-1]", _with(x, -1, np.nan), False
    yield "non-finite", "all nan", np.full(n, np.nan), False
    yield "extreme value", "1e300 at [0]", _with(x, 0, 1e300), huge
    yield "extreme value", "-1e300 at [-1]", _with(x, -1, -1e300), huge
    if np.any(x):
        yield "extreme value", "x 1e150", x * 1e150, huge
    yield "extreme value", "1e-300 at [0]", _with(x, 0, 1e-300), None
    if negated != "skip" and np.any(x):
        yield "out of range", "negated", -x, negated
    if zeros != "skip":
        yield "out of range", "zeros", np.zeros(n), zeros
    # types numpy converts to a float64 array: the target is to accept them
    yield "convertible type", "list", x.tolist(), True
    yield "convertible type", "tuple", tuple(map(tuple, x)) if x.ndim == 2 else tuple(x), True
    yield "convertible type", "float32", x.astype(np.float32), True
    # rounding to ints keeps a valid input valid only if its entries are integers already
    yield "convertible type", "int64", np.rint(x).astype(np.int64), True if np.all(x == np.rint(x)) else None
    yield "convertible type", "big-endian", x.astype(">f8"), True
    yield "convertible type", "strided", np.repeat(x, 2, axis=-1)[..., ::2], True
    yield "convertible type", "read-only", _readonly(x), True
    if x.ndim == 2:
        yield "convertible type", "Fortran order", np.asfortranarray(x), True
    # types it does not convert to a real array
    yield "wrong type", "str", "abc", False
    yield "wrong type", "list of str", [["a"] * n[1]] * n[0] if x.ndim == 2 else ["a"] * n[0], False
    yield "wrong type", "complex", x + 1j, False
    yield "wrong type", "None", None, True if optional else False
    yield "wrong type", "object array", np.array(x.tolist(), dtype=object), False
    yield "wrong type", "dict", {"x": 1.0}, False


def _readonly(x: np.ndarray) -> np.ndarray:
    y = x.copy()
    y.flags.writeable = False
    return y


def scalar_variants(x: float, positive: bool = False, nonnegative: bool = False,
                    huge: Optional[bool] = None) -> Iterator[Variant]:
    """Bad and extreme versions of a valid float x. positive / nonnegative: its domain."""
    yield "control", "valid", float(x), True
    for label, value in (("nan", np.nan), ("+inf", np.inf), ("-inf", -np.inf)):
        yield "non-finite", label, value, False
    yield "extreme value", "1e300", 1e300, huge
    yield "extreme value", "1e-300", 1e-300, None if (positive or nonnegative) else True
    if positive or nonnegative:
        yield "out of range", "-1", -1.0, False
        yield "out of range", "0", 0.0, not positive
    yield "convertible type", "np.float32", np.float32(x), True
    yield "convertible type", "np.float64", np.float64(x), True
    if float(x).is_integer():
        yield "convertible type", "int", int(x), True
        yield "convertible type", "np.int64", np.int64(x), True
    yield "convertible type", "0-d array", np.array(x), True
    yield "wrong type", "str", "1.0", False
    yield "wrong type", "complex", complex(x, 1.0), False
    yield "wrong type", "None", None, False
    yield "wrong type", "list", [x], False


def int_variants(x: int, minimum: int = 1, bomb: Optional[int] = None) -> Iterator[Variant]:
    """Bad versions of a valid int x >= minimum. bomb: a value that passes a range check but
    would allocate without bound (a resource bomb, expected to be refused by a documented bound)."""
    yield "control", "valid", int(x), True
    yield "out of range", f"{minimum - 1}", minimum - 1, False
    yield "out of range", "-1", -1, False
    yield "out of range", "2**63", 2**63, False
    if bomb is not None:
        yield "resource bomb", f"{bomb:.0e}".replace("+0", "").replace("+", ""), bomb, False
    yield "convertible type", "np.int64", np.int64(x), True
    yield "wrong type", "float 1.5", 1.5, False
    yield "wrong type", "float nan", float("nan"), False
    yield "wrong type", "str", str(x), False
    yield "wrong type", "None", None, False


def string_variants(x: str) -> Iterator[Variant]:
    """Bad versions of a valid name x (a frame, joint or variant)."""
    yield "control", "valid", x, True
    yield "name", "empty", "", False
    yield "name", "unknown", "no_such_name", False
    yield "name", "trailing space", x + " ", False
    if x.upper() != x:
        yield "name", "upper case", x.upper(), False
    yield "name", "NUL inside", x[:1] + "\0" + x[1:], False
    yield "name", "non-ASCII", x + "\u00e9", False
    yield "resource bomb", "10^6 characters", "x" * 10**6, False
    yield "wrong type", "int", 1, False
    yield "wrong type", "None", None, False
    yield "wrong type", "bytes", x.encode(), False


def combine(target: str, name: str, fn: Callable, valid: dict, mutate: str,
            variants: Iterator[Variant], expect: Sequence[str] = (),
            shape_expect: Sequence[str] = ()) -> Iterator[Case]:
    """Cases of ``fn(**valid)`` with the argument ``mutate`` replaced by each variant; an error
    must name ``expect`` (default: the argument itself), or for a wrong shape one of
    ``shape_expect`` (default: the same; a size that disagrees with another argument may be
    blamed on either). The call text is ``name(mutate=label)``; the case's answer is what fn
    returns (fn may raise WrongAnswer)."""
    expect = tuple(expect) or (mutate,)
    shape_expect = tuple(shape_expect) or expect
    variants = list(variants)
    import generated_cases  # the sites that hypothesis draws inputs for

    generated_cases.record(target, name, fn, valid, mutate, variants, expect, shape_expect)
    for category, label, value, ok in variants:
        kw = dict(valid)
        kw[mutate] = value

        def run(fn=fn, kw=kw):
            return fn(**kw)

        names = shape_expect if category == "shape" else expect
        yield Case(category, target, f"{name}({mutate}={label})", ok,
                   names if ok is not True else (), run=run)


# --- the whole set ---------------------------------------------------------------------------------
def generate(seed: int = 0) -> list:
    """Every case, in a fixed order; the seed chooses the random parts (states, archive edits)."""
    import api_cases
    import cli_cases
    import model_cases
    import scenario_cases
    import singular_cases
    import whole_body_cases

    cases = []
    for module in (api_cases, singular_cases, whole_body_cases, model_cases, scenario_cases,
                   cli_cases):
        cases.extend(module.cases(np.random.default_rng(seed)))
    seen = {}
    for c in cases:
        if c.id in seen:
            raise AssertionError(f"two cases with one id: {c.call!r} and {seen[c.id].call!r}")
        seen[c.id] = c
    return cases


def subset(cases: Sequence[Case], n: int, seed: int = 0) -> list:
    """n cases chosen by the seed, proportionally to each category's size (at least one each),
    in the order of ``cases``: the same n and seed give the same cases."""
    def rank(c: Case) -> str:
        return hashlib.sha1(f"{seed}|{c.id}".encode()).hexdigest()

    by_category = {}
    for c in cases:
        by_category.setdefault(c.category, []).append(c)
    chosen = set()
    total = len(cases)
    for members in by_category.values():
        quota = max(1, round(n * len(members) / total))
        chosen.update(c.id for c in sorted(members, key=rank)[:quota])
    return [c for c in cases if c.id in chosen]
