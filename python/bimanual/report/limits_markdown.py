"""report.md sections of a run with limits or a friction grasp: the run's statuses, torque ratio
and grasp, the variants beside it, the creep of a static hold and the static mass analysis
(``bimanual.study.limits_study``). Every number comes from the summary."""

from __future__ import annotations

from bimanual.report.style import num, table, vec

STATUSES = ("analytic", "constrained", "relaxed", "infeasible")


def _held(r: dict) -> str:
    if r.get("object_held") is None:
        return "-"
    return "yes" if r["object_held"] else "no"


def _mm(x) -> str:
    return "-" if x is None else f"{num(1000 * x)} mm"


def _counts(r: dict) -> str:
    c = r.get("status_counts") or {}
    return ", ".join(f"{name} {c.get(name, 0)}" for name in STATUSES) if c else "-"


def _ratio(r: dict) -> str:
    x = r.get("torque_limit_ratio_max")
    return "-" if x is None else num(x, 10) if abs(x - 1) < 1e-6 else num(x, 4)


def limits_section(summary: dict) -> list[str]:
    """The run's own limits and grasp numbers; [] for a run without them."""
    r = summary["run"]
    if "status_counts" not in r and "object_held" not in r:
        return []
    rows = []
    if "status_counts" in r:
        rows += [("control steps per status", _counts(r)),
                 ("largest \\|τ_i\\| / limit_i of the commanded torque (URDF effort)", _ratio(r))]
        if r.get("squeeze_min_n") is not None:
            rows.append(("squeeze commanded (min, max)",
                         f"{num(r['squeeze_min_n'])}, {num(r['squeeze_max_n'])} N"))
    if "object_held" in r:
        rows += [("object held (slip under 1 cm, not dropped)", _held(r)),
                 ("largest slip at a pad since the release", f"{_mm(r.get('slip_max_m'))}, "
                                                             f"{num(r.get('slip_max_rad'))} rad"),
                 ("least normal force per pad (a, b)", vec(r.get("normal_force_min_n") or []))]
        if r.get("stopped"):
            rows.append(("run stopped", r["stopped"]))
    return ["## Limits and grasp", "", *table(("quantity", "value"), rows), ""]


def studies_section(summary: dict) -> list[str]:
    """The variants, the creep and the mass analysis ([] when none ran)."""
    st = summary.get("limits_studies") or {}
    if not st:
        return []
    L = ["## Beside this run", ""]
    variants = [(name, st[name]) for name in ("without_torque_limits", "without_cones_and_squeeze")
                if name in st]
    if variants:
        L += ["The same scenario, changed by the overrides shown (same plant and path):", ""]
        rows = [("this run", "", summary["run"])] + [(n.replace("_", " "), " ".join(
            f"--set {o}" for o in v["overrides"]), v) for n, v in variants]
        L += table(("run", "overrides", "duration [s]", "statuses", "max \\|τ_i\\|/limit_i", "held",
                    "max slip", "stopped"),
                   [(name, f"`{o}`" if o else "-", num(v["duration_s"]), _counts(v), _ratio(v),
                     _held(v), _mm(v.get("slip_max_m")), v.get("stopped") or "-")
                    for name, o, v in rows])
        L.append("")
    if "static_hold_creep" in st:
        c = st["static_hold_creep"]
        L += [f"A static hold with this run's contact settings and squeeze ({num(c['squeeze_n'])} "
              f"N per pad, the plant's pads, no controller) creeps by {_mm(c.get('slip_m'))} over "
              f"{num(c['hold_s'])} s: MuJoCo's soft friction, the floor below which no "
              f"controller's slip can go here; this run slid by "
              f"{_mm(summary['run'].get('slip_max_m'))}.", ""]
    if "creep_sensitivity" in st:
        L += ["Creep of a static hold (2 kg box, 20 N per pad, μ 0.6, 7.5 s; MuJoCo alone) against "
              "the friction cone and impratio:", "", st["creep_sensitivity"]["markdown"], ""]
    if "static_mass_analysis" in st:
        a = st["static_mass_analysis"]
        L += [f"Holding the object still at the initial posture within the torque limits, by "
              f"object mass (rigid grasps, no friction cones; this run: {num(a['mass_kg'])} kg). "
              f"Each row is one step of the controller without limits and one with them "
              f"(relax off):", "", a["markdown"], ""]
    return L
