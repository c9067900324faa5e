"""The run: the C++ benchmark binary, the Python methods, the scaling study, the JSON document.

The C++ rows come from bench/bimanual_bench, which ``pip install .`` builds and installs with the
package as bimanual/bin/bimanual_bench (CMake option BIMANUAL_BUILD_BENCHMARKS); without it the
C++ rows and the scaling study are skipped, and the table says why. Its methods, each timed per
control step from the same (q, v, reference) to tau as the Python ones:

    pinocchio_terms_cpp             M, h, hand Jacobians and Jdot v alone: the unavoidable cost
    bimanual_cpp                    the library's Controller step
    kkt_cpp                         the QP in (a, tau, lambda), one dense KKT solve (Eigen LU)
    kkt_reduced_cpp                 the same with a = a_des substituted: (tau, lambda)
    proxsuite_cpp                   the (a, tau, lambda) QP with ProxSuite's dense solver,
                                    warm-started from the previous step
    limits_slack_cpp                the Controller step with torque limits that never bind
    limits_binding_cpp              ... with |tau_i| <= 97 % of the unlimited step's largest:
                                    a bound binds, the QP over the k internal forces
    proxsuite_limits_cpp            the (a, tau, lambda) QP with the same torque bounds
    bimanual_whole_body_cpp         WholeBodyController::tryStep: the only C++ method of the
                                    floating-base workloads (talos_standing, centauro_standing)

The QP is the one of :mod:`bimanual.bench.methods`. The scaling study times the C++ methods and
bimanual's Python call on two serial arms of growing length (:func:`workloads.chain_system`).
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import json
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import bimanual
from bimanual._core import InvalidArgumentError
from bimanual.bench import methods, output, whole_body
from bimanual.bench.rows import (
    REFERENCE_METHODS, Rows as _Rows, cpp_row as _cpp_row, finish_rows as _finish_rows,
    row as _row)
from bimanual.bench.terms import run_terms_binary
from bimanual.bench.output import TAU_TOLERANCE
from bimanual.bench.workloads import (
    CONTROL_PERIOD, KD, KP, ROBOTS, Workload, log, make_workload, write_workload)

#: Arm lengths (links per arm) of the scaling study.
SCALING_PLANAR = (3, 4, 5, 6, 8, 10, 12, 14, 16, 18, 20, 25, 30)  #: links per arm: n up to 60
SCALING_SPATIAL = (6, 7, 8, 10, 12, 14, 16, 18, 20, 25, 30)
MISSING_BINARY = (
    "the C++ benchmark binary bimanual/bin/bimanual_bench is not installed (`pip install .` "
    "builds it with the package, CMake option BIMANUAL_BUILD_BENCHMARKS=ON): reinstall the "
    "package, or give --binary PATH; timing the Python rows only")


def installed_binary() -> Path | None:
    """The benchmark binary that `pip install .` installs with the extension, if present."""
    candidate = Path(__file__).resolve().parents[1] / "bin" / "bimanual_bench"
    return candidate if candidate.is_file() and os.access(candidate, os.X_OK) else None


def _robots(text: str) -> list[str]:
    """The --robots list: comma-separated names, at least one, no empty entry."""
    names = [r.strip() for r in text.split(",")]
    if not names or any(not n for n in names):
        raise InvalidArgumentError(f"--robots: expected comma-separated workload names, e.g. "
                                   f"{','.join(ROBOTS)}, got {text!r}")
    return names


def _check_writable(flag: str, path: Path) -> None:
    """Before the run: the output file can be written (its folder made), else a bad input."""
    try:
        if path.is_dir():
            raise IsADirectoryError(21, "is a folder")
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a"):
            pass
    except OSError as e:
        raise InvalidArgumentError(f"{flag}: expected a file that can be written, got {str(path)!r} "
                                   f"({e.strerror or e})") from None


def find_binary(binary: str | None) -> tuple[Path | None, str]:
    """(the binary to run or None, what was found) for --binary PATH or the installed one."""
    if binary:
        path = Path(binary)
        if path.is_file() and os.access(path, os.X_OK):
            return path, f"C++ benchmark {path} (given)"
        raise InvalidArgumentError(f"--binary: expected an executable file, got {binary!r}")
    path = installed_binary()
    if path is None:
        return None, MISSING_BINARY
    return path, f"C++ benchmark {path} (installed with the package)"


#: The C++ methods of the scaling study (the limits rows are timed on the main workloads only).
SCALING_CPP_METHODS = ["pinocchio_terms_cpp", "bimanual_cpp", "bimanual_paper_route_cpp",
                       "kkt_cpp", "kkt_reduced_cpp", "proxsuite_cpp"]


def run_binary(binary: Path, workloads: list[Workload], folder: Path, repeats: int,
               methods: list[str] | None = None) -> dict:
    """Runs the C++ binary on the workloads; returns its JSON with tau arrays attached."""
    paths = [write_workload(w, folder) for w in workloads]
    out = folder / f"cpp_{workloads[0].name}.json"
    cmd = [str(binary), "--out", str(out), "--tau-dir", str(folder), "--repeats", str(repeats)]
    for p in paths:
        cmd += ["--workload", str(p)]
    if methods:
        cmd += ["--methods", ",".join(methods)]
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"bimanual_bench failed ({r.returncode}): {r.stderr.strip()}")
    result = json.loads(out.read_text())
    for w in result["workloads"]:
        for cost in ("torque", "contact_force"):
            f = folder / f"{w['name']}_{cost}.txt"
            if f.is_file():
                w.setdefault("tau", {})[cost] = np.loadtxt(f, ndmin=2)
    return result


def machine_info() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"cpu": cpu, "cores": os.cpu_count(), "os": platform.platform(),
            "python": platform.python_version()}
    try:
        info["load_average_at_start"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    return info


def _versions(cpp: dict | None, rows: list[dict], qp_backend: str | None) -> dict:
    v = {"bimanual": bimanual.__version__}
    for dist in ("pin", "proxsuite", "numpy", "qpsolvers"):
        try:
            v[dist] = md.version(dist)
        except md.PackageNotFoundError:
            v[dist] = None
    v["compiler"] = cpp.get("compiler") if cpp else None
    v["eigen"] = cpp.get("eigen") if cpp else None
    v["pinocchio_cpp"] = cpp.get("pinocchio") if cpp else None
    v["proxsuite_cpp"] = cpp.get("proxsuite") if cpp else None
    for r in rows:
        if r["method"] in output.TSID_METHODS and r.get("tsid_version"):
            v["tsid"] = r["tsid_version"]
            v["tsid_pin"] = r["tsid_pin_version"]
    if qp_backend:
        try:
            v[qp_backend] = md.version(qp_backend)
        except md.PackageNotFoundError:
            pass
    return v


#: What an older binary says of a format-2 workload, and what the table says instead.
OLD_BINARY = ("the C++ benchmark binary predates the floating-base workloads (workload format 2): "
              "rebuild it (`pip install .`, CMake option BIMANUAL_BUILD_BENCHMARKS=ON) or give "
              "--binary PATH")


def _time_whole_body(out: _Rows, w: Workload, binary: Path | None, folder: Path,
                     repeats: int, tsid_python: str | None) -> None:
    """The rows of a floating-base workload: WholeBodyController in C++ and Python, the same
    problem as a ProxSuite QP, TSID's own floating-base formulation."""
    name = "bimanual_whole_body_cpp"
    if binary is not None:
        try:
            out.cpp = run_binary(binary, [w], folder, repeats, [name])
            cw = out.cpp["workloads"][0]
            for m in cw["rows"]:
                out.rows.append(_cpp_row(w, m))
                if m["method"] == name and not m.get("skipped"):
                    out.reference_taus[(w.name, m["cost"])] = cw["tau"][m["cost"]]
        except (RuntimeError, OSError, ValueError) as e:
            reason = OLD_BINARY if "unknown format version" in str(e) else str(e)
            log(f"bench: the C++ binary failed on {w.name}: {reason}")
            out.rows.append(_row(w, name, "torque", None, "cpp", reason))
            out.skipped.append({"method": name, "robot": w.name, "reason": reason})
    py = [whole_body.bimanual_whole_body_method(w), whole_body.proxsuite_whole_body_method(w)]
    for m, res in zip(py, methods.time_interleaved(w.states, repeats, py)):
        out.rows.append(_row(w, m.method, m.cost, res, "python"))
        out.taus[len(out.rows) - 1] = res["tau"]
        if m.method == "bimanual_whole_body_python" and (w.name, m.cost) not in out.reference_taus:
            out.reference_taus[(w.name, m.cost)] = res["tau"]  # no C++: ours in Python
    try:
        res = whole_body.time_tsid_whole_body_python(w, repeats, tsid_python)
        out.rows.append(_row(w, "tsid_whole_body_python", None, res, "python"))
    except RuntimeError as e:
        out.rows.append(_row(w, "tsid_whole_body_python", None, None, "python", str(e)))
        out.skipped.append({"method": "tsid_whole_body_python", "robot": w.name,
                            "reason": str(e)})


def _time_robot(out: _Rows, w: Workload, binary: Path | None, folder: Path, repeats: int,
                qp_backend: str | None, tsid_python: str | None) -> None:
    """The rows of one robot: C++ (if the binary is there), Python (passes interleaved), TSID."""
    if w.whole_body:
        _time_whole_body(out, w, binary, folder, repeats, tsid_python)
        return
    if binary is not None:
        try:
            out.cpp = run_binary(binary, [w], folder, repeats)
            cw = out.cpp["workloads"][0]
            for m in cw["rows"]:
                out.rows.append(_cpp_row(w, m))
                if m["method"] == "bimanual_cpp" and not m.get("skipped"):
                    out.reference_taus[(w.name, m["cost"])] = cw["tau"][m["cost"]]
        except (RuntimeError, OSError, ValueError) as e:
            log(f"bench: the C++ binary failed on {w.name}: {e}")
            out.skipped.append({"method": "*_cpp", "robot": w.name, "reason": str(e)})
    py = [methods.pinocchio_python_method(w)]
    for cost in ("torque", "contact_force"):
        py += [methods.bimanual_python_method(w, cost), methods.proxsuite_python_method(w, cost)]
        if qp_backend is not None:
            py.append(methods.qpsolvers_python_method(w, cost, qp_backend))
    try:
        measured = methods.time_interleaved(w.states, repeats, py)
    except Exception as e:  # e.g. a qpsolvers back-end that fails: retry without it
        if qp_backend is None:
            raise
        log(f"bench: qpsolvers/{qp_backend} failed ({e}); timing without it")
        out.skipped.append({"method": f"{qp_backend}_python", "robot": w.name,
                            "reason": f"qpsolvers/{qp_backend} failed: {e}"})
        py = [m for m in py if not m.method.endswith(f"{qp_backend}_python")]
        measured = methods.time_interleaved(w.states, repeats, py)
    for m, res in zip(py, measured):
        out.rows.append(_row(w, m.method, m.cost, res, "python"))
        if res["tau"] is not None:
            out.taus[len(out.rows) - 1] = res["tau"]
            if m.method == "bimanual_python" and (w.name, m.cost) not in out.reference_taus:
                out.reference_taus[(w.name, m.cost)] = res["tau"]  # no C++: ours in Python
    try:
        out.rows.append(_row(w, "tsid_python", None,
                             methods.time_tsid_python(w, repeats, tsid_python), "python"))
    except RuntimeError as e:
        out.rows.append(_row(w, "tsid_python", None, None, "python", str(e)))
        out.skipped.append({"method": "tsid_python", "robot": w.name, "reason": str(e)})
    bound_file = folder / f"{w.name}_limits_bound.txt"
    if bound_file.is_file() and tsid_python and w.urdf is not None:  # the same torque bounds
        try:
            res = methods.time_tsid_python(w, repeats, tsid_python, np.loadtxt(bound_file, ndmin=1))
            out.rows.append(_row(w, "tsid_limits_python", "torque", res, "python"))
        except RuntimeError as e:
            out.rows.append(_row(w, "tsid_limits_python", "torque", None, "python", str(e)))


def _scaling_rows(binary: Path, folder: Path, fast: bool, states: int, repeats: int) -> list[dict]:
    """The C++ methods and bimanual's Python call on chains of growing length."""
    planar = SCALING_PLANAR[::5] if fast else SCALING_PLANAR
    spatial = SCALING_SPATIAL[::8] if fast else SCALING_SPATIAL
    rows: list[dict] = []
    for name in [f"planar_chain_{n}" for n in planar] + [f"spatial_chain_{n}" for n in spatial]:
        w = make_workload(name, states)
        family, links = name.rsplit("_", 1)
        cpp = run_binary(binary, [w], folder, repeats, SCALING_CPP_METHODS)
        (m,) = methods.time_interleaved(w.states, repeats,
                                        [methods.bimanual_python_method(w, "torque")])
        for r in [_cpp_row(w, c) for c in cpp["workloads"][0]["rows"]] + [
                _row(w, "bimanual_python", "torque", m, "python")]:
            r.update(family=family, links_per_arm=int(links))
            r.pop("note", None)
            rows.append(r)
    _finish_rows(rows, {}, {})
    return rows


def run_benchmark(robots=ROBOTS, n_states: int = 300, repeats: int = 10, scaling: bool = True,
                  scaling_states: int = 60, scaling_repeats: int = 5, use_cpp: bool = True,
                  binary: str | None = None, tsid_python: str | None = None,
                  fast: bool = False) -> dict:
    """The whole benchmark; returns the JSON document (tau arrays removed)."""
    wall0 = time.perf_counter()
    machine = machine_info()
    out = _Rows()
    bin_path: Path | None = None
    if use_cpp:
        bin_path, cpp_message = find_binary(binary)
        log("bench: " + cpp_message)
    else:
        cpp_message = "C++ rows disabled (--no-cpp)"
    if bin_path is None:
        out.skipped.append({"method": "*_cpp", "robot": "*", "reason": cpp_message})
    qp_backend, qp_message = methods.qpsolvers_backend()
    if qp_backend is None:
        out.skipped.append({"method": "<solver>_python (qpsolvers)", "robot": "*",
                            "reason": qp_message})
    workload_info = []
    scaling_rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="bimanual-bench-") as tmp:
        folder = Path(tmp)
        for name in robots:
            t0 = time.perf_counter()
            w = make_workload(name, n_states)
            workload_info.append({
                "robot": w.name, "n": w.n, "k": w.k, "states": len(w.states),
                "description": w.description, "control_period_s": CONTROL_PERIOD,
                "max_closure_error": w.closure_error,
                "max_constraint_velocity": w.constraint_velocity_error,
                **({"motion": w.extra["motion"]} if "motion" in w.extra else {}),
                "generation_s": time.perf_counter() - t0})
            log(f"bench: {name} (n = {w.n}, k = {w.k}): {len(w.states)} states, closure error "
                f"<= {w.closure_error:.1e}")
            start = len(out.rows)
            _time_robot(out, w, bin_path, folder, repeats, qp_backend, tsid_python)
            log(f"bench: {name} done in {time.perf_counter() - t0:.1f} s "
                f"({len(out.rows) - start} rows)")
        _finish_rows(out.rows, out.taus, out.reference_taus)
        terms = run_terms_binary(bin_path, robots, folder, repeats, out.skipped) if bin_path else None
        if scaling and bin_path is not None:
            t0 = time.perf_counter()
            scaling_rows = _scaling_rows(bin_path, folder, fast, scaling_states, scaling_repeats)
            log(f"bench: scaling ({len({r['robot'] for r in scaling_rows})} chains) done in "
                f"{time.perf_counter() - t0:.1f} s")
        elif scaling:
            out.skipped.append({"method": "scaling", "robot": "*", "reason": (
                "the scaling study times the C++ binary, which is unavailable")})
    doc = {
        "schema": "bimanual-bench/1",
        "machine": machine,
        "versions": _versions(out.cpp, out.rows, qp_backend),
        "conditions": {
            "fast": fast, "states_per_robot": n_states, "repeats": repeats,
            "timing": ("each control step timed on its own (C++ steady_clock, Python "
                       "perf_counter_ns, garbage collector off); median, p10, p90 over every "
                       "step of every repeat, after one warm-up pass"),
            "solve_us": "median of the part after the shared Pinocchio terms",
            "tau_agrees": (f"max |tau - tau_bimanual_cpp| / max(1, max |tau_bimanual_cpp|) <= "
                           f"{TAU_TOLERANCE:g} on every state (vs bimanual_python when the C++ "
                           f"binary is unavailable; on the floating-base workloads vs "
                           f"bimanual_whole_body_cpp, else bimanual_whole_body_python); null "
                           f"where no tau is compared"),
            "qp": ("x = (a, tau, lambda); equalities: M a + h = S^T tau + J^T lambda, "
                   "M_o (J_ob a + Jdot_ob v) + h_o = -G_o^T lambda, a = a_des (eq. 21); cost "
                   "1/2 tau^T tau (torque) or 1/2 lambda^T lambda (contact_force); kkt_reduced "
                   "substitutes a = a_des"),
            "whole_body_qp": ("the floating-base workloads: x = (a, tau, lambda_c); equalities: "
                              "M_hat a + h_hat = S^T tau + J_c^T lambda_c (S = [0 I], J_c the "
                              "stacked grasp and world-contact constraints), a = a_des of the "
                              "WholeBodyController; cost 1/2 tau^T tau"),
            "ratio_to_bimanual_cpp": ("median over bimanual_cpp's of the same robot and cost "
                                      "(bimanual_whole_body_cpp's on the floating-base "
                                      "workloads; rows without a cost: the torque cost)"),
            "proxsuite_eps_abs": methods.PROXSUITE_EPS_ABS,
            "object_gains": {"kp": KP, "kd": KD},
            "workloads": workload_info,
            "scaling": {"states": scaling_states, "repeats": scaling_repeats} if scaling else None,
            "cpp_binary": str(bin_path) if bin_path else None,
            "cpp_message": cpp_message,
            "cpp_build_s": 0.0,  # kept for the schema: the binary ships with the package
        },
        "rows": out.rows,
        "terms_algorithms": terms,
        "scaling": scaling_rows,
        "skipped": out.skipped,
    }
    doc["wall_time_s"] = time.perf_counter() - wall0
    return doc


def main(args: argparse.Namespace) -> int:
    """``bimanual bench`` (arguments parsed in bimanual.cli): run, print, plot, write the JSON.
    Exit status 1 if a compared tau disagrees or bimanual_cpp allocates in a step."""
    fast = bool(args.fast)
    for flag, value in (("--json", args.json), ("--plot", args.plot)):
        if value:
            _check_writable(flag, Path(value))
    if args.jobs is not None:
        log("bench: --jobs has no effect: the C++ benchmark binary ships with the package")
    tsid_python = args.tsid_python
    if args.setup_tsid:
        tsid_python = methods.setup_tsid()
    elif tsid_python is None:
        tsid_python = methods.default_tsid_python()
    doc = run_benchmark(
        robots=_robots(args.robots),
        n_states=args.states or (20 if fast else 300), repeats=args.repeats or (2 if fast else 10),
        scaling=not args.no_scaling, scaling_states=10 if fast else 60,
        scaling_repeats=2 if fast else 5, use_cpp=not args.no_cpp, binary=args.binary,
        tsid_python=tsid_python, fast=fast)
    plot = Path(args.plot) if args.plot else (
        Path(args.json).with_name("bench_scaling.png") if args.json else Path("bench_scaling.png"))
    if doc["scaling"]:
        plot.parent.mkdir(parents=True, exist_ok=True)
        written = output.plot_scaling(doc, plot)
        if written:
            doc["conditions"]["scaling_plot"] = str(written)
    doc = output.json_safe(doc)
    print(output.format_table(doc))
    if doc["scaling"]:
        print(f"\nscaling plot: {plot}")
    if args.json:
        output.write_json(doc, Path(args.json))
        print(f"wrote {args.json}")
    print(f"bench wall time {doc['wall_time_s']:.1f} s")
    status = 0
    bad = [r for r in doc["rows"] + doc["scaling"] if r.get("tau_agrees") is False]
    if bad:
        print("tau DISAGREES for: " + ", ".join(f"{r['robot']}/{r['method']}/{r['cost']}"
                                               for r in bad))
        status = 1
    allocating = [r for r in doc["rows"] + doc["scaling"] if r["method"] in REFERENCE_METHODS
                  and (r.get("allocations_per_step") or 0) > 0]
    if allocating:
        print("bimanual's C++ step ALLOCATES: " + ", ".join(
            f"{r['robot']}/{r['method']}/{r['cost']}: {r['allocations_per_step']:g}"
            for r in allocating))
        status = 1
    return status
