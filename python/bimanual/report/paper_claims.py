"""The claims section of the paper study's report.md: each claim of [Shahbazi] section IV, what
this run measured, and plainly whether it is reproduced.

The paper's numbers come from ``summary["paper_claims"]``; the tolerances below decide "holds".
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from bimanual.report.style import SAMPLING_TEXT, num, planar_error, rate_label, worst

#: A position error below this counts as "precisely tracked" [m].
TRACKING_OK_M = 1e-3
#: Motion-inducing forces are "the same" when their RMS values differ by less than this [%].
SAME_OK_PCT = 1.0
#: A measured number reproduces a printed one within this relative difference.
NUMBER_OK_REL = 0.2
YES, NO, PARTLY = "yes", "**no**", "partly"


@dataclass
class Study:
    """What most sections read from the summary."""

    runs: dict
    mf_keys: list  #: headline model-free runs, slowest first
    sampling: str  #: the variant's force sampling

    @property
    def c1(self) -> dict:
        return self.runs["case1"]

    @property
    def c2(self) -> dict:
        return self.runs["case2"]

    @classmethod
    def of(cls, summary: dict) -> "Study":
        runs = summary["runs"]
        keys = sorted((k for k in runs if k.startswith("model_free_")),
                      key=lambda k: runs[k]["control_rate_hz"])
        return cls(runs=runs, mf_keys=keys, sampling=summary["settings"]["force_sampling"])


def model_free_record(summary: dict, rate_hz: float) -> dict | None:
    """The model-free run at ``rate_hz``: a headline run, else the rate sweep's entry."""
    for r in summary["runs"].values():
        if r.get("controller") == "model_free" and r["control_rate_hz"] == rate_hz:
            return r
    return next((e for e in summary["rate_sweep"] if e["control_rate_hz"] == rate_hz), None)


def _close(ours: float, printed: float) -> bool:
    return abs(ours - printed) <= NUMBER_OK_REL * abs(printed)


def _claims_by_rate(claims: dict) -> list[tuple[float, float]]:
    """(rate [Hz], worst error [%]) of the paper, slowest first."""
    found = [(float(m.group(1)), v) for k, v in claims.items()
             if (m := re.fullmatch(r"model_free_worst_error_pct_(\d+)hz", k))]
    return sorted(found)


def _worst_both(rec: dict, sampling: str) -> tuple[tuple[float, str], tuple[float, str]]:
    """(RMS-based, max-based) worst component of a model-free record at ``sampling``."""
    return (worst(rec[f"force_prediction_error_pct_{sampling}"]),
            worst(rec[f"force_prediction_error_max_pct_{sampling}"]))


def _rows(s: Study, summary: dict, logs: dict) -> list[tuple[str, str, str, str]]:
    """(short name, the paper's claim, this run, reproduced?)."""
    c1, c2, at = s.c1, s.c2, SAMPLING_TEXT[s.sampling]
    claims = summary["paper_claims"]
    comp = claims["model_free_worst_component"]
    rows = []
    e1, e2 = np.asarray(c1["tracking_error_max"]), np.asarray(c2["tracking_error_max"])
    ok = max(e1[0], e1[1], e2[0], e2[1]) < TRACKING_OK_M
    rows.append(("tracking (Fig. 3)", "the desired position is precisely tracked, alike in cases 1 and 2",
                 f"max error case 1: {planar_error(e1)}; case 2: {planar_error(e2)}",
                 f"{YES if ok else NO} (< {num(1000 * TRACKING_OK_M)} mm)"))
    lm1, lm2 = np.asarray(c1["motion_force_rms"]), np.asarray(c2["motion_force_rms"])
    dm = 100 * np.max(np.abs(lm1 - lm2)) / np.max(np.abs(lm1))
    rows.append(("motion-inducing force (Fig. 6)", "the motion-inducing force is the same in both cases",
                 f"largest difference of the RMS values: {num(dm)} % of the largest ({at})",
                 f"{YES if dm < SAME_OK_PCT else NO} (< {num(SAME_OK_PCT)} %)"))
    ls1, ls2 = np.linalg.norm(c1["squeeze_force_rms"]), np.linalg.norm(c2["squeeze_force_rms"])
    rows.append(("squeeze force (Fig. 7)", "case 2 reduces the squeeze force dramatically",
                 f"‖RMS λ_s‖: case 1 {num(ls1)}, case 2 {num(ls2)} (N and N m together, {at}): "
                 f"{num(ls1 / ls2) if ls2 > 0 else '∞'}× smaller in case 2", YES if ls2 < ls1 else NO))
    t1 = np.sum(logs["case1"].tau ** 2, axis=1)
    t2 = np.sum(logs["case2"].tau ** 2, axis=1)
    n = min(len(t1), len(t2))
    frac = 100 * np.mean(t1[:n] <= t2[:n] * (1 + 1e-12))
    ratio = c1["torque_sq_mean"] / c2["torque_sq_mean"]
    status = YES if frac >= 100 else (PARTLY if ratio < 1 else NO)
    rows.append(("τᵀτ (Figs. 4, 5)", "τᵀτ is slightly smaller in case 1 than in case 2, at each time step",
                 f"mean τᵀτ case 1 / case 2 = {num(ratio)} ({num(c1['torque_sq_mean'])} / "
                 f"{num(c2['torque_sq_mean'])} N² m², {num(100 * (1 - ratio))} % smaller in case 1); case 1 "
                 f"smaller or equal at {num(frac)} % of the steps", status))
    lo, hi = s.runs[s.mf_keys[0]], s.runs[s.mf_keys[-1]]
    ok = max(*lo["tracking_error_max"][:2], *hi["tracking_error_max"][:2]) < TRACKING_OK_M
    rows.append(("model-free tracking (Fig. 8)", "the model-free tracking error remains remarkably small",
                 f"max error at {rate_label(lo['control_rate_hz'])}: "
                 f"{planar_error(lo['tracking_error_max'])}; at {rate_label(hi['control_rate_hz'])}: "
                 f"{planar_error(hi['tracking_error_max'])}",
                 f"{YES if ok else NO} (< {num(1000 * TRACKING_OK_M)} mm)"))
    measured = []
    for rate, printed in _claims_by_rate(claims):
        rec = model_free_record(summary, rate)
        if rec is None:
            rows.append((f"{num(printed)} % at {rate_label(rate)} (Fig. 9)", "", "not run", NO))
            continue
        (w_rms, c_rms), (w_max, c_max) = _worst_both(rec, s.sampling)
        measured.append((rate, printed, w_rms, w_max, c_rms, c_max))
        hit = [m for m, w in (("RMS-based", w_rms), ("max-based", w_max)) if _close(w, printed)]
        where = f"{num(printed)} % at {rate_label(rate)}"
        rows.append((f"{where} (Fig. 9)", f"the worst force prediction error is {where} (metric not stated)",
                     f"worst component {num(w_rms)} % ({c_rms}, RMS-based), {num(w_max)} % ({c_max}, "
                     f"max-based); {at}",
                     f"{YES} ({', '.join(hit)}, within {num(100 * NUMBER_OK_REL)} %)" if hit else
                     f"{NO} (off by more than {num(100 * NUMBER_OK_REL)} %)"))
    if measured:
        comps = [c for m in measured for c in m[4:]]
        n_y = sum(c == comp for c in comps)
        status = YES if n_y == len(comps) else (PARTLY if n_y else NO)
        rows.append(("worst component (Fig. 9)", f"the least accuracy is in the {comp} component",
                     "; ".join(f"{rate_label(m[0])}: {m[4]} (RMS-based), {m[5]} (max-based)"
                               for m in measured) + f"; {at}", status))
    if len(measured) > 1:
        (r0, p0, a0, b0, *_), (r1, p1, a1, b1, *_) = measured[0], measured[-1]
        paper_ratio, rms_ratio, max_ratio = p0 / p1, a0 / a1, b0 / b1
        hit = [m for m, v in (("RMS-based", rms_ratio), ("max-based", max_ratio)) if _close(v, paper_ratio)]
        rows.append(("rate ratio (Fig. 9)",
                     f"the error falls {num(paper_ratio)}× ({num(p0)} % / {num(p1)} %) from "
                     f"{rate_label(r0)} to {rate_label(r1)}",
                     f"{num(rms_ratio)}× (RMS-based), {num(max_ratio)}× (max-based), worst component; {at}",
                     f"{YES} ({', '.join(hit)})" if hit else
                     (f"{NO} (it falls, by a different factor)" if min(rms_ratio, max_ratio) > 1 else NO)))
    return rows


def section_claims(s: Study, summary: dict, logs: dict) -> list[str]:
    rows = _rows(s, summary, logs)
    L = ["## The paper's claims and ours", "",
         f"Force numbers at this variant's sampling: the plant's force {SAMPLING_TEXT[s.sampling]}.", "",
         "| claim | [Shahbazi] section IV | this run | reproduced |", "| --- | --- | --- | --- |"]
    L += [f"| {name} | {claim} | {ours} | {status} |" for name, claim, ours, status in rows]
    missed = [name for name, *_, status in rows if status.startswith(NO)]
    partly = [name for name, *_, status in rows if status.startswith(PARTLY)]
    L += ["", "**Not reproduced by this run**: " + ("; ".join(missed) if missed else "none") + "."]
    if partly:
        L.append(f"**Reproduced in part**: {'; '.join(partly)}.")
    return L + [""]
