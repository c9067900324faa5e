"""report.md of the paper's study (``bimanual reproduce``), one function per section.

Every number is formatted from the summary (schema 2) and the logs of the run; nothing is typed
by hand except the paper's own claims (``summary["paper_claims"]``) and the tolerances below that
decide whether a claim holds. Force metrics are given at the variant's sampling instant
(``settings.force_sampling``) unless a text names the other one.
"""

from __future__ import annotations

import json
import math

import numpy as np

from bimanual.report import paper_claims
from bimanual.report.paper_claims import Study
from bimanual.report.paper_figures import (
    FIG3, FIG4, FIG5, FIG6, FIG7, FIG8, FIG9, FIGURES, RATE, STARTUP, STARTUP_WINDOW_S,
)
from bimanual.report.style import (
    COMPONENTS, SAMPLING_TEXT, num, planar_error, rate_label, table, vec, worst,
)
from bimanual.study import paper
from bimanual.study.paper_record import FORCE_SAMPLING, STARTUP_S

TDE_TEXT = {
    "start_of_hold": "the plant's q̈ right after the torque update at t − L (eq. (19) read literally)",
    "end_of_hold": "the plant's q̈ at the end of the hold interval that started at t − L",
    "mean": "the mean q̈ over the last period, (v(t) − v(t − T)) / T",
}
VARIANT_TEXT = {
    "paper": "Variant `paper`: the printed text — q0 as printed, gravity on, no joint damping. What the "
             "text does not give is marked **assumption** in the table.",
    "authors": "Variant `authors`: what appear to be the authors' original settings — the third joints of "
               "q0, the mass the third link's inertia is computed with, gravity off, a viscous joint "
               "damping in model and plant, forces logged and the model-free previous q̈ taken at the "
               "end of each hold interval. What the text does not give is marked **assumption**; what "
               "differs from the printed text is marked so.",
}


def _deg(xs) -> str:
    return "(" + ", ".join(f"{num(math.degrees(x))}°" for x in xs) + ")"


def setting_rows(st: dict) -> list[tuple[str, tuple, str]]:
    """(label, settings keys, value) of the setup table."""
    p, z0 = st["plant"], st["object_z0"]
    corners = " → ".join(f"({num(c[0])} m, {num(c[1])} m, {num(math.degrees(c[2]))}°)"
                         for c in (*st["corners"], st["corners"][0]))
    m_bar = (f"diag({num(st['model_free_mass'])} kg, {num(st['model_free_mass'])} kg, "
             f"{num(st['model_free_inertia'][2])} kg m²), midway between the grasp points")
    plant = (f"{p['integrator']}, step {num(p['step_s'] * 1e3)} ms ({num(1 / p['step_s'])} Hz); Baumgarte "
             f"K_p = {num(p['baumgarte_kp'])} 1/s², K_d = {num(p['baumgarte_kd'])} 1/s; "
             f"proximal μ = {num(p['proximal_mu'])}")
    return [
        ("arm bases (a, b)", ("base_x_a", "base_x_b"),
         f"({num(st['base_x_a'])}, 0) m, ({num(st['base_x_b'])}, 0) m"),
        ("q0 (arm a, then b)", ("q0",), _deg(st["q0"])),
        ("link masses", ("link_mass",), f"{vec(st['link_mass'])} kg"),
        ("masses the links' I_zz are computed with", ("link_inertia_mass",),
         f"{vec(st['link_inertia_mass'])} kg"),
        ("link lengths, width", ("link_length", "link_width"),
         f"{vec(st['link_length'])} m, w = {num(st['link_width'])} m"),
        ("object", ("object_mass", "object_izz"),
         f"m_o = {num(st['object_mass'])} kg, I_zz,o = {num(st['object_izz'])} kg m²"),
        ("object pose at q0", ("object_z0",),
         f"({num(z0[0])} m, {num(z0[1])} m, {num(math.degrees(z0[2]))}°)"),
        ("gravity (along −y)", ("gravity",), f"{num(st['gravity'])} m/s²"),
        ("joint damping (model and plant)", ("damping",), f"{num(st['damping'])} N m s/rad"),
        ("reference corners", ("corners",), corners),
        ("reference duration (three equal sides)", ("duration_s",),
         f"{num(st['duration_s'])} s, quintic segments"),
        ("object PD gains of eq. (21)", ("kp", "kd"),
         f"k_p = {num(st['kp'])} 1/s², k_d = {num(st['kd'])} 1/s"),
        ("control rate of cases 1 and 2", ("control_rate_hz",),
         f"{num(st['control_rate_hz'])} Hz, zero-order hold"),
        ("model-free: loop rates", ("model_free_rates_hz",),
         ", ".join(rate_label(r) for r in st["model_free_rates_hz"])),
        ("model-free: M̄_o, CoM", ("model_free_mass", "model_free_inertia"), m_bar),
        ("model-free: delay L", ("delay_steps",), f"{st['delay_steps']} control period(s)"),
        ("model-free: q̈(t − L) in eq. (19)", ("tde_acceleration",), TDE_TEXT[st["tde_acceleration"]]),
        ("model-free: H before the first estimate", ("model_free_initial_estimate",),
         f"`{st['model_free_initial_estimate']}`"),
        ("plant force compared with the prediction", ("force_sampling",),
         SAMPLING_TEXT[st["force_sampling"]]),
        ("plant", ("plant",), plant),
    ]


def section_title(summary: dict, wall_time_s: float | None) -> list[str]:
    name = summary["variant"]
    mode = " --fast" if summary["fast"] else ""
    timing = f" in {num(wall_time_s)} s" if wall_time_s is not None else ""
    fast = (" **Fast mode: a shorter horizon and fewer sweep points; the numbers are not the study's.**"
            if summary["fast"] else "")
    return [f"# Reproduction of [Shahbazi] section IV — variant `{name}`", "",
            f"Generated by `bimanual reproduce --variant {name}{mode}`{timing} (simulation "
            f"{num(summary['simulation_wall_time_s'])} s). Every number below comes from this run's "
            f"`summary.json` and logs; only the paper's own claims are quoted.{fast}", ""]


def section_setup(summary: dict) -> list[str]:
    """The settings, each marked: printed in the paper, an assumption, or a departure from print."""
    st, assumed = summary["settings"], set(summary["assumed_settings"])
    printed = json.loads(json.dumps(paper.settings_dict(paper.variant_settings("paper"))))
    plain = json.loads(json.dumps(st))  # tuples and lists compare alike
    rows = []
    for label, keys, value in setting_rows(st):
        if assumed & set(keys):
            source = "**assumption** (the paper does not print it)"
        elif any(plain[k] != printed[k] for k in keys):
            source = "printed, **changed** in this variant"
        else:
            source = "printed (section IV)"
        rows.append((label, value, source))
    horizon = st["horizon_s"] if st["horizon_s"] is not None else st["duration_s"]
    rows += [("simulated horizon", f"{num(horizon)} s", "study setting"),
             ("rate sweep", ", ".join(num(r) for r in st["sweep_rates_hz"]) + " Hz", "study setting")]
    return ["## Setup", "", VARIANT_TEXT[summary["variant"]], "",
            *table(("setting", "value", "source"), rows), "",
            "The plant does not reuse the controller's formulation: it is Pinocchio's constrained forward "
            "dynamics (`constraintDynamics`, proximal KKT solve) of a larger model — the two arms plus the "
            "object as a body of its own on a planar joint — welded to both hands by two 6D rigid "
            "constraints placed by the grasp frames. The controller's torque is held between its "
            "updates; the plant reports the contact forces (force of the object on each hand, "
            "world-aligned at the grasp point) and the closure error of the welds.", ""]


def section_definitions(s: Study, settings) -> list[str]:
    o = settings.system().object
    mid = 0.5 * (np.asarray(o.grasp_a)[:2, 3] + np.asarray(o.grasp_b)[:2, 3])
    mid = np.where(np.abs(mid) < 1e-12, 0.0, mid)  # exact zeros print as 0
    lo = s.runs[s.mf_keys[0]]
    excluded = lo["prediction_steps_excluded"]
    steps = "the first control step" if excluded == 1 else f"the first {excluded} control steps"
    at = SAMPLING_TEXT[s.sampling]
    return [
        "## Definitions", "",
        "- **Tracking error**: z_o,des(t_k) − z_o(t_k) at the control instants t_k, with z_o the pose of "
        "the plant's object body (its CoM frame), the angle difference wrapped. `tracking_error_max` "
        "is the largest absolute value over time, `tracking_error_rms` the RMS.",
        "- **Model-free tracking**: the model-free controller tracks the CoM it assumes (midway between "
        f"the grasp points, {vec(1000 * mid)} mm from the true CoM in the object frame), on the "
        "triangle carried rigidly onto that point. The reported error is that of the true CoM against "
        "the triangle, as for cases 1 and 2; the assumed point's own error peaks at "
        f"{planar_error(lo['controlled_point_tracking_error_max'])} at {rate_label(lo['control_rate_hz'])}.",
        "- **Force prediction error** (arm a, the right arm of Figs. 4, 5, 9; per component x, y, θ): "
        "`force_prediction_error_pct` = 100·RMS(λ̂ − λ)/RMS(λ) and `force_prediction_error_max_pct` = "
        "100·max|λ̂ − λ|/max|λ| over the control steps. λ̂ is the controller's force at t_k (full "
        "model: eqs. (12), (2); model-free: eq. (14)); λ is the plant's force, sampled either **right "
        "after the torque update** (the state of t_k under the new torque) or **at the end of the hold "
        "interval** (the state of t_(k+1), still under the torque of t_k). Keys without a suffix carry "
        f"this variant's sampling, **{at}**; `_after_update` / `_end_of_hold` give both. The "
        f"model-free runs leave out {steps}, before the delayed estimate exists.",
        "- **Torque**: `torque_sq_mean` is the mean over control steps of τᵀτ [N² m²]. **Force split** "
        f"(Figs. 6, 7): λ_m, λ_s of eq. (16) of the plant's force sampled {at}, RMS over time per "
        "component of [λ_a; λ_b]; the controller's own split is `predicted_motion_force_rms` / "
        "`predicted_squeeze_force_rms`.", ""]


def section_figures(s: Study) -> list[str]:
    at = SAMPLING_TEXT[s.sampling]
    captions = {
        FIG3: "Fig. 3 — the object's CoM and its reference, cases 1 and 2.",
        FIG4: "Fig. 4 — right arm (arm a) torques, case 1.",
        FIG5: "Fig. 5 — right arm torques, case 2.",
        FIG6: f"Fig. 6 — RMS of the motion-inducing force, both cases; the plant's force sampled {at}.",
        FIG7: f"Fig. 7 — RMS of the squeeze force, both cases; the plant's force sampled {at}.",
        FIG8: "Fig. 8 — model-free tracking error of the true CoM.",
        FIG9: "Fig. 9 — model-free force prediction error of arm a, both sampling instants.",
        RATE: "Model-free force prediction error against the loop rate, both sampling instants; the "
              "stars are the paper's two numbers (its metric is not stated).",
        STARTUP: f"Model-free start-up, first {num(STARTUP_WINDOW_S)} s, with each first estimate: arm "
                 f"a's force prediction error (λ sampled {at}) and the CoM's position error.",
    }
    L = ["## Figures", ""]
    for name in FIGURES:
        L += [f"![{captions[name]}]({name})", "", f"*{captions[name]}*", ""]
    return L + ["![the arms carrying the object along the triangle (case 1)](motion.gif)", ""]


def section_rate_sweep(summary: dict) -> list[str]:
    sweep = summary["rate_sweep"]
    header = ("rate", "RMS-based, after update [%] (x, y, θ)", "RMS-based, end of hold [%]",
              "max-based, after update [%]", "max-based, end of hold [%]", "max tracking error")
    rows = [(rate_label(e["control_rate_hz"]),
             *(vec(e[f"force_prediction_error{m}_pct_{t}"]) for m in ("", "_max") for t in FORCE_SAMPLING),
             planar_error(e["tracking_error_max"])) for e in sweep]
    L = ["## Force prediction error against the loop rate (model-free, arm a)", "", *table(header, rows)]
    rates = np.log([e["control_rate_hz"] for e in sweep])
    if len(rates) > 1:
        worst_pct = {t: np.log([max(e[f"force_prediction_error_pct_{t}"]) for e in sweep])
                     for t in FORCE_SAMPLING}
        slope = {t: float(np.polyfit(rates, y, 1)[0]) for t, y in worst_pct.items()}
        L += ["", f"A power law fitted to the worst component (RMS-based) gives error ∝ "
                  f"rate^{num(slope['after_update'], 2)} right after the update and ∝ "
                  f"rate^{num(slope['end_of_hold'], 2)} at the end of the hold (−1: first order in the "
                  "period T = 1/rate)."]
    return L + [""]


def section_sampling(s: Study, summary: dict) -> list[str]:
    """What the sampling instant and the q̈ of eq. (19) change."""
    st, c1 = summary["settings"], s.c1
    after = worst(c1["force_prediction_error_max_pct_after_update"])
    end_rms, end_max = (worst(c1[f"force_prediction_error{m}_pct_end_of_hold"]) for m in ("", "_max"))
    L = ["## What the sampling instant changes, and why", "",
         "- **Right after the update** the plant's force and the prediction belong to the same state "
         "and torque; they differ only through the acceleration, λ̂ − λ = C M (q̈_des − q̈). With the "
         f"object's model the plant realises q̈_des: case 1's prediction matches the plant to "
         f"{num(after[0])} % ({after[1]}, max-based). For the model-free controller the error right "
         "after the update comes from the time-delay estimate, H(t) − H(t − L) ≈ Ḣ L: first order in "
         "the period.",
         "- **At the end of the hold** the state has moved for one period under a torque that no longer "
         "changes, and the force drifts with it (≈ λ̇ T), which a prediction made at t_k cannot see. "
         f"This part exists even with the exact model: case 1 shows {num(end_rms[0])} % ({end_rms[1]}, "
         f"RMS-based) and {num(end_max[0])} % ({end_max[1]}, max-based) at "
         f"{rate_label(c1['control_rate_hz'])}."]
    for key in s.mf_keys:
        r = s.runs[key]
        a, b = (worst(r[f"force_prediction_error_pct_{t}"]) for t in FORCE_SAMPLING)
        L.append(f"- Model-free at {rate_label(r['control_rate_hz'])}: {num(a[0])} % ({a[1]}) right after "
                 f"the update against {num(b[0])} % ({b[1]}) at the end of the hold (RMS-based, worst).")
    lo = s.runs[s.mf_keys[0]]
    f = lo["force_rms_arm_a"]
    weight = (f"; with gravity on, the object's weight alone puts m_o g / 2 = "
              f"{num(st['object_mass'] * st['gravity'] / 2)} N on each hand's f_y, which keeps the "
              "relative y error small" if st["gravity"] > 0 else
              "; with gravity off only the dynamic forces remain, so the same absolute error is a larger "
              "percentage")
    L.append(f"- **The denominator**: RMS(λ_a) = ({num(f[0])} N, {num(f[1])} N, {num(f[2])} N m) at "
             f"{rate_label(lo['control_rate_hz'])}, λ sampled {SAMPLING_TEXT[s.sampling]}{weight}.")
    rows = []
    for rec in summary["tde_comparison"]:
        cells = [f"{num(a[0])} ({a[1]}) / {num(b[0])} ({b[1]})"
                 for a, b in ((worst(rec[f"force_prediction_error_pct_{t}"]),
                               worst(rec[f"force_prediction_error_max_pct_{t}"])) for t in FORCE_SAMPLING)]
        mark = " (this variant)" if rec["tde_acceleration"] == st["tde_acceleration"] else ""
        rows.append((rate_label(rec["control_rate_hz"]), rec["tde_acceleration"] + mark, *cells,
                     planar_error(rec["tracking_error_max"])))
    return L + [
        f"- **Which q̈ enters eq. (19)**: this variant uses {TDE_TEXT[st['tde_acceleration']]}. Any "
        "other sample of q̈ mixes in the drift of the hold and adds an error of order T to H. The "
        "model-free runs with each choice (worst component, RMS-based / max-based, arm a):", "",
        *table(("rate", "q̈ for eq. (19)", "λ sampled right after the update [%]",
                "λ sampled at the end of the hold [%]", "max tracking error"), rows), ""]


def _first_estimate_effect(rate: float, z: dict, h: dict, sampling: str, gravity: float) -> str:
    """One line: what `static_hold` instead of `zero` does at ``rate``."""
    sz, sh = worst(z["startup_force_error_max"]), worst(h["startup_force_error_max"])
    mz = worst(z[f"force_prediction_error_max_pct_{sampling}"])
    mh = worst(h[f"force_prediction_error_max_pct_{sampling}"])
    early = [c for c, t in zip(COMPONENTS, z["force_prediction_error_max_time_s"]) if t <= STARTUP_S]
    set_by = (f"with `zero` the max-based error of {', '.join(early)} is taken in the start-up window, "
              "so the start-up transient sets it" if early else
              "with `zero` the max-based error is taken after the start-up window")
    if z["startup_force_error_max"] == h["startup_force_error_max"]:
        return (f"- {rate_label(rate)}: both choices give the same run (with gravity {num(gravity)} m/s² "
                f"the static-hold torque is zero); the worst max-based error is {num(mz[0])} % ({mz[1]}); "
                f"{set_by}.")
    ratio = f"{num(sz[0] / sh[0])}×" if sh[0] > 0 else "∞×"
    unit = "N m" if sz[1] == "θ" else "N"
    return (f"- {rate_label(rate)}: the start-up error ({sz[1]}) is {num(sz[0])} {unit} with `zero` and "
            f"{num(sh[0])} {unit} with `static_hold` ({ratio} larger); the worst max-based error is "
            f"{num(mz[0])} % ({mz[1]}) against {num(mh[0])} % ({mh[1]}); {set_by}.")


def section_first_estimate(s: Study, summary: dict) -> list[str]:
    """Zero vs static-hold first estimate: the start-up transient and the max-based error."""
    default = summary["settings"]["model_free_initial_estimate"]
    recs = summary["initial_estimate_comparison"]
    rows = [(rate_label(r["control_rate_hz"]),
             f"`{r['initial_estimate']}`" + (" (default)" if r["initial_estimate"] == default else ""),
             vec(r["startup_force_error_max"]), vec(r[f"force_prediction_error_max_pct_{s.sampling}"]),
             vec(r["force_prediction_error_max_time_s"]), vec(r[f"force_prediction_error_pct_{s.sampling}"]),
             planar_error(r["tracking_error_max"])) for r in recs]
    L = ["## The model-free controller's first estimate", "",
         "Before eq. (19) has a delayed sample (the first L), the controller needs some H: `zero` (the "
         "paper's choice: no estimate) or `static_hold` (the rough model's torque that holds the object "
         f"still at the current q). This run's default is **`{default}`** (setting "
         "`model_free_initial_estimate`). The first accelerations are off by the missing H, and eq. "
         "(19) carries that into the next estimates, so the choice sets the start-up transient "
         f"(`startup_force_error_max`: the largest |λ̂_a − λ_a| in the first {num(STARTUP_S)} s) and "
         f"can set the max-based prediction error. λ sampled {SAMPLING_TEXT[s.sampling]}:", "",
         *table(("rate", "first estimate", "start-up max abs error (x, y, θ) [N, N, N m]",
                 "max-based error [%]", "at t [s]", "RMS-based error [%]", "max tracking error"), rows), ""]
    for rate in sorted({r["control_rate_hz"] for r in recs}):
        by = {r["initial_estimate"]: r for r in recs if r["control_rate_hz"] == rate}
        if {"zero", "static_hold"} <= set(by):
            L.append(_first_estimate_effect(rate, by["zero"], by["static_hold"], s.sampling,
                                            summary["settings"]["gravity"]))
    return L + [""]


def section_plant(s: Study, summary: dict) -> list[str]:
    runs, p = s.runs, summary["settings"]["plant"]
    closure = max(r["closure_error_max"] for r in runs.values())
    closure_o = max(r["closure_orientation_error_max"] for r in runs.values())
    dsq = max(float(np.max(np.abs(np.subtract(runs[c]["squeeze_force_rms_after_update"],
                                              runs[c]["predicted_squeeze_force_rms"]))))
              for c in ("case1", "case2"))
    return ["## The plant", "",
            f"- Largest weld closure error over all runs: {num(closure)} m in position, {num(closure_o)} "
            "rad in orientation.",
            "- The split (16) of the plant's forces right after the update reproduces the controller's "
            f"RMS squeeze values to {num(dsq)} N (cases 1 and 2).",
            f"- Plant step {num(p['step_s'] * 1e3)} ms ({p['integrator']}); the "
            f"{rate_label(s.c1['control_rate_hz'])} run of case 1 over {num(s.c1['duration_s'])} s took "
            f"{num(s.c1['wall_time_s'])} s.", ""]


def section_all_runs(s: Study) -> list[str]:
    at = SAMPLING_TEXT[s.sampling]
    rows = [(key, rate_label(r["control_rate_hz"]), planar_error(r["tracking_error_max"]),
             planar_error(r["tracking_error_rms"]), num(r["torque_sq_mean"]),
             f"{vec(r['force_prediction_error_pct'])} / {vec(r['force_prediction_error_max_pct'])}",
             num(r["closure_error_max"]), num(r["wall_time_s"])) for key, r in s.runs.items()]
    forces = [(key, vec(r["motion_force_rms"]), vec(r["squeeze_force_rms"])) for key, r in s.runs.items()]
    return ["## All runs", "",
            *table(("run", "rate", "max tracking error", "RMS tracking error", "mean τᵀτ [N² m²]",
                    f"force prediction error [%] ({at}, RMS / max)", "closure [m]", "wall [s]"), rows), "",
            *table(("run", f"RMS λ_m of the plant's force sampled {at} (a: f_x, f_y, m_z; b: f_x, f_y, m_z)",
                    "RMS λ_s"), forces), ""]


def build(summary: dict, logs: dict, settings, wall_time_s: float | None = None) -> str:
    """The whole report.md: the sections in order."""
    s = Study.of(summary)
    sections = (section_title(summary, wall_time_s), section_setup(summary),
                section_definitions(s, settings), paper_claims.section_claims(s, summary, logs),
                section_figures(s), section_rate_sweep(summary), section_sampling(s, summary),
                section_first_estimate(s, summary), section_plant(s, summary), section_all_runs(s))
    return "\n".join(line for section in sections for line in section)
