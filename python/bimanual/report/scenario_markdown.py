"""report.md of one scenario run (``bimanual simulate``), one function per section.

Every number comes from the summary, the log and the setup. The scenario file's own facts (its
name and path, how to name the robot, its frames, locked joints, the trajectory in words) come in
a small dict, ``facts``, so this module does not read scenario files:

    {"name": "baxter_box", "file": "scenarios/baxter_box.toml", "robot": "baxter.urdf",
     "frames": ("right_gripper", "left_gripper"), "locked_joints": ["head_pan", ...],
     "trajectory": "5 quintic SE(3) segments"}
"""

from __future__ import annotations

import math

from bimanual.report.limits_markdown import limits_section, studies_section
from bimanual.report.monitoring_markdown import monitoring_section
from bimanual.report.style import force_names, num, table, vec
from bimanual.sim.log import Log
from bimanual.sim.setup import Setup
from bimanual.study.scenario import MUJOCO_MAX_IMPEDANCE


def header(summary: dict, setup: Setup, facts: dict) -> list[str]:
    return [f"# `bimanual simulate {facts.get('file', facts.get('name', setup.name))}`", "",
            setup.description or facts.get("name", setup.name), ""]


def setup_section(summary: dict, log: Log, setup: Setup, facts: dict) -> list[str]:
    """Robot, object, trajectory, controller and plant of the run."""
    c, p, r = setup.controller, setup.plant, summary["run"]
    frames = facts.get("frames", (setup.system.frame_a, setup.system.frame_b))
    locked = ", ".join(facts.get("locked_joints", ())) or "none"
    box = f", box {vec(setup.object_size)} m" if setup.object_size is not None else ""
    horizon = f"simulated {num(summary['horizon_s'])} s" + (" (short mode)" if summary.get("short") else "")
    ctrl = (f"- controller: {c.type}, cost {c.cost}, {num(c.rate_hz)} Hz, k_p = {num(c.kp)}, "
            f"k_d = {num(c.kd)}")
    if c.type == "model_free":
        mf = c.model_free
        ctrl += (f"; rough object m̄ = {num(mf.mass)} kg, inertia diag {vec(mf.inertia)} kg m², CoM "
                 f"midway between the grasp points, delay L = {mf.delay_steps} period(s), first "
                 f"estimate `{mf.initial_estimate}`, q̈ for eq. (19) `{mf.tde_acceleration}`")
    else:
        ctrl += (f", posture k_p = {num(c.posture_kp)}, k_d = {num(c.posture_kd)} (null space of "
                 "the object task)")
    if r["plant"] == "mujoco":
        m = p.mujoco
        plant = f"welds solref = {vec(m.weld_solref, 6)}, solimp = {vec(m.weld_solimp, 6)}"
    else:
        q = p.pinocchio
        plant = f"{q.integrator}, Baumgarte K_p = {num(q.baumgarte_kp)}, K_d = {num(q.baumgarte_kd)}"
    return [f"- robot: `{facts.get('robot', setup.name)}` (hands `{frames[0]}` = a, `{frames[1]}` = b; "
            f"locked: {locked}), nv = {setup.system.nv}",
            f"- object: {num(setup.system.object.mass)} kg{box}",
            f"- trajectory: {facts.get('trajectory', 'quintic segments')}, "
            f"{num(setup.reference.duration)} s; {horizon}",
            ctrl,
            f"- plant: **{r['plant']}**, step {num(r['plant_step_s'] * 1e3)} ms, {plant}"
            + (f"; not used in this run (the other plant's settings, kept in the file for "
               f"`--plant`): {', '.join(facts['unused_tables'])}" if facts.get("unused_tables") else ""),
            ""]


def results_section(summary: dict) -> list[str]:
    r = summary["run"]
    rows = [
        ("max position error", f"{num(1000 * r['position_error_max_m'])} mm"),
        ("max orientation error (angle of log3(R_des Rᵀ))",
         f"{num(math.degrees(r['orientation_error_max_rad']))}°"),
        ("RMS position / orientation error", f"{num(1000 * r['position_error_rms_m'])} mm / "
                                             f"{num(math.degrees(r['orientation_error_rms_rad']))}°"),
        ("predicted vs simulated wrench, max relative error (forces / moments), λ sampled right "
         "after each torque update", f"{num(r['force_prediction_relative_error_force'])} / "
                                     f"{num(r['force_prediction_relative_error_moment'])}"),
    ]
    if "settled" in r:
        st = r["settled"]
        rows.append((f"the same from t = {num(st['from_s'])} s",
                     f"{num(st['force_prediction_relative_error_force'])} / "
                     f"{num(st['force_prediction_relative_error_moment'])}"))
    if "end_of_hold" in r:
        e = r["end_of_hold"]
        rows.append(("the same with λ sampled at the end of the hold interval",
                     f"{num(e['force_prediction_relative_error_force'])} / "
                     f"{num(e['force_prediction_relative_error_moment'])}"))
    if r.get("prediction_steps_excluded"):
        rows.append(("control steps left out of the prediction error (no estimate yet)",
                     str(r["prediction_steps_excluded"])))
    rows += [
        ("squeeze RMS, predicted (contact by contact)", vec(r["squeeze_force_rms"])),
        ("squeeze RMS, plant", vec(r["true_squeeze_force_rms"])),
        ("max closure error",
         f"{num(r['closure_error_max'])} m, {num(r['closure_orientation_error_max'])} rad"),
        ("mean τᵀτ", f"{num(r['torque_sq_mean'])} N² m²"),
        ("wall time of the run", f"{num(r['wall_time_s'])} s"),
    ]
    return ["## Results", "", *table(("quantity", "value"), rows), ""]


def standing_section(summary: dict) -> list[str]:
    """A robot on its world contacts (bimanual.sim.standing_metrics)."""
    r = summary["run"]
    if "foot_slip_max_m" not in r:
        return []
    rows = []
    if r.get("base_drift_m") is not None:
        rows.append(("largest drift of the floating base from its start", f"{num(1000 * r['base_drift_m'])} mm"))
    rows += [("largest slip of a contact point (horizontal)", f"{num(1000 * r['foot_slip_max_m'])} mm"),
             ("largest lift of a contact point", f"{num(1000 * r['foot_lift_max_m'])} mm"),
             ("smallest distance of the CoM's projection to the support polygon's edge",
              f"{num(1000 * r['com_margin_min_m'])} mm")]
    if r.get("world_force_prediction_rel_max") is not None:
        rows.append(("predicted vs simulated world-contact forces, max relative error",
                     num(r["world_force_prediction_rel_max"])))
    if r.get("world_force_prediction_rel_max_settled") is not None:
        rows.append(("the same after the start's transient",
                     num(r["world_force_prediction_rel_max_settled"])))
    if "contact_margin_min_n" in r:
        rows.append(("smallest margin of the contact conditions the controller's forces keep "
                     "(normal force, friction, centre of pressure)", f"{num(r['contact_margin_min_n'])} N"))
    return ["## Standing", "", "The slip and lift are measured from where the contacts stood at "
            "the start (the MuJoCo plant: after the robot settled on its soft contacts).", "",
            *table(("quantity", "value"), rows), ""]


def components_section(summary: dict, log: Log) -> list[str]:
    """The RMS-based prediction error per contact and component."""
    names = force_names(log.contact_names, log.k, units=False)
    pct = summary["run"]["force_prediction_error_pct"]
    return ["Per component, 100 RMS(λ̂ − λ)/RMS(λ) [%], λ sampled right after each torque update:", "",
            *table(names, [[num(x) for x in pct]]), ""]


def weld_study_section(summary: dict, settle_s: float) -> list[str]:
    """The MuJoCo weld study (rows of ``bimanual.study.weld_study``); empty without one."""
    if "agreement_study" not in summary:
        return []
    st = summary["agreement_study"]
    rows = st["rows"]
    s = num(settle_s)
    L = ["## MuJoCo's welds: agreement against weld stiffness and time step", "",
         f"Each row: the scenario for {num(st['horizon_s'])} s on MuJoCo; max|f̂ − f| / max|f| over "
         f"the force components (moments likewise), over the whole run and from t = {s} s (the welds "
         "start at zero force and load within the first control periods).", "",
         f"| solimp d | step [ms] | solref[0] [ms] | forces, whole run | moments, whole run | forces, "
         f"t ≥ {s} s | moments, t ≥ {s} s | closure [m] | max position error [mm] |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in rows:
        head = (f"| {num(row['solimp_dmax'], 6)} | {num(row['step_s'] * 1e3)} | "
                f"{num(row['time_constant_s'] * 1e3)} |")
        if row["diverged"]:
            L.append(head + " diverged | | | | | |")
            continue
        L.append(head + f" {num(row['force_prediction_relative_error_force'])} | "
                 f"{num(row['force_prediction_relative_error_moment'])} | "
                 f"{num(row['settled_relative_error_force'])} | "
                 f"{num(row['settled_relative_error_moment'])} | "
                 f"{num(row['closure_error_max'])} | {num(1000 * row['position_error_max_m'])} |")
    good = [row for row in rows if not row["diverged"]]
    if good:
        L.append("")
        for dm in sorted({row["solimp_dmax"] for row in good}):
            best = min((row for row in good if row["solimp_dmax"] == dm),
                       key=lambda row: row["settled_relative_error_force"])
            L.append(f"- solimp d = {num(dm, 6)} (the weld keeps {num(100 * (1 - dm), 3)} % of its "
                     f"compliance at zero violation): best settled force error "
                     f"{num(best['settled_relative_error_force'])} (step {num(best['step_s'] * 1e3)} ms, "
                     f"solref[0] = {num(best['time_constant_s'] * 1e3)} ms).")
        L.append("- The internal (squeeze) force, to which the closed chain is stiff, loads only as a "
                 "compliant weld is violated, so the smaller d, the larger the error while the welds "
                 f"load; d = {num(MUJOCO_MAX_IMPEDANCE, 6)} is MuJoCo's maximum.")
    L.append("")
    return L


def figures_section(summary: dict, files: list[str]) -> list[str]:
    L = ["## Figures", ""]
    for name in files:
        if name.endswith((".png", ".gif")) and name != "motion_frame.png":
            L += [f"![{name}]({name})", ""]
    if "animation" in summary:
        L += [f"Animation rendered with: {summary['animation']['renderer']}.", ""]
    return L


def build(summary: dict, log: Log, setup: Setup, facts: dict, files: list[str],
          settle_s: float) -> str:
    """The whole report.md of a scenario run."""
    return "\n".join([*header(summary, setup, facts), *setup_section(summary, log, setup, facts),
                      *results_section(summary), *standing_section(summary),
                      *limits_section(summary),
                      *monitoring_section(summary),
                      *components_section(summary, log), *studies_section(summary),
                      *weld_study_section(summary, settle_s), *figures_section(summary, files)])
