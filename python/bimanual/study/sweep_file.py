"""Sweep files: a base scenario, the axes to vary and the metrics to collect; and the plan of runs.

A sweep file is TOML (read like a scenario: every key checked, every error names the file and the
key). The axes vary any scenario key (``section.key``, as ``bimanual simulate --set``)::

    name = "rate"
    scenario = "../scenarios/planar_paper.toml"   # relative to the sweep file
    set = ["controller.type=model_free"]          # overrides of every run
    [[axes]]
    key = "controller.rate_hz"
    values = [100.0, 200.0, 1000.0]               # a grid; or range = [start, stop, count]
    [[metrics]]
    name = "force_error_max_y"
    key = "run.force_prediction_error_max_pct.1"  # a path into the run's summary.json

Grid axes (``values``, ``range``, ``logrange``) multiply; random axes (``uniform``, ``normal``,
``loguniform``, ``ball``, ``choice``) are drawn ``runs`` times at every grid point. ``[[groups]]``
split a sweep over several base scenarios (each its own axes, added to the top-level ones).

The plan of runs (one plain-data ``Task`` each) is ``bimanual.study.sweep_plan``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, List, Optional, Tuple

import numpy as np

from bimanual.study.overrides import parse_override
from bimanual.study.reader import (
    ScenarioError,
    Source,
    between,
    key as _key,
    read_table,
    show,
)
from bimanual.study.scenario import read_document, read_scenario

#: Runs in one sweep, at most (a plan is held in memory; 10^5 runs of ~5 s is a week on 2 cores).
MAX_RUNS = 100_000
GRID_KINDS = ("values", "range", "logrange")
RANDOM_KINDS = ("uniform", "normal", "loguniform", "ball", "choice")
REDUCTIONS = ("none", "max", "min", "mean", "norm", "abs_max")


@dataclass(frozen=True)
class AxisSpec:
    key: str = _key("", doc="the scenario key to vary (section.key, as --set); with values or "
                           "choice of inline tables, the table their keys are in (none: the "
                           "tables name whole keys, e.g. {controller.type = \"model_free\", "
                           "monitor.enabled = false})")
    label: str = _key("", doc="the axis' name in tables and plots (default: the key; required "
                             "without one)")
    range: Tuple[float, ...] = _key((), doc="grid: [start, stop, count] evenly spaced values")
    logrange: Tuple[float, ...] = _key((), doc="grid: [start, stop, count] log-spaced values (> 0)")
    uniform: Tuple[float, ...] = _key((), doc="random: [low, high], uniform")
    normal: Tuple[float, ...] = _key((), doc="random: [mean, std], normal")
    loguniform: Tuple[float, ...] = _key((), doc="random: [low, high] (> 0), uniform in log")
    ball: float = _key(0.0, doc="random: a vector uniform in a ball of this radius (size "
                               "components)", domain=(">=", 0))
    size: int = _key(1, doc="components of a vector key, each drawn (uniform, normal, loguniform) "
                           "or together (ball)", domain=between(1, 64))
    labels: Tuple[str, ...] = _key((), doc="names of the values or choices in tables and plots")
    # ``values`` and ``choice`` hold any TOML values: read apart (see _read_axis)


@dataclass(frozen=True)
class MetricSpec:
    name: str = _key("", doc="the metric's name in tables and plots", required=True)
    key: str = _key("", doc="a path into the run's summary.json, names and list indices joined by "
                          "'.', e.g. run.tracking_error_max.0", required=True)
    reduce: str = _key("none", doc="of a list: its max, min, mean, Euclidean norm or largest "
                                  "magnitude", choices=REDUCTIONS)
    scale: float = _key(1.0, doc="the value is multiplied by this (e.g. 1000: m to mm)")
    unit: str = _key("", doc="unit after scaling, for tables and plots")


@dataclass(frozen=True)
class SuccessSpec:
    metric: str = _key("", doc="a metric's name", required=True)
    max: Optional[float] = _key(None, doc="success needs the metric at most this")
    min: Optional[float] = _key(None, doc="success needs the metric at least this")


@dataclass(frozen=True)
class ReportSpec:
    map: Tuple[str, ...] = _key((), doc="two axis labels: the success-rate map and heat maps over "
                                       "them (default: the first two numeric axes)")
    worst_by: str = _key("", doc="the metric that ranks the worst cases (default: the first)")
    worst: int = _key(10, doc="worst cases listed, each written as a scenario file",
                     domain=between(0, 1000))
    bins: int = _key(6, doc="bins per axis of the maps and curves of random sweeps",
                    domain=between(2, 50))


@dataclass(frozen=True)
class GroupSpec:
    name: str = _key("", doc="the group's name (a prefix of its runs' ids)", required=True)
    scenario: str = _key("", doc="base scenario file, relative to the sweep file (default: the "
                                "sweep's)")
    set: Tuple[str, ...] = _key((), doc="overrides of every run of the group, after the sweep's")
    runs: int = _key(0, doc="random draws at every grid point (default: the sweep's)",
                    domain=between(0, MAX_RUNS))
    axes: Tuple[AxisSpec, ...] = _key((), doc="axes of this group, after the sweep's (the same "
                                            "key replaces the sweep's axis)")


@dataclass(frozen=True)
class SweepSpec:
    name: str = _key("", doc="the sweep's name (default: the file's stem)")
    description: str = _key("", doc="one line for the report")
    scenario: str = _key("", doc="base scenario file, relative to the sweep file")
    set: Tuple[str, ...] = _key((), doc="overrides of every run (section.key=value, as --set)")
    runs: int = _key(1, doc="random draws at every grid point (repeats with new seeds when no "
                           "axis is random)", domain=between(1, MAX_RUNS))
    seed: int = _key(0, doc="the sweep's seed: every run's seed and draws follow from it",
                    domain=between(0, 2 ** 32 - 1))
    seed_keys: Tuple[str, ...] = _key((), doc="scenario keys set to each run's seed (e.g. "
                                             "plant.seed, sensors.seed)")
    horizon_s: Optional[float] = _key(None, "s", "simulated time of each run (default: the "
                                                "scenario's)", domain=between(1e-3, 3600))
    timeout_s: float = _key(900.0, "s", "a run still going after this is stopped and recorded "
                                       "as timed out", domain=between(1, 86400))
    memory_gb: float = _key(4.0, "GiB", "address space of each run's process, at most",
                           domain=between(0.5, 1024))
    axes: Tuple[AxisSpec, ...] = _key((), doc="axes of every group")
    groups: Tuple[GroupSpec, ...] = _key((), doc="base scenarios with their own axes (default: "
                                               "one group, the sweep's scenario)")
    metrics: Tuple[MetricSpec, ...] = _key((), doc="metrics collected from each run's summary",
                                          required=True)
    success: Tuple[SuccessSpec, ...] = _key((), doc="a run succeeds when it ends (no error) and "
                                                  "every condition holds")
    report: ReportSpec = field(default_factory=ReportSpec, metadata={"doc": "the report"})


@dataclass(frozen=True)
class Axis:
    """One checked axis: its kind and parameters, and the values of a grid axis."""
    key: str
    label: str
    kind: str
    params: Any  # the grid's values, the distribution's parameters, the choices
    size: int = 1
    labels: Tuple[str, ...] = ()

    @property
    def grid(self) -> bool:
        return self.kind in GRID_KINDS


@dataclass(frozen=True)
class Group:
    name: str
    scenario: Path
    doc: dict  # the base scenario's TOML document
    set: Tuple[str, ...]
    runs: int
    axes: Tuple[Axis, ...]


@dataclass(frozen=True)
class Sweep:
    spec: SweepSpec
    path: Path
    name: str
    groups: Tuple[Group, ...]

    @property
    def axis_labels(self) -> List[str]:
        seen: List[str] = []
        for g in self.groups:
            seen += [a.label for a in g.axes if a.label not in seen]
        return seen


# --- reading -------------------------------------------------------------------------------------
def _toml_any(value, where: tuple, src: Source, what: str) -> list:
    if not isinstance(value, list) or not value:
        raise src.error(where, f"expected a non-empty list of {what}, got {show(value)}")
    return value


def _read_axis(table, where: tuple, src: Source) -> AxisSpec:
    if not isinstance(table, dict):
        raise src.error(where, f"expected a table, got {show(table)}", table=True)
    rest = {k: v for k, v in table.items() if k not in ("values", "choice")}
    spec = read_table(AxisSpec, rest, where, src)
    extra = {k: _toml_any(table[k], where + (k,), src, "TOML values")
             for k in ("values", "choice") if k in table}
    return spec, extra


def _check_axis(spec: AxisSpec, extra: dict, where: tuple, src: Source) -> Axis:
    given = [k for k in (*GRID_KINDS, *RANDOM_KINDS)
             if (k in extra) or (k == "ball" and spec.ball > 0) or
             (k not in ("ball", "values", "choice") and getattr(spec, k))]
    if len(given) != 1:
        raise src.error(where, f"expected exactly one of {list(GRID_KINDS + RANDOM_KINDS)}, got "
                               f"{given or 'none'}", table=True)
    kind = given[0]
    if not spec.key:
        tables = kind in ("values", "choice") and all(isinstance(v, dict) for v in extra[kind])
        if not tables:
            raise src.error(where + ("key",), "missing; expected the scenario key to vary (only "
                                              "values or choice of inline tables go without one)")
        if not spec.label:
            raise src.error(where + ("label",), "missing; expected the axis' name (an axis "
                                                "without a key needs one)")
    else:
        try:
            parse_override(f"{spec.key}=0")
        except ScenarioError:
            raise src.error(where + ("key",), f"expected a key path section.key, got "
                                              f"{spec.key!r}") from None

    def bad(name: str, message: str) -> ScenarioError:
        return src.error(where + (name,), message)

    if kind in ("values", "choice"):
        params = tuple(extra[kind])
        if spec.labels and len(spec.labels) != len(params):
            raise bad("labels", f"expected {len(params)} labels (one per entry of {kind}), got "
                                f"{len(spec.labels)}")
        for v in params:
            if isinstance(v, dict):
                for sub, _ in flatten(spec.key, v):
                    try:
                        parse_override(sub + "=0")
                    except ScenarioError:
                        raise src.error(where + (kind,), f"expected tables of scenario keys, got "
                                                         f"the key {sub!r}") from None
    elif kind in ("range", "logrange"):
        p = getattr(spec, kind)
        if len(p) != 3 or p[2] != int(p[2]) or not 1 <= p[2] <= MAX_RUNS:
            raise bad(kind, f"expected [start, stop, count] with a whole count in [1, {MAX_RUNS}], "
                            f"got {list(p)}")
        if kind == "logrange" and min(p[0], p[1]) <= 0:
            raise bad(kind, f"expected start and stop > 0, got {list(p)}")
        params = tuple((np.geomspace if kind == "logrange" else np.linspace)(
            p[0], p[1], int(p[2])).tolist())
    elif kind == "ball":
        params = spec.ball
    else:
        p = getattr(spec, kind)
        if len(p) != 2:
            raise bad(kind, f"expected two numbers, got {list(p)}")
        if kind in ("uniform", "loguniform") and not p[0] < p[1]:
            raise bad(kind, f"expected [low, high] with low < high, got {list(p)}")
        if kind == "loguniform" and p[0] <= 0:
            raise bad(kind, f"expected low > 0, got {list(p)}")
        if kind == "normal" and not p[1] > 0:
            raise bad(kind, f"expected [mean, std] with std > 0, got {list(p)}")
        params = tuple(p)
    if spec.labels and kind not in ("values", "choice"):
        raise bad("labels", f"only with values or choice, not with {kind}")
    return Axis(key=spec.key, label=spec.label or spec.key, kind=kind, params=params,
                size=spec.size, labels=tuple(spec.labels))


def _read_axes(tables, where: tuple, src: Source) -> Tuple[Axis, ...]:
    if not isinstance(tables, list):
        raise src.error(where, f"expected a list of tables ([[axes]]), got {show(tables)}")
    axes = []
    for i, t in enumerate(tables):
        spec, extra = _read_axis(t, where + (i,), src)
        axes.append(_check_axis(spec, extra, where + (i,), src))
    labels = [a.label for a in axes]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise src.error(where, f"expected distinct axis labels, got {twice} more than once")
    return tuple(axes)


def read_sweep(path, short: bool = False) -> Sweep:
    """Read and check a sweep file, and its base scenarios (each read with the first run's
    overrides, so a misspelt key fails here, before any run)."""
    path = Path(path)
    doc = read_document(path, "a sweep file")
    src = Source(path)
    top = {k: v for k, v in doc.items() if k not in ("axes", "groups")}
    groups_raw = doc.get("groups", [])
    if not isinstance(groups_raw, list) or not all(isinstance(g, dict) for g in groups_raw):
        raise src.error(("groups",), f"expected a list of tables ([[groups]]), got "
                                     f"{show(groups_raw)}")
    spec = read_table(SweepSpec, top, (), src)
    axes = _read_axes(doc.get("axes", []), ("axes",), src)
    spec = replace(spec, name=spec.name or path.stem)
    names = [m.name for m in spec.metrics]
    if len(set(names)) != len(names):
        raise src.error(("metrics",), f"expected distinct metric names, got {names}")
    for i, s in enumerate(spec.success):
        if s.metric not in names:
            raise src.error(("success", i, "metric"), f"expected one of the metrics {names}, got "
                                                       f"{s.metric!r}")
        if s.max is None and s.min is None:
            raise src.error(("success", i), "expected max or min (or both)", table=True)
    if spec.report.worst_by and spec.report.worst_by not in names:
        raise src.error(("report", "worst_by"), f"expected one of the metrics {names}, got "
                                                f"{spec.report.worst_by!r}")
    groups = []
    raw = groups_raw or [{"name": spec.name}]
    for gi, table in enumerate(raw):
        where = ("groups", gi) if groups_raw else ()
        g_rest = {k: v for k, v in table.items() if k != "axes"}
        gspec = read_table(GroupSpec, g_rest, where, src) if groups_raw else GroupSpec(name=spec.name)
        g_axes = _read_axes(table.get("axes", []), where + ("axes",), src) if groups_raw else ()
        merged = [a for a in axes if a.key not in {b.key for b in g_axes}] + list(g_axes)
        labels = [a.label for a in merged]
        if len(set(labels)) != len(labels):
            raise src.error(where + ("axes",), f"expected distinct axis labels, got {labels}")
        scenario = gspec.scenario or spec.scenario
        if not scenario:
            raise src.error(where + ("scenario",), "missing; expected the base scenario file "
                                                   "(relative to the sweep file)")
        scenario_path = (path.parent / scenario).resolve()
        base = read_document(scenario_path)
        group = Group(name=gspec.name, scenario=scenario_path, doc=base,
                      set=tuple(spec.set) + tuple(gspec.set), runs=gspec.runs or spec.runs,
                      axes=tuple(merged))
        groups.append(group)
    gnames = [g.name for g in groups]
    if len(set(gnames)) != len(gnames):
        raise src.error(("groups",), f"expected distinct group names, got {gnames}")
    sweep = Sweep(spec=spec, path=path, name=spec.name, groups=tuple(groups))
    n = sum(group_size(g) for g in groups)
    if n > MAX_RUNS:
        raise src.error(("runs",), f"expected at most {MAX_RUNS} runs in a sweep, got {n}")
    from bimanual.study.sweep_plan import plan_group

    for g in groups:  # the first run of each group, read as the child will (keys, values)
        first = plan_group(sweep, groups.index(g), g, short, limit=1)[0]
        try:
            read_scenario(first.doc, first.scenario, first.overrides)
        except ScenarioError as e:
            raise ScenarioError(f"{path}: the first run of group {g.name!r} is not a valid "
                                f"scenario: {e}") from None
    return sweep


def sweep_schema_text() -> str:
    """The sweep file's keys (as ``schema_text`` lists a scenario's), with the two keys of an axis
    that hold any TOML values."""
    from bimanual.study.schema import schema_text

    text = schema_text(cls=SweepSpec)
    extra = ("  values                          grid: the values, any TOML values (numbers, "
             "strings, lists,\n                                  inline tables of keys)\n"
             "  choice                          random: one of these, uniformly (any TOML "
             "values, as values)\n")
    return text.replace("[[groups[0].axes]]", "[[groups.axes]]  ").replace(
        "\n  label = ", "\n" + extra + "  label = ")


def group_size(g: Group) -> int:
    grid = math.prod(len(a.params) for a in g.axes if a.grid)
    return grid * g.runs


def flatten(prefix: str, v) -> List[Tuple[str, Any]]:
    """A value for a key: [(key, value)]; a table's entries each under the key."""
    if isinstance(v, dict):
        out = []
        for k, x in v.items():
            out += flatten(f"{prefix}.{k}" if prefix else str(k), x)
        return out
    return [(prefix, v)]
