"""The bench's output: the table, the README section, the scaling plot and the JSON.

Each row reports the whole step (median, p10, p90 over every step of every repeat), the part
after the shared Pinocchio terms (``solve_us``), heap allocations per step (C++ only), whether
tau agrees with bimanual_cpp on every state (max |dtau| / max(1, |tau|) <= TAU_TOLERANCE), and
the ratios to bimanual_cpp. ``--json FILE`` writes it all; the JSON schema (issue 5) only ever
gains keys. Rows whose cost does not apply (the Pinocchio terms, TSID) have ``"cost": null`` and
are compared with the torque-cost step; a value that was not measured is ``null``.

This module imports only the standard library and numpy (matplotlib when it plots):
scripts/update_readme_bench.py loads it by path, without the compiled core or an install.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: A tau agrees with bimanual_cpp's when max |dtau| / max(1, max |tau|) <= this on every state.
TAU_TOLERANCE = 1e-6
#: TSID's rows: a comparable problem, not the same one (their tau is never compared).
TSID_METHODS = ("tsid_python", "tsid_limits_python", "tsid_whole_body_python")
BEGIN_MARKER = "<!-- bench:begin -->"
END_MARKER = "<!-- bench:end -->"


def _fmt(x, digits: int = 1) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.{digits}f}"


def _ratio(x) -> str:
    return "-" if x is None else f"{x:.2f}x" if x < 10 else f"{x:.0f}x"


def aligned(table: list, left: int) -> list:
    """Lines of a text table: the first ``left`` columns left-aligned, the rest right-aligned, a
    rule under the header row."""
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    lines = []
    for j, row in enumerate(table):
        lines.append("  ".join(c.ljust(widths[i]) if i < left else c.rjust(widths[i])
                               for i, c in enumerate(row)).rstrip())
        if j == 0:
            lines.append("  ".join("-" * wd for wd in widths))
    return lines


def format_table(doc: dict) -> str:
    m, v = doc["machine"], doc["versions"]
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores, {m['os']}, Python {m['python']}"
        + (f", load average at start {m['load_average_at_start']}"
           if m.get("load_average_at_start") else ""),
        "versions: " + ", ".join(f"{k} {val}" for k, val in v.items() if val),
        "",
    ]
    head = ("robot", "n", "k", "method", "cost", "median us", "p10", "p90", "solve us",
            "allocs", "tau ok", "x ours", "x solve", "solve flop", "GFLOP/s")
    table = [head]
    for r in doc["rows"]:
        if r.get("skipped"):
            table.append((r["robot"], str(r["n"]), str(r["k"]), r["method"], r["cost"] or "-",
                          "skipped", "", "", "", "", "", "", "", "", ""))
            continue
        tau_ok = r.get("tau_agrees")
        if r["method"] in ("tsid_python", "tsid_whole_body_python"):
            tau_ok_s = "n/a"
        else:
            tau_ok_s = _fmt(tau_ok) if tau_ok is not None else "-"
        allocs = r.get("allocations_per_step")
        table.append((r["robot"], str(r["n"]), str(r["k"]), r["method"], r["cost"] or "-",
                      _fmt(r["median_us"]), _fmt(r["p10_us"]), _fmt(r["p90_us"]),
                      _fmt(r.get("solve_us")), "-" if allocs is None else f"{allocs:g}",
                      tau_ok_s, _ratio(r.get("ratio_to_bimanual_cpp")),
                      _ratio(r.get("solve_ratio_to_bimanual_cpp")),
                      f"{r['solve_flops']:.0f}" if r.get("solve_flops") else "",
                      _fmt(r.get("solve_gflops"), 2) if r.get("solve_gflops") else ""))
    lines += aligned(table, 5)
    skipped = [r for r in doc["rows"] if r.get("skipped")]
    seen = set()
    for r in skipped:
        if r["skipped"] not in seen:
            seen.add(r["skipped"])
            lines.append(f"skipped {r['method']} ({r['robot']}): {r['skipped']}")
    for s in doc.get("skipped", []):
        if s["reason"] not in seen and s["method"] not in TSID_METHODS:
            seen.add(s["reason"])
            lines.append(f"skipped {s['method']}: {s['reason']}")
    lines.append("")
    lines.append(
        "median/p10/p90: whole control step (q, v, reference) -> tau, Pinocchio terms included "
        "[us]; solve: after the shared terms; allocs: heap allocations per step; tau ok: tau "
        f"agrees with bimanual_cpp to {TAU_TOLERANCE:g} on every state; x ours: ratio to "
        "bimanual_cpp with the same cost (torque for rows without a cost); on the floating-base "
        "workloads (*_standing) both are to bimanual_whole_body_cpp (WholeBodyController), or "
        "without the C++ row tau is compared with bimanual_whole_body_python; solve flop: "
        "floating-point operations of our solve counted from the dimensions (bench/"
        "bimanual_bench.cpp, solveFlops), GFLOP/s: their rate over the solve's median time.")
    tsid = [r for r in doc["rows"] if r["method"] == "tsid_python" and not r.get("skipped")]
    if tsid:
        lines.append("tsid_python solves a comparable-size problem (both hands as rigid contacts "
                     "with the world, no object), not the same one: its tau is not compared.")
    if any(r["method"] == "tsid_whole_body_python" and not r.get("skipped") for r in doc["rows"]):
        lines.append("tsid_whole_body_python solves a comparable problem, not the same one: TSID's "
                     "own floating-base formulation (world contacts, CoM, both hands as SE3 tasks, "
                     "posture; the hands hold no object): its tau is not compared.")
    lines += target_lines(doc)
    lines += terms_lines(doc.get("terms_algorithms"))
    return "\n".join(lines)


#: The targets of the k x k route: (name, text, function of the rows of one robot and cost that
#: gives the measured value, comparison, target).
TARGETS = (
    ("step_over_terms", "step/terms", "<=", 1.5),
    ("proxsuite_over_solve", "ProxSuite solve/ours", ">=", 20.0),
    ("kkt_over_solve", "KKT (τ, λ) solve/ours", ">=", 5.0),
    ("python_minus_cpp_us", "Python − C++ [µs]", "<=", 10.0),
    ("allocations", "allocs/step", "<=", 0.0),
    ("checks_over_step", "checks/step", "<=", 0.05),
    ("limits_slack_over_step", "limits (none bind)/step", "<=", 1.2),
)


def target_values(doc: dict) -> list:
    """One dict per (robot, cost) with bimanual_cpp: each target's measured value, its target,
    and whether it is met (None where a row is missing)."""
    rows = [r for r in doc["rows"] if not r.get("skipped") and r.get("median_us") is not None]

    def find(robot, method, cost):
        return next((r for r in rows if r["robot"] == robot and r["method"] == method
                     and r["cost"] == cost), None)

    out = []
    for ours in (r for r in rows if r["method"] == "bimanual_cpp"):
        robot, cost = ours["robot"], ours["cost"]
        terms, qp = find(robot, "pinocchio_terms_cpp", None), find(robot, "proxsuite_cpp", cost)
        kkt, py = find(robot, "kkt_reduced_cpp", cost), find(robot, "bimanual_python", cost)
        slack = find(robot, "limits_slack_cpp", cost)
        solve = ours.get("solve_us")
        values = {
            "step_over_terms": ours["median_us"] / terms["median_us"] if terms else None,
            "proxsuite_over_solve": qp["solve_us"] / solve if qp and qp.get("solve_us") and solve else None,
            "kkt_over_solve": kkt["solve_us"] / solve if kkt and kkt.get("solve_us") and solve else None,
            "python_minus_cpp_us": py["median_us"] - ours["median_us"] if py else None,
            "limits_slack_over_step": slack["median_us"] / ours["median_us"] if slack else None,
            "allocations": ours.get("allocations_per_step"),
            "checks_over_step": ours.get("checks_over_step"),
        }
        entry = {"robot": robot, "n": ours["n"], "cost": cost, "targets": {}}
        for name, _, op, target in TARGETS:
            x = values[name]
            met = None if x is None else (x <= target if op == "<=" else x >= target)
            entry["targets"][name] = {"value": x, "target": target, "op": op, "met": met}
        out.append(entry)
    return out


def _target_text(t: dict) -> str:
    x, target, op, met = t["value"], t["target"], t["op"], t["met"]
    if x is None:
        return "–"
    shown = f"{x:.2f}" if abs(x) < 100 else f"{x:.0f}"
    if met:
        return f"{shown} (met)"
    if target == 0:
        return f"{shown} (missed)"
    by = (x / target - 1) if op == "<=" else (target / x - 1)
    return f"{shown} (missed by {100 * by:.0f} %)"


def target_lines(doc: dict) -> list:
    """The targets of the k x k route as a table: value, and met or missed by how much."""
    entries = target_values(doc)
    if not entries:
        return []
    head = ("robot", "cost") + tuple(f"{text} ({op} {target:g})" for _, text, op, target in TARGETS)
    table = [head] + [(e["robot"], e["cost"]) + tuple(_target_text(e["targets"][name])
                                                       for name, *_ in TARGETS) for e in entries]
    lines = ["", "Targets of the k x k route, from the rows above: the whole C++ step over the "
                 "Pinocchio terms alone, ProxSuite's and the dense KKT's solve over ours, one Python "
                 "call minus the C++ step, heap allocations per C++ step, and the step's "
                 "validation (inputs and closure, Controller::tryCheckInputs, tryCheckClosure) "
                 "over the step:", ""]
    lines += aligned(table, 2)
    return lines


def terms_lines(terms: dict | None) -> list:
    """The table of Pinocchio's ways to compute M, h, J, Jdot v (bimanual_terms_bench): which one
    the library uses, and how much each costs."""
    if not terms:
        return []
    lines = ["", f"Pinocchio terms (M, h, J_a, J_b, Jdot v) by algorithm, {terms['states']} states "
                 f"x {terms['repeats']} repeats; the library uses {terms['used']}:", ""]
    head = ("robot", "algorithm", "median us", "p90", f"x {terms['reference']}", "max diff",
            "allocs", "")
    table = [head]
    for sysinfo in terms["systems"]:
        if sysinfo.get("skipped"):
            table.append((sysinfo["name"], "skipped: " + sysinfo["skipped"], "", "", "", "", "", ""))
            continue
        for r in sysinfo["rows"]:
            table.append((sysinfo["name"], r["algorithm"], _fmt(r["median_us"], 2), _fmt(r["p90_us"], 2),
                          _ratio(r["speedup_vs_reference"]), f"{r['max_scaled_diff']:.1e}",
                          f"{r['allocations']:g}", "<- used" if r["used"] else ""))
    lines += aligned(table, 2)
    for sysinfo in terms["systems"]:
        if not sysinfo.get("skipped") and sysinfo.get("fastest") != terms["used"]:
            lines.append(f"{sysinfo['name']}: the fastest here is {sysinfo['fastest']}, not the "
                         f"library's {terms['used']} (within the timing noise, or a change to make)")
    return lines


README_METHODS = {
    "pinocchio_terms_cpp": "Pinocchio terms alone (C++)",
    "bimanual_cpp": "**bimanual, C++** (k × k route)",
    "bimanual_paper_route_cpp": "bimanual, C++, the paper's route (eqs. 10–12, 15)",
    "bimanual_python": "bimanual, one Python call",
    "kkt_cpp": "dense KKT in (q̈, τ, λ) (Eigen LU, C++)",
    "kkt_reduced_cpp": "dense KKT in (τ, λ), q̈ = q̈_des (C++)",
    "proxsuite_cpp": "ProxSuite dense QP, warm-started (C++)",
    "limits_slack_cpp": "bimanual with torque limits, none binds (C++)",
    "limits_binding_cpp": "bimanual with torque limits that bind: QP over z (C++)",
    "proxsuite_limits_cpp": "ProxSuite dense QP with the same torque bounds (C++)",
    "pinocchio_terms_python": "Pinocchio terms alone (Python)",
    "proxsuite_python": "ProxSuite dense QP (Python)",
    "tsid_python": "TSID, two hand contacts (Python)†",
    "tsid_limits_python": "TSID, two hand contacts, the same torque bounds (Python)†",
    "bimanual_whole_body_cpp": "**bimanual WholeBodyController, C++** (floating base)",
    "bimanual_whole_body_python": "bimanual WholeBodyController, one Python call",
    "proxsuite_whole_body_python": "ProxSuite dense QP in (q̈, τ, λ_c) (Python)",
    "tsid_whole_body_python": "TSID, its floating-base formulation (Python)‡",
}


def readme_section(doc: dict) -> str:
    """Markdown for the README between the bench markers: machine, versions, one table."""
    m, v = doc["machine"], doc["versions"]
    bad = [r for r in doc["rows"] if r.get("tau_agrees") is False]
    agreement = (f"Every τ compared agrees with bimanual C++'s to {TAU_TOLERANCE:g} on every state."
                 if not bad else "τ DISAGREES for " + ", ".join(
                     f"{r['robot']}/{r['method']}/{r['cost']}" for r in bad) + ".")
    shown = ("bimanual", "pin", "proxsuite", "numpy", "compiler", "eigen", "tsid", "qpsolvers")
    load = m.get("load_average_at_start")
    out = [
        f"Measured by `bimanual bench --json` on {m['cpu']} ({m['cores']} cores), {m['os']}"
        + (f", load average {load[0]:g} at the start" if load else "") + "; "
        + ", ".join(f"{k} {v[k]}" for k in shown if v.get(k)) + ".",
        "Median time of one control step, from the state (q, v, object reference) to τ with the "
        "Pinocchio terms included, in µs, and in brackets its ratio to bimanual C++ with the same "
        "cost (rows without a cost: to the torque-cost step); \"solve\" is the part after the "
        "shared Pinocchio terms. " + agreement,
        "",
        "| robot | method | torque cost: step | solve | contact-force cost: step | solve | τ agrees |",
        "| --- | --- | ---: | ---: | ---: | ---: | :---: |",
    ]
    by_key: dict = {}
    order: list = []
    for r in doc["rows"]:
        key = (r["robot"], r["n"], r["k"], r["method"])
        if key not in by_key:
            by_key[key] = {}
            order.append(key)
        by_key[key][r["cost"]] = r

    def cell(r, field_name, ratio_name):
        if r is None or r.get("skipped") or r.get(field_name) is None:
            return "–"
        s = _fmt(r[field_name])
        if r.get(ratio_name) is not None and r["method"] not in ("bimanual_cpp",
                                                                 "bimanual_whole_body_cpp"):
            s += f" ({_ratio(r[ratio_name])})"
        return s

    def method_name(method: str) -> str:
        if method in README_METHODS:
            return README_METHODS[method]
        if method.endswith("_python"):  # a qpsolvers back-end
            return f"{method[:-len('_python')]} via qpsolvers (Python)"
        return method

    for robot, n, k, method in order:
        costs = by_key[(robot, n, k, method)]
        if all(r.get("skipped") for r in costs.values()):
            continue
        t = costs.get("torque") or costs.get(None)
        c = costs.get("contact_force")
        agrees = [r.get("tau_agrees") for r in costs.values() if r.get("tau_agrees") is not None]
        ok = "n/a" if method in ("tsid_python", "tsid_whole_body_python") else (
            "–" if not agrees else "yes" if all(agrees) else "**no**")
        out.append(f"| {robot} (n={n}, k={k}) | {method_name(method)} | "
                   f"{cell(t, 'median_us', 'ratio_to_bimanual_cpp')} | "
                   f"{cell(t, 'solve_us', 'solve_ratio_to_bimanual_cpp')} | "
                   f"{cell(c, 'median_us', 'ratio_to_bimanual_cpp')} | "
                   f"{cell(c, 'solve_us', 'solve_ratio_to_bimanual_cpp')} | {ok} |")
    out.append("")
    allocs = sorted({r["allocations_per_step"] for r in doc["rows"]
                     if r["method"] == "bimanual_cpp" and r.get("allocations_per_step") is not None})
    if allocs:
        out.append(f"Heap allocations per step of bimanual C++: {', '.join(f'{a:g}' for a in allocs)}.")
    tsid = [r for r in doc["rows"] if r["method"] == "tsid_python"]
    if any(not r.get("skipped") for r in tsid):
        out.append("† TSID cannot hold a free object: it solves a comparable-size problem (both "
                   "hands as rigid contacts with the world, a posture task tracking the same q̈), "
                   "not the same one, so its τ is not compared; its terms are its own.")
    elif tsid:
        out.append(f"TSID: not measured ({tsid[0]['skipped']}).")
    if any(r["method"] == "tsid_whole_body_python" and not r.get("skipped") for r in doc["rows"]):
        out.append("‡ TSID's own floating-base formulation (free-flyer robot, the world contacts as "
                   "rigid contacts with friction pyramids, CoM, both hands as SE3 tasks and a "
                   "posture task): a comparable problem, not the same one (its hands hold no "
                   "object), so its τ is not compared. The floating-base rows (*_standing) are "
                   "compared with, and their ratios taken to, bimanual's WholeBodyController in "
                   "C++.")
    entries = target_values(doc)
    if entries:
        out += ["", "The targets of the k × k route in this run (met, or missed by how much):", "",
                "| robot | cost | " + " | ".join(f"{text} ({op} {t:g})".replace("<=", "≤")
                                                   .replace(">=", "≥") for _, text, op, t in TARGETS)
                + " |", "| --- | --- |" + " ---: |" * len(TARGETS)]
        for e in entries:
            out.append(f"| {e['robot']} | {e['cost']} | " + " | ".join(
                _target_text(e["targets"][name]) for name, *_ in TARGETS) + " |")
    terms = doc.get("terms_algorithms")
    if terms:
        rows = [(sysinfo["name"], r) for sysinfo in terms["systems"] if not sysinfo.get("skipped")
                for r in sysinfo["rows"]]
        names = list(dict.fromkeys(r["algorithm"] for _, r in rows))  # every robot's columns
    if terms and rows:
        out += ["", f"The Pinocchio terms (M, h, J_a, J_b, J̇v) by algorithm, median µs "
                    f"(`bimanual_terms_bench`; all agree to {max(r['max_scaled_diff'] for _, r in rows):.0e}); "
                    f"the library uses **{terms['used']}**:", "",
                "| robot | " + " | ".join(names) + " |", "| --- |" + " ---: |" * len(names)]
        for robot in dict.fromkeys(name for name, _ in rows):
            cells = {r["algorithm"]: r for name, r in rows if name == robot}
            out.append(f"| {robot} | " + " | ".join(
                (f"**{_fmt(cells[a]['median_us'], 2)}**" if cells[a]["used"] else
                 _fmt(cells[a]["median_us"], 2)) if a in cells else "–" for a in names) + " |")
    out.append("")
    out.append("![Cost of one step against the number of joints](docs/figures/bench_scaling.png)")
    return "\n".join(out)


def update_readme(readme: Path, doc: dict) -> None:
    """Replaces the text between BEGIN_MARKER and END_MARKER in `readme` by readme_section."""
    text = Path(readme).read_text()
    i, j = text.find(BEGIN_MARKER), text.find(END_MARKER)
    if i < 0 or j < 0 or j < i:
        raise ValueError(f"{readme}: expected the markers {BEGIN_MARKER} ... {END_MARKER}")
    new = text[: i + len(BEGIN_MARKER)] + "\n" + readme_section(doc) + "\n" + text[j:]
    Path(readme).write_text(new)


def plot_scaling(doc: dict, path: Path) -> Path | None:
    rows = [r for r in doc.get("scaling", []) if r.get("median_us") is not None]
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = [
        ("bimanual_cpp", "torque", "bimanual C++ (k x k route), torque cost", "C0", "-"),
        ("bimanual_cpp", "contact_force", "bimanual C++ (k x k route), contact-force cost", "C0", "--"),
        ("bimanual_paper_route_cpp", "torque", "bimanual C++, paper's route, torque", "C4", "-"),
        ("bimanual_paper_route_cpp", "contact_force", "bimanual C++, paper's route, contact force",
         "C4", "--"),
        ("bimanual_python", "torque", "bimanual, Python call", "C0", ":"),
        ("pinocchio_terms_cpp", None, "Pinocchio terms alone", "k", "-"),
        ("kkt_reduced_cpp", "torque", "dense KKT in (τ, λ)", "C2", "-"),
        ("kkt_cpp", "torque", "dense KKT in (q̈, τ, λ)", "C1", "-"),
        ("proxsuite_cpp", "torque", "ProxSuite dense QP (warm)", "C3", "-"),
    ]
    fams = [("planar_chain", "two planar arms (k = 3)"), ("spatial_chain", "two spatial arms (k = 6)")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharey=True)
    for ax, (fam, title) in zip(axes, fams):
        for method, cost, label, color, style in series:
            pts = sorted((r["n"], r["median_us"], r["p10_us"], r["p90_us"]) for r in rows
                         if r.get("family") == fam and r["method"] == method and r["cost"] == cost)
            if not pts:
                continue
            n, med, lo, hi = (np.array(x) for x in zip(*pts))
            ax.plot(n, med, style, color=color, marker="o", ms=3, label=label)
            ax.fill_between(n, lo, hi, color=color, alpha=0.15, lw=0)
        ax.set_yscale("log")
        ax.set_xlabel("degrees of freedom n")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("one control step [µs] (median, p10–p90)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    m = doc["machine"]
    fig.suptitle(f"Per-step cost against the number of joints (q, v, reference → τ, terms "
                 f"included) — {m['cpu']}, {m['cores']} cores", fontsize=10)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def json_safe(doc: dict) -> dict:
    """JSON-safe copy (numpy arrays to lists, numpy scalars to floats)."""
    return json.loads(json.dumps(doc, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def write_json(doc: dict, path: Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) + "\n")
