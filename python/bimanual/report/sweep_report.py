"""A sweep's ``summary.json`` and ``report.md`` (``bimanual sweep``), from the gathered rows.

summary.json (schema 1): ``sweep``, ``sweep_file``, ``description``, ``planned``, ``recorded``,
``statuses`` (runs per status), ``ended_abnormally`` (crashed, timed out or NaN: none expected),
``axes``, ``metrics`` (per metric over the runs that ended: n, min, p10, median, p90, max, unit),
``success`` (the criteria, the rate overall and per group), ``grid`` (grid sweeps: one row per
run with its axes and metrics), ``worst`` (the worst runs by a metric, each with the scenario file
that reproduces it and the command), ``failures`` (runs that did not end, with their errors),
``execution`` (where and how long) and ``scaling`` when measured.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from bimanual.report.io import write_summary, write_text
from bimanual.report.style import num, table

SCHEMA = 1
ABNORMAL = ("crashed", "timeout", "nan")
FAILURES_LISTED = 30
_COMPONENT = re.compile(r"\[\d+\]$")  # a vector axis' component column: its norm is listed


def _stats(values: List[float]) -> dict:
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if not x.size:
        return {"n": 0}
    q = np.quantile(x, [0.0, 0.1, 0.5, 0.9, 1.0])
    return {"n": int(x.size), "min": float(q[0]), "p10": float(q[1]), "median": float(q[2]),
            "p90": float(q[3]), "max": float(q[4])}


def worst_rows(sweep, rows: List[dict]) -> List[dict]:
    """The runs that ended with the largest ranking metric."""
    spec = sweep.spec
    if not spec.metrics or spec.report.worst == 0:
        return []
    col = f"metric:{spec.report.worst_by or spec.metrics[0].name}"
    ended = [r for r in rows if r["status"] == "ok" and r.get(col) is not None
             and math.isfinite(r[col])]
    return sorted(ended, key=lambda r: -r[col])[:spec.report.worst]


def failed_rows(rows: List[dict]) -> List[dict]:
    """The runs that did not end (listed, each with its scenario file), at most FAILURES_LISTED."""
    return [r for r in rows if r["status"] != "ok"][:FAILURES_LISTED]


def _axes_of(r: dict) -> dict:
    return {k[5:]: v for k, v in r.items() if k.startswith("axis:")}


def _reproduce(r: dict, files: Dict[str, tuple]) -> dict:
    f = files.get(r["run_id"])
    return {"scenario_file": f[0] if f else None, "command": f[1] if f else None}


def summarize(sweep, rows: List[dict], planned: int, execution: dict,
              worst_files: Dict[str, tuple], scaling: Optional[dict] = None) -> dict:
    spec = sweep.spec
    statuses = {s: 0 for s in ("ok", "invalid", "diverged", "failed", "nan", "crashed", "timeout")}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    ok = [r for r in rows if r["status"] == "ok"]
    metrics = {m.name: {"key": m.key, "unit": m.unit, "reduce": m.reduce,
                        **_stats([r.get(f"metric:{m.name}") for r in ok])} for m in spec.metrics}
    groups = [g.name for g in sweep.groups]
    success = None
    if spec.success:
        per = {g: [r for r in rows if r["group"] == g] for g in groups}
        success = {
            "criteria": [{"metric": s.metric, "max": s.max, "min": s.min} for s in spec.success],
            "runs": len(rows), "succeeded": sum(bool(r["success"]) for r in rows),
            "rate": (sum(bool(r["success"]) for r in rows) / len(rows)) if rows else None,
            "by_group": {g: {"runs": len(v), "succeeded": sum(bool(r["success"]) for r in v),
                             "rate": (sum(bool(r["success"]) for r in v) / len(v)) if v else None}
                         for g, v in per.items()},
        }
    axes = [{"group": g.name, "label": a.label, "key": a.key, "kind": a.kind,
             "params": list(a.params) if isinstance(a.params, tuple) else a.params, "size": a.size}
            for g in sweep.groups for a in g.axes]
    all_grid = all(a.grid for g in sweep.groups for a in g.axes)
    out = {
        "schema": SCHEMA, "sweep": sweep.name, "sweep_file": str(sweep.path),
        "description": spec.description, "planned": planned, "recorded": len(rows),
        "statuses": statuses,
        "ended_abnormally": sum(statuses.get(s, 0) for s in ABNORMAL),
        "axes": axes, "metrics": metrics, "success": success,
        "worst_by": spec.report.worst_by or (spec.metrics[0].name if spec.metrics else None),
        "worst": [{"run_id": r["run_id"], "group": r["group"], "status": r["status"],
                   "seed": r["seed"], "axes": _axes_of(r),
                   "metrics": {k[7:]: v for k, v in r.items() if k.startswith("metric:")},
                   **_reproduce(r, worst_files)} for r in worst_rows(sweep, rows)],
        "failures": [{"run_id": r["run_id"], "group": r["group"], "status": r["status"],
                      "error": r["error"], "seed": r["seed"], "axes": _axes_of(r),
                      **_reproduce(r, worst_files)} for r in failed_rows(rows)],
        "execution": execution,
    }
    if all_grid:
        out["grid"] = [{"run_id": r["run_id"], "group": r["group"], "status": r["status"],
                        **{k[5:]: v for k, v in r.items() if k.startswith("axis:")},
                        **{k[7:]: v for k, v in r.items() if k.startswith("metric:")}}
                       for r in rows]
    if scaling:
        out["scaling"] = scaling
    return out


def _cell(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return num(v, 4)
    return str(v).replace("|", "\\|")  # a markdown table's cell


def markdown(summary: dict, figures: dict, sweep) -> str:
    s = summary
    spec = sweep.spec
    lines = [f"# Sweep `{s['sweep']}`", ""]
    if s["description"]:
        lines += [s["description"], ""]
    ex = s["execution"]
    now = (f"this invocation ran {ex.get('ran', 0)} runs on {ex.get('where')} in "
           f"{num(ex.get('wall_time_s', 0.0), 3)} s ({ex.get('done_before', 0)} were done before it)"
           if ex.get("ran") else "this invocation had nothing left to run")
    lines += [f"Sweep file `{s['sweep_file']}`: {s['planned']} runs planned, {s['recorded']} "
              f"recorded; {now}. Over all invocations, runs were going for "
              f"{num(ex.get('busy_wall_time_s', 0.0), 3)} s of wall time (the union of the runs' "
              f"intervals: an interrupted sweep's pause is not counted); the runs' own times add "
              f"up to {num(ex.get('run_time_s_total', 0.0), 3)} s.", ""]
    lines += ["## Outcomes", ""]
    lines += table(["status", "runs"], [[k, v] for k, v in s["statuses"].items() if v or k == "ok"])
    lines += ["", f"Runs that ended abnormally (crashed, timed out, NaN in the summary): "
                  f"{s['ended_abnormally']}.", ""]
    if s["success"]:
        crit = ", ".join(f"{c['metric']} " + " and ".join(
            p for p in ((f"<= {num(c['max'])}" if c["max"] is not None else ""),
                        (f">= {num(c['min'])}" if c["min"] is not None else "")) if p)
            for c in s["success"]["criteria"])
        lines += ["## Success", "", f"A run succeeds when it ends without an error and {crit}.", ""]
        rows = [[g, v["runs"], v["succeeded"], f"{100 * v['rate']:.1f} %" if v["rate"] is not None
                 else "–"] for g, v in s["success"]["by_group"].items()]
        tot = s["success"]
        rows.append(["**all**", tot["runs"], tot["succeeded"],
                     f"{100 * tot['rate']:.1f} %" if tot["rate"] is not None else "–"])
        lines += table(["group", "runs", "succeeded", "rate"], rows) + [""]
        if figures.get("success_map"):
            lines += [f"![success map]({figures['success_map']})", ""]
    lines += ["## Metrics", "", "Over the runs that ended:", ""]
    lines += table(["metric", "key", "n", "min", "p10", "median", "p90", "max"],
                   [[_cell(f"{name} [{m['unit']}]" if m["unit"] else name), f"`{m['key']}`", m["n"],
                     *[_cell(m.get(q)) for q in ("min", "p10", "median", "p90", "max")]]
                    for name, m in s["metrics"].items()]) + [""]
    if "grid" in s:
        labels = sorted({k for g in sweep.groups for k in [a.label for a in g.axes]},
                        key=sweep.axis_labels.index)
        names = [m.name for m in spec.metrics]
        lines += ["## Every run", ""]
        lines += table(["run", "status", *labels, *names],
                       [[r["run_id"], r["status"], *[_cell(r.get(a)) for a in labels],
                         *[_cell(r.get(n)) for n in names]] for r in s["grid"]]) + [""]
    for f in figures.get("metrics", []):
        lines += [f"![metrics]({f})", ""]
    def axes_text(a: dict) -> str:
        return "; ".join(f"{k} = {_cell(v)}" for k, v in a.items() if not _COMPONENT.search(k))

    def command(w: dict) -> str:
        return f"`{w['command']}`" if w["command"] else "–"

    if s["worst"]:
        by = s["worst_by"]
        lines += ["## Worst cases", "", f"The runs that ended with the largest {by}. Each is a "
                  f"scenario file that `bimanual simulate` runs as the sweep did:", ""]
        lines += table(["run", by, "axes", "reproduce"],
                       [[w["run_id"], _cell(w["metrics"].get(by)), axes_text(w["axes"]),
                         command(w)] for w in s["worst"]]) + [""]
    if s["failures"]:
        n_bad = s["recorded"] - s["statuses"]["ok"]
        lines += ["## Runs that did not end", "",
                  (f"The first {len(s['failures'])} of {n_bad}, each" if n_bad > len(s["failures"])
                   else "Each") + " with its scenario file:", ""]
        lines += table(["run", "status", "error", "axes", "reproduce"],
                       [[f["run_id"], f["status"], _cell(f["error"][:300].replace("\n", " ")),
                         axes_text(f["axes"]), command(f)] for f in s["failures"]]) + [""]
    if s.get("scaling"):
        sc = s["scaling"]
        lines += ["## Scaling", "", f"The first {sc['runs']} runs of this sweep, run again on each "
                  f"cluster (wall time of the whole invocation, cluster start included):", ""]
        base = sc["rows"][0]["wall_time_s"] if sc["rows"] else None
        lines += table(["cluster", "workers", "wall time [s]", "runs/min", "speed-up"],
                       [[r["cluster"], r["workers"], num(r["wall_time_s"], 3),
                         num(60 * sc["runs"] / r["wall_time_s"], 3),
                         num(base / r["wall_time_s"], 3) + "x"] for r in sc["rows"]]) + [""]
    lines += ["The table of every run is `results.parquet` (one row per run: its axes, metrics, "
              "status, error and summary); `runs/` holds one fragment per run.", ""]
    return "\n".join(lines)


def write_all(sweep, rows: List[dict], planned: int, execution: dict, out: Path,
              worst_files: Dict[str, tuple], figures: dict, scaling: Optional[dict] = None) -> dict:
    summary = summarize(sweep, rows, planned, execution, worst_files, scaling)
    write_summary(summary, out)
    write_text(markdown(summary, figures, sweep), Path(out) / "report.md")
    return summary
