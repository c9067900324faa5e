"""Property-based cases: hypothesis draws the bad input, the worker pool runs it.

The enumerated cases (``cases.combine`` in the entry-point modules) try each argument of each
public entry point with one fixed version of each kind of bad input: NaN at [0], 1e300 at [0],
one size too many. Here hypothesis draws the version instead: NaN, inf or a huge number at any
index, any magnitude above the input bound, any shape (empty included), any dtype and memory
order, any Python object (for integer, name, enum and object arguments too), for the same
argument of the same call (a *site*: what ``combine``
recorded). A drawn input keeps the validity of its kind at that site where every enumerated
input of the kind agrees (NaN anywhere is as invalid as NaN at [0]); otherwise either answer is
acceptable, and only a crash, a hang, a NaN answer or an error that does not name the argument
counts as a failure.

Each drawn case runs in its own forked worker (``runner.run_cases``), so a crash is an outcome,
not the end of the run. Two uses:

- ``tests/python/test_generated_inputs.py``: ``@given(generated_case())``, each example in a
  worker; hypothesis shrinks a failing input to a small one (seeded: ``derandomize``);
- ``run.py --generated N``: N drawn cases beside the enumerated ones in docs/reliability.md.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence, Tuple

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cases import Case

#: Magnitudes above this are rejected by name (the core's kInputBound).
INPUT_BOUND = 1e100


@dataclass(frozen=True)
class Site:
    """One argument of one call, as ``cases.combine`` saw it: the valid arguments, the valid
    value of the mutated one, and the validity of each kind of enumerated variant."""

    target: str
    name: str
    fn: Callable
    valid: dict
    mutate: str
    value: Any
    validity: Tuple[Tuple[str, Optional[bool]], ...]  # (category, validity shared by its variants)
    expect: Tuple[str, ...]
    shape_expect: Tuple[str, ...]
    kind: str = "array"  #: "array", "number", or "other" (an int, a name, an enum, an object)

    def valid_for(self, category: str) -> Optional[bool]:
        return dict(self.validity).get(category)


SITES: list = []  #: filled by cases.combine while the enumerated cases are generated


def record(target: str, name: str, fn: Callable, valid: dict, mutate: str, variants: Sequence,
           expect: Sequence[str], shape_expect: Sequence[str]) -> None:
    """Called by ``cases.combine``: keep the site, with the kind of its valid value."""
    control = [v for v in variants if v[0] == "control"]
    if not control:
        return
    value = control[0][2]
    if isinstance(value, np.ndarray) and value.dtype.kind == "f" and value.ndim in (1, 2):
        kind = "array"
    elif isinstance(value, float):
        kind = "number"
    elif isinstance(value, (int, str)) or type(value).__module__.startswith("bimanual"):
        kind = "other"  # an integer, a name, an enum member, a bimanual object
    else:
        return
    by_key = {}
    for category, label, _, ok in variants:
        by_key.setdefault(f"{category}/{label}", set()).add(ok)
        if (category, label) != ("wrong type", "None"):
            by_key.setdefault(category, set()).add(ok)
    # A kind keeps its validity only where all its enumerated variants agree.
    validity = tuple((c, next(iter(oks)) if len(oks) == 1 else None) for c, oks in by_key.items())
    SITES.append(Site(target, name, fn, dict(valid), mutate, value, validity, tuple(expect),
                      tuple(shape_expect), kind))


def sites() -> list:
    """Every recorded site, in the order of generation (generates the enumerated cases once)."""
    if not SITES:
        import cases

        cases.generate(0)
    return list(SITES)


# --- drawn inputs ------------------------------------------------------------------------------------
def _digest(value) -> str:
    try:
        data = np.asarray(value).tobytes() if not isinstance(value, (str, bytes)) else str(value).encode()
    except Exception:  # noqa: BLE001 - odd objects
        data = repr(value).encode()
    return hashlib.sha1(repr(type(value)).encode() + data + repr(value)[:200].encode()).hexdigest()[:8]


def _index(draw, shape) -> tuple:
    return tuple(draw(st.integers(0, n - 1)) for n in shape)


@st.composite
def _array_mutation(draw, site: Site):
    """(category, label, value) for an array argument."""
    x = np.asarray(site.value, dtype=float)
    kind = draw(st.sampled_from(["non-finite", "extreme value", "shape", "convertible type",
                                 "wrong type"]))
    if kind == "non-finite":
        y = x.copy()
        count = draw(st.integers(1, x.size))
        bad = draw(st.lists(st.sampled_from([math.nan, math.inf, -math.inf]), min_size=count,
                            max_size=count))
        where = draw(st.lists(st.integers(0, x.size - 1), min_size=count, max_size=count))
        y.flat[where] = bad
        return kind, f"{count} non-finite", y
    if kind == "extreme value":
        y = x.copy()
        i = _index(draw, x.shape)
        magnitude = draw(st.floats(INPUT_BOUND, 1.7e308, exclude_min=True))
        y[i] = magnitude * draw(st.sampled_from([1.0, -1.0]))
        return kind, f"{y[i]:.3g} at {list(i)}", y
    if kind == "shape":
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=8)
                     .filter(lambda s: s != x.shape))
        y = draw(hnp.arrays(np.float64, shape, elements=st.floats(-10, 10)))
        return kind, f"shape {shape}", y
    if kind == "convertible type":
        dtype = draw(st.sampled_from([np.float32, np.float16, np.int32, np.int64, np.uint8, ">f8",
                                      "<f4", np.longdouble]))
        y = x.astype(dtype)
        if draw(st.booleans()) and y.ndim == 2:
            y = np.asfortranarray(y)
        exact = np.array_equal(y.astype(float), x)
        return kind, f"dtype {np.dtype(dtype).str}", (y, exact)
    choice = draw(st.sampled_from(["text", "complex", "object", "none", "nested", "bytes"]))
    value = {"text": lambda: draw(st.text(max_size=8)),
             "complex": lambda: x + 1j * draw(st.floats(-1, 1).filter(lambda t: t != 0)),
             "object": lambda: np.array(x.tolist(), dtype=object),
             "none": lambda: None,
             "nested": lambda: draw(st.lists(st.lists(st.text(max_size=2), max_size=3), max_size=3)),
             "bytes": lambda: draw(st.binary(max_size=8))}[choice]()
    return kind, choice, value


@st.composite
def _number_mutation(draw, site: Site):
    """(category, label, value) for a number argument."""
    kind = draw(st.sampled_from(["non-finite", "extreme value", "convertible type", "wrong type"]))
    if kind == "non-finite":
        v = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        return kind, f"{v}", v
    if kind == "extreme value":
        v = draw(st.floats(INPUT_BOUND, 1.7e308, exclude_min=True)) * draw(st.sampled_from([1.0, -1.0]))
        return kind, f"{v:.3g}", v
    if kind == "convertible type":
        t = draw(st.sampled_from([np.float32, np.float64, np.longdouble]))
        v = t(site.value)
        return kind, f"{np.dtype(t).name}", (v, float(v) == site.value)
    v = draw(st.one_of(st.text(max_size=6), st.none(), st.complex_numbers(allow_nan=False).filter(
        lambda z: z.imag != 0), st.lists(st.floats(allow_nan=False), min_size=1, max_size=3),
        st.binary(max_size=4)))
    return kind, type(v).__name__, v


@st.composite
def _other_mutation(draw, site: Site):
    """(category, label, value) for an integer, name, enum or object argument: any Python value
    of another or the same type. Either answer may be right (an int for an int), but never a
    crash, a hang or an error that does not name the argument."""
    import bimanual

    value = draw(st.one_of(
        st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(),
        st.text(max_size=12), st.binary(max_size=6), st.lists(st.integers(), max_size=3),
        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
        st.sampled_from([bimanual.ObjectModel(), bimanual.CostKind.TORQUE, bimanual.TaskSpace.PLANAR,
                         bimanual.Route.PAPER, bimanual.PlanarPaperParameters(), object()])))
    return "wrong type", type(value).__name__, value


@st.composite
def generated_case(draw, only: Optional[Sequence[Site]] = None):
    """A Case: a site, and an input of one kind drawn for its argument."""
    pool = list(only) if only is not None else sites()
    site = draw(st.sampled_from(pool))
    mutation = {"number": _number_mutation, "array": _array_mutation,
                "other": _other_mutation}[site.kind](site)
    category, label, value = draw(mutation)
    number = isinstance(site.value, float)
    if site.kind == "other":
        kw = dict(site.valid)
        kw[site.mutate] = value
        return Case(category, site.target,
                    f"{site.name}({site.mutate}=drawn {label} #{_digest(value)})", None,
                    site.expect, run=lambda fn=site.fn, kw=kw: fn(**kw))
    valid = site.valid_for(category)
    if category == "extreme value":  # as the enumerated 1e300
        valid = site.valid_for("extreme value/1e300" if number else "extreme value/1e300 at [0]")
    if category == "convertible type":
        value, exact = value
        # a conversion that changes the values (float16, ints) may make a valid input invalid
        same = site.valid_for("convertible type/np.float64" if number else "convertible type/big-endian")
        valid = same if exact else None
    if category == "wrong type" and value is None:
        valid = site.valid_for("wrong type/None")
    kw = dict(site.valid)
    kw[site.mutate] = value

    def run(fn=site.fn, kw=kw):
        return fn(**kw)

    names = site.shape_expect if category == "shape" else site.expect
    call = f"{site.name}({site.mutate}=drawn {label} #{_digest(value)})"
    return Case(category, site.target, call, valid, names if valid is not True else (), run=run)


# --- the scenario loader, the archive loader, the command line ------------------------------------
def _toml_value():
    """A TOML value as text: numbers of any size or sign (nan and inf too), strings, booleans,
    lists and inline tables."""
    def number(x: float) -> str:
        return "nan" if math.isnan(x) else ("inf" if x == math.inf else "-inf" if x == -math.inf else repr(x))

    scalar = st.one_of(st.floats().map(number), st.integers(-10**20, 10**20).map(str),
                       st.text(st.characters(codec="utf-8", exclude_characters='"\\\n\r'), max_size=6)
                       .map(lambda t: f'"{t}"'), st.booleans().map(lambda b: "true" if b else "false"))
    return st.one_of(scalar, st.lists(scalar, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
                     st.dictionaries(st.sampled_from(["a", "x", "right_s0"]), scalar, max_size=2)
                     .map(lambda d: "{" + ", ".join(f"{k} = {v}" for k, v in d.items()) + "}"))


def _category_of(text: str) -> str:
    if any(w in text for w in ("nan", "inf")):
        return "non-finite"
    try:
        x = float(text)
    except ValueError:
        return "wrong type"
    return "extreme value" if abs(x) > INPUT_BOUND else "out of range"


@st.composite
def scenario_case(draw):
    """``load_scenario(file, --set key=value)`` then build, for any key of the schema and any
    TOML value: either answer, but a rejection names the key."""
    import scenario_cases as sc
    from bimanual.study.schema import schema_keys

    keys = [k for k in schema_keys() if not (k.is_table or k.is_table_list)
            and k.path[-1] not in ("urdf", "builtin")]
    key = draw(st.sampled_from(keys))
    value = draw(_toml_value())
    dotted = ".".join(str(p) for p in key.path)
    file, extra = sc._file_for(key.path)
    text = f"{dotted}={value}"

    def run(file=file, extra=extra, text=text):
        return sc.load_and_build(sc.SCENARIOS / file, (*extra, text))

    return Case(_category_of(value), sc.TARGET,
                f"load_scenario({file}, --set {text[:60]} #{_digest(text)})", None,
                (str(key.path[-1]),), run=run)


@st.composite
def archive_case(draw):
    """The paper system's Pinocchio archive with one token replaced by any number: a clear
    error (naming the robot or the archive, or a singular configuration at the step), or a
    model that works."""
    import fixtures as fx
    import model_cases as mc

    s = fx.system("paper")
    tokens = s.serialized_robot().split(" ")
    i = draw(st.integers(0, len(tokens) - 1))
    new = draw(st.one_of(st.integers(-2**63, 2**64).map(str), st.floats().map(repr),
                         st.sampled_from(["", "x", "-", "1e999"])))
    text = " ".join(tokens[:i] + [new] + tokens[i + 1:])
    return Case("corrupted archive", "SystemModel.from_serialized_robot",
                f"from_serialized_robot(token {i}: {tokens[i][:12]} -> {new[:24]})", None,
                ("robot", "archive", "singular"), run=lambda: mc.load_archive(s, text))


@st.composite
def cli_case(draw):
    """A command with one flag given any text: exit status 2 and a line naming the flag, or a
    normal run; never a traceback."""
    import cli_cases as cc

    flag, command = draw(st.sampled_from([
        ("--horizon", ["simulate", cc.PLANAR, "--short", "--no-video", "--out", "{tmp}/out"]),
        ("--repeats", list(cc.BENCH[:-2])), ("--states", ["bench", "--fast", "--no-scaling",
                                                          "--robots", "planar", "--repeats", "1"]),
        ("--robots", ["bench", "--fast", "--no-scaling", "--states", "5", "--repeats", "1"]),
        ("--variant", ["example"])]))
    value = draw(st.one_of(st.floats().map(repr), st.integers(-10**6, 10**6).map(str),
                           st.text(st.characters(codec="utf-8", exclude_characters="\0"), max_size=8)))
    return cc.cli("flag", [*command, flag, value], None, (flag, flag.lstrip("-")),
                  label=f"drawn #{_digest(value)}")


def draw_cases(n: int, seed: int = 0) -> list:
    """n drawn cases (distinct), the same for the same n, seed and hypothesis version: about 85 %
    API sites, 10 % scenario keys, 4 % archives, 1 % commands."""
    from hypothesis import HealthCheck, Phase, given, settings

    out: dict = {}
    for strategy, share in ((generated_case(), 0.85), (scenario_case(), 0.10), (archive_case(), 0.04),
                            (cli_case(), 0.01)):
        m = max(1, round(n * share))

        @settings(max_examples=m, derandomize=True, database=None, deadline=None,
                  phases=[Phase.generate], suppress_health_check=list(HealthCheck))
        @given(strategy)
        def collect(case):
            out.setdefault(case.id, case)

        collect()
    return list(out.values())
