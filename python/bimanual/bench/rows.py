"""The rows of the benchmark's table: one per (robot, method, cost), built from what a method
measured (``row``, ``cpp_row`` for the C++ binary's JSON), then compared with our step of the same
robot and cost (``finish_rows``: tau agreement, ratios), collected per run in ``Rows``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bimanual.bench.output import TAU_TOLERANCE
from bimanual.bench.workloads import Workload


def tau_check(tau, ref) -> tuple[bool | None, float | None]:
    """(every state agrees to TAU_TOLERANCE, max |tau - ref|); (None, None) if either is None."""
    if tau is None or ref is None:
        return None, None
    tau, ref = np.asarray(tau), np.asarray(ref)
    if tau.shape != ref.shape or not np.all(np.isfinite(tau)):
        return False, None
    diff = np.max(np.abs(tau - ref), axis=1)
    scale = np.maximum(1.0, np.max(np.abs(ref), axis=1))
    return bool(np.all(diff / scale <= TAU_TOLERANCE)), float(np.max(diff))


def row(w: Workload, method: str, cost: str | None, m: dict | None, language: str,
         skipped: str | None = None) -> dict:
    row = {"robot": w.name, "n": w.n, "k": w.k, "method": method, "cost": cost,
           "median_us": None, "p10_us": None, "p90_us": None, "solve_us": None,
           "allocations_per_step": None, "tau_agrees": None, "ratio_to_bimanual_cpp": None,
           "solve_ratio_to_bimanual_cpp": None, "language": language}
    if skipped:
        row["skipped"] = skipped
        return row
    for key, value in m.items():
        if key not in ("tau", "method", "cost", "solve_p10_us", "solve_p90_us", "allocations",
                       "steps"):
            row[key] = value
    if "allocations" in m and m.get("steps"):
        row["allocations_per_step"] = m["allocations"] / m["steps"]
    return row


def cpp_row(w: Workload, m: dict) -> dict:
    """A row of the binary's JSON; the binary compared tau with bimanual_cpp's itself."""
    if m.get("skipped"):
        return row(w, m["method"], m["cost"], None, "cpp", m["skipped"])
    r = row(w, m["method"], m["cost"], m, "cpp")
    if m["cost"] is not None:
        r["tau_agrees"] = m.get("tau_max_scaled_diff", math.inf) <= TAU_TOLERANCE
        r["tau_max_abs_diff"] = m.get("tau_max_abs_diff")
        r.pop("tau_max_scaled_diff", None)
    return r


#: The C++ step every row of a robot is compared with: the two-grasp Controller's, or on a
#: floating-base workload the WholeBodyController's.
REFERENCE_METHODS = ("bimanual_cpp", "bimanual_whole_body_cpp")


def finish_rows(rows: list[dict], taus: dict, reference_taus: dict) -> None:
    """tau_agrees against the reference tau of the same robot and cost; ratios to bimanual_cpp
    (bimanual_whole_body_cpp on the floating-base workloads)."""
    ours = {(r["robot"], r["cost"]): r for r in rows
            if r["method"] in REFERENCE_METHODS and r.get("median_us") is not None}
    for i, r in enumerate(rows):
        if r.get("skipped"):
            continue
        if i in taus:
            ok, diff = tau_check(taus[i], reference_taus.get((r["robot"], r["cost"])))
            r["tau_agrees"] = ok
            if diff is not None:
                r["tau_max_abs_diff"] = diff
        ref = ours.get((r["robot"], r["cost"] or "torque"))
        if ref is not None and r.get("median_us") is not None:
            r["ratio_to_bimanual_cpp"] = r["median_us"] / ref["median_us"]
            if r.get("solve_us") is not None and ref.get("solve_us"):
                r["solve_ratio_to_bimanual_cpp"] = r["solve_us"] / ref["solve_us"]


@dataclass
class Rows:
    """What the run collects for the main table."""

    rows: list[dict] = field(default_factory=list)
    taus: dict[int, np.ndarray] = field(default_factory=dict)  # row index -> (states, nu)
    reference_taus: dict = field(default_factory=dict)  # (robot, cost) -> tau of bimanual_cpp
    skipped: list[dict] = field(default_factory=list)
    cpp: dict | None = None  # the binary's JSON (compiler, versions)
