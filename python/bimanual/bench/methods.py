"""The methods timed from Python, each from the same (q, v, reference) to tau per control step.

    pinocchio_terms_python          M, h, hand Jacobians and Jdot v alone, with Pinocchio's Python
                                    API: the unavoidable cost
    bimanual_python                 one Controller.step call
    proxsuite_python                the (a, tau, lambda) QP with ProxSuite's dense solver,
                                    warm-started from the previous step
    <solver>_python                 the same QP through qpsolvers, when it is installed
    tsid_python                     TSID with the two hands as rigid contacts, in a separate
                                    interpreter (TSID's wheels pin another Pinocchio); it cannot
                                    hold a free object, so it solves a comparable-size problem,
                                    not the same one, and its tau is not compared

The floating-base workloads (TALOS and CENTAURO standing) have their own rows,
bimanual_whole_body_python, proxsuite_whole_body_python and tsid_whole_body_python
(:mod:`bimanual.bench.whole_body`).

The QP: arms' dynamics M a + h = S^T tau + J^T lambda (nv rows), object's dynamics
M_o (J_ob a + Jdot_ob v) + h_o = -G_o^T lambda (k rows), the motion a = a_des of eq. (21)
(nv rows; it satisfies the grasp constraint J_g a + Jdot_g v = 0, whose rows would be
redundant), and the cost 1/2 tau^T tau (torque) or 1/2 lambda^T lambda (contact force). The
Python rows build it as a Python user with bimanual's bindings would: the terms and a_des from
the Controller, only the QP's matrices in numpy (:class:`PythonQp`).
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from bimanual import Controller, CostKind, to_pinocchio
from bimanual.bench.workloads import KD, KP, State, Workload, _task_rows, log

#: ProxSuite's absolute accuracy (C++ and Python rows).
PROXSUITE_EPS_ABS = 1e-10
#: qpsolvers back-ends tried, in order, for the <solver>_python row (ProxSuite has its own row).
QPSOLVERS_BACKENDS = ("clarabel", "piqp", "daqp", "osqp", "quadprog", "cvxopt")


def quantiles(samples_ns) -> tuple[float, float, float]:
    """(median, p10, p90) [us] of samples in nanoseconds."""
    x = np.asarray(samples_ns, dtype=float) * 1e-3
    return (float(np.quantile(x, 0.5)), float(np.quantile(x, 0.1)), float(np.quantile(x, 0.9)))


@dataclass
class PyMethod:
    """A Python-side method: step(i, state) -> (tau or None, t_split_ns or None)."""

    method: str
    cost: str | None
    step: object
    info: object = None  # () -> dict of notes and extra numbers, after the timing
    split: bool = True  # False: solve_us is not measured (one call)


def time_interleaved(states, repeats: int, methods: list[PyMethod]) -> list[dict]:
    """Times every method on every state: for each repeat, each method in turn makes one pass
    through the states (after a warm-up pass), with the garbage collector off, as the C++ binary
    does. Alternating the passes spreads a changing machine load over all methods, while each
    pass runs in the steady state of its own method (its caches, its warm start)."""
    for m in methods:
        for i, s in enumerate(states):
            m.step(i, s)
    whole = [[] for _ in methods]
    solve = [[] for _ in methods]
    taus = [[None] * len(states) for _ in methods]
    clock = time.perf_counter_ns
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for r in range(repeats):
            for j, m in enumerate(methods):
                for i, s in enumerate(states):
                    t0 = clock()
                    tau, t1 = m.step(i, s)
                    t2 = clock()
                    whole[j].append(t2 - t0)
                    solve[j].append(t2 - (t1 if t1 is not None else t0))
                    if r == repeats - 1:
                        taus[j][i] = tau
    finally:
        if gc_was_enabled:
            gc.enable()
    out = []
    for j, m in enumerate(methods):
        med, p10, p90 = quantiles(whole[j])
        row = {"median_us": med, "p10_us": p10, "p90_us": p90,
               "solve_us": quantiles(solve[j])[0] if m.split else None,
               "samples": len(whole[j]),
               "tau": None if taus[j][0] is None else np.array(taus[j])}
        if m.info is not None:
            row.update(m.info())
        out.append(row)
    return out


def bimanual_python_method(w: Workload, cost: str) -> PyMethod:
    """One Controller.step call per control step."""
    kind = CostKind.TORQUE if cost == "torque" else CostKind.CONTACT_FORCE
    ctrl = Controller(w.system, cost=kind, kp=KP, kd=KD)
    args = [(s.q, s.v, w.pose_argument(s), s.v_des, s.vdot_des) for s in w.states]

    def step(i, s):
        return ctrl.step(*args[i]), None

    return PyMethod("bimanual_python", cost, step, split=False, info=lambda: {
        "note": "one Controller.step call (numpy in, numpy out); solve_us: not split"})


class PythonTerms:
    """M, h, hand Jacobians, Jdot v and hand placements from Pinocchio's Python API, as
    bimanual::computeRobotTerms computes them (LOCAL_WORLD_ALIGNED, linear part first)."""

    def __init__(self, system):
        self.model = to_pinocchio(system)
        self.model.gravity = pin.Motion(np.concatenate([system.gravity, np.zeros(3)]))
        self.data = self.model.createData()
        self.fa = self.model.getFrameId(system.frame_a)
        self.fb = self.model.getFrameId(system.frame_b)
        self.damping = np.array(system.damping)
        self.rows = _task_rows(system.k)
        self.zero = np.zeros(system.nv)

    def __call__(self, q, v):
        model, data, rows = self.model, self.data, self.rows
        pin.crba(model, data, q)
        M = np.triu(data.M) + np.triu(data.M, 1).T
        h = pin.nonLinearEffects(model, data, q, v) + self.damping * v
        pin.forwardKinematics(model, data, q, v, self.zero)
        pin.computeJointJacobians(model, data)
        out = [M, h]
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for f in (self.fa, self.fb):
            oMf = pin.updateFramePlacement(model, data, f)
            J = pin.getFrameJacobian(model, data, f, lwa)[rows]
            acc = pin.getFrameClassicalAcceleration(model, data, f, lwa).vector[rows]
            vel = pin.getFrameVelocity(model, data, f, lwa).vector[rows]
            out += [J, acc, vel, oMf.translation.copy(), oMf.rotation.copy()]
        return out


def pinocchio_python_method(w: Workload) -> PyMethod:
    terms = PythonTerms(w.system)

    def step(i, s):
        terms(s.q, s.v)
        return None, None

    return PyMethod("pinocchio_terms_python", None, step, split=False, info=lambda: {
        "note": "M, h, J_a, J_b, Jdot_i v with Pinocchio's Python API (as computeRobotTerms)"})


class PythonQp:
    """The (a, tau, lambda) QP at a state, its matrices assembled in numpy from the library's terms.

    x = (a (nv), tau (nu), lambda (2k)); H, g hold the cost, A x = b the equalities of the module
    docstring. M, h, J (eq. 1), M_o, h_o, J_ob, Jdot_ob v (eq. 2) and G_o (eq. 3) come from
    Controller.terms(), a_des from Controller.desired_acceleration (eq. 21).
    """

    def __init__(self, w: Workload, cost: str):
        s = w.system
        self.ctrl = Controller(s, kp=KP, kd=KD)
        self.poses = [w.pose_argument(st) for st in w.states]  # as Controller.step takes them
        self.k, self.nv, self.nu = s.k, s.nv, s.nu
        k, nv, nu = self.k, self.nv, self.nu
        self.off_tau, self.off_lambda = nv, nv + nu
        self.n_x, self.n_eq = nv + nu + 2 * k, nv + k + nv
        self.H = np.zeros((self.n_x, self.n_x))
        if cost == "torque":
            self.H[nv:nv + nu, nv:nv + nu] = np.eye(nu)
        else:
            self.H[nv + nu:, nv + nu:] = np.eye(2 * k)
        self.g = np.zeros(self.n_x)
        self.A = np.zeros((self.n_eq, self.n_x))
        self.b = np.zeros(self.n_eq)
        self.A[:nv, nv:nv + nu] = -np.array(s.actuation).T
        self.A[nv + k:, :nv] = np.eye(nv)

    def assemble(self, i: int, s: State) -> int:
        """Computes the terms at state i and fills A and b; returns perf_counter_ns() taken
        after the terms (the start of solve_us)."""
        ctrl, k, nv = self.ctrl, self.k, self.nv
        ctrl.compute_terms(s.q, s.v)
        t1 = time.perf_counter_ns()
        t = ctrl.terms()
        a_des = ctrl.desired_acceleration(self.poses[i], s.v_des, s.vdot_des)
        A, b, M_o = self.A, self.b, t["M_o"]
        A[:nv, :nv] = t["M"]
        A[:nv, self.off_lambda:] = -t["J"].T
        A[nv:nv + k, :nv] = M_o @ t["J_ob"]
        A[nv:nv + k, self.off_lambda:] = t["G_o"].T
        b[:nv] = -t["h"]
        b[nv:nv + k] = -(t["h_o"] + M_o @ t["Jdot_ob_v"])
        b[nv + k:] = a_des
        return t1

    def tau(self, x: np.ndarray) -> np.ndarray:
        return x[self.off_tau:self.off_tau + self.nu]

    def describe(self) -> str:
        return (f"({self.n_x} variables, {self.n_eq} equalities); terms, G_o and a_des of eq. (21) "
                f"from bimanual's Python API (Controller.compute_terms, terms(), "
                f"desired_acceleration), the QP's matrices in numpy; solve_us: after "
                f"compute_terms")


def proxsuite_dense_method(name: str, cost: str, qp_data, note) -> PyMethod:
    """ProxSuite's dense solver on the equality QP of `qp_data` (H, g, A, b filled by
    ``assemble(i, s)``, which returns the start of solve_us; ``tau(x)``), warm-started from the
    previous step; ``note(version, qp_us, iterations)`` says what was timed."""
    import proxsuite

    qp = proxsuite.proxqp.dense.QP(qp_data.n_x, qp_data.n_eq, 0)
    qp.settings.eps_abs = PROXSUITE_EPS_ABS
    qp.settings.eps_rel = 0.0
    qp.settings.verbose = False
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    state = {"init": False, "iterations": 0, "solves": 0, "failed": 0}
    solver_ns: list[int] = []  # the ProxSuite calls alone
    solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED

    def step(i, s):
        t1 = qp_data.assemble(i, s)
        t2 = time.perf_counter_ns()
        if not state["init"]:
            qp.init(qp_data.H, qp_data.g, qp_data.A, qp_data.b, None, None, None)
            state["init"] = True
        else:
            qp.update(H=qp_data.H, g=qp_data.g, A=qp_data.A, b=qp_data.b)
        qp.solve()
        solver_ns.append(time.perf_counter_ns() - t2)
        state["iterations"] += qp.results.info.iter
        state["solves"] += 1
        state["failed"] += qp.results.info.status != solved
        return qp_data.tau(qp.results.x).copy(), t1

    def info():
        it = state["iterations"] / max(1, state["solves"])
        qp_us = quantiles(solver_ns)[0]
        return {"mean_iterations": it, "not_solved": state["failed"], "qp_solver_us": qp_us,
                "n_variables": qp_data.n_x, "n_equalities": qp_data.n_eq,
                "note": note(proxsuite.__version__, qp_us, it)}

    return PyMethod(name, cost, step, info)


def proxsuite_python_method(w: Workload, cost: str) -> PyMethod:
    qp_data = PythonQp(w, cost)
    return proxsuite_dense_method(
        "proxsuite_python", cost, qp_data, lambda version, qp_us, it: (
            f"ProxSuite {version} dense QP in (a, tau, lambda) from Python "
            f"{qp_data.describe()}; eps_abs {PROXSUITE_EPS_ABS:g}, warm start; of the solve, the "
            f"ProxSuite calls (update + solve) take {qp_us:.1f} us (median); mean {it:.1f} "
            f"iterations"))


def qpsolvers_backend() -> tuple[str | None, str]:
    try:
        import qpsolvers
    except ImportError:
        return None, "qpsolvers is not installed (pip install qpsolvers clarabel)"
    for name in QPSOLVERS_BACKENDS:
        if name in qpsolvers.available_solvers:
            return name, f"qpsolvers {qpsolvers.__version__}, back-end {name}"
    return None, (f"qpsolvers is installed but none of {QPSOLVERS_BACKENDS} is "
                  f"(available: {qpsolvers.available_solvers})")


def qpsolvers_python_method(w: Workload, cost: str, backend: str) -> PyMethod:
    import qpsolvers

    qp_data = PythonQp(w, cost)
    options = {"clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12},
               "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 100000}}.get(backend, {})
    failed = [0]
    solver_ns: list[int] = []  # the solve_qp calls alone

    sparse = backend not in qpsolvers.dense_solvers  # e.g. clarabel takes CSC matrices only
    if sparse:
        from scipy.sparse import csc_matrix

    def step(i, s):
        t1 = qp_data.assemble(i, s)
        t2 = time.perf_counter_ns()
        H, A = (csc_matrix(qp_data.H), csc_matrix(qp_data.A)) if sparse else (qp_data.H, qp_data.A)
        x = qpsolvers.solve_qp(H, qp_data.g, A=A, b=qp_data.b, solver=backend, **options)
        solver_ns.append(time.perf_counter_ns() - t2)
        if x is None:
            failed[0] += 1
            return np.full(qp_data.nu, np.nan), t1
        return qp_data.tau(x), t1

    return PyMethod(f"{backend}_python", cost, step, lambda: {
        "not_solved": failed[0], "qp_solver_us": quantiles(solver_ns)[0],
        "note": (f"qpsolvers {qpsolvers.__version__}: solve_qp(solver={backend!r}) on the same "
                 f"(a, tau, lambda) QP {qp_data.describe()}; no warm start through this API"
                 f"{'; dense to CSC conversion included' if sparse else ''}")})


# --- TSID, in its own interpreter ---------------------------------------------------------------

#: TSID's newest binary wheels that work on CPython 3.11 here, with the Pinocchio they were built
#: against: TSID 1.10 and 1.9 need `libtsid`, which has no binary wheel (only a source build,
#: which crashes with pin 4.1), and tsid 1.7.1's wheel links libpinocchio 3.4.0 and the
#: urdfdom 4 / tinyxml2 10 that came with it. They must never share an environment with
#: bimanual's pin 4.1: they go into a virtual environment of their own (``--setup-tsid``).
TSID_REQUIREMENTS = ("tsid==1.7.1", "pin==3.4.0", "cmeel-urdfdom<5", "cmeel-tinyxml2<11")
TSID_SKIP_HINT = (
    "run `bimanual bench --setup-tsid` once (a separate virtual environment in the cache folder "
    "with " + " ".join(TSID_REQUIREMENTS) + " from binary wheels: TSID 1.10 and 1.9 need libtsid, "
    "which has no binary wheel, and TSID's wheels pin a Pinocchio other than bimanual's 4.1), or "
    "give --tsid-python PYTHON / BIMANUAL_TSID_PYTHON"
)
#: The timing loop that runs in TSID's interpreter, as a plain script (no bimanual there).
TSID_WORKER = Path(__file__).resolve().with_name("tsid_worker.py")


def cache_dir() -> Path:
    """BIMANUAL_CACHE_DIR, else $XDG_CACHE_HOME/bimanual or ~/.cache/bimanual."""
    root = os.environ.get("BIMANUAL_CACHE_DIR")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "bimanual"


def tsid_venv() -> Path:
    return cache_dir() / "tsid-venv"


def default_tsid_python() -> str | None:
    """BIMANUAL_TSID_PYTHON, else the interpreter of ``--setup-tsid``'s environment if present."""
    if os.environ.get("BIMANUAL_TSID_PYTHON"):
        return os.environ["BIMANUAL_TSID_PYTHON"]
    python = tsid_venv() / "bin" / "python"
    return str(python) if python.exists() else None


def setup_tsid() -> str:
    """Creates the separate virtual environment with TSID's binary wheels (never the current
    environment: TSID's wheels pin another Pinocchio). Returns its interpreter."""
    venv = tsid_venv()
    python = venv / "bin" / "python"
    if not python.exists():
        log(f"bench: creating {venv}")
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    log("bench: installing " + " ".join(TSID_REQUIREMENTS) + " (binary wheels only)")
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--only-binary=:all:",
                    *TSID_REQUIREMENTS], check=True)
    probe = subprocess.run(
        [str(python), "-I", "-c", "import pinocchio, tsid.tsid_pywrap as t; "
         "print(pinocchio.__version__, t.InverseDynamicsFormulationAccForce.__name__)"],
        capture_output=True, text=True)
    if probe.returncode != 0:
        raise RuntimeError(f"TSID does not import in {venv}: {probe.stderr.strip()[-500:]}")
    log(f"bench: TSID ready in {venv} (Pinocchio {probe.stdout.split()[0]})")
    return str(python)


def check_tsid_python(python: str | None) -> None:
    """Raises RuntimeError with the skip hint unless `python` is an interpreter that exists."""
    if not python:
        raise RuntimeError("TSID is not configured: " + TSID_SKIP_HINT)
    if not Path(python).exists():
        raise RuntimeError(f"TSID interpreter {python} does not exist: " + TSID_SKIP_HINT)


def run_tsid_worker(job: dict, python: str | None) -> dict:
    """Runs tsid_worker.py on `job` in TSID's interpreter `python`; returns its output. Raises
    RuntimeError with a reason (TSID not configured, the worker failed)."""
    check_tsid_python(python)
    with tempfile.TemporaryDirectory() as tmp:
        job_path, out = Path(tmp) / "job.json", Path(tmp) / "out.json"
        job_path.write_text(json.dumps(job))
        r = subprocess.run([python, "-I", str(TSID_WORKER), str(job_path), str(out)],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0 or not out.is_file():
            tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
            raise RuntimeError(f"TSID ({python}) failed with exit code {r.returncode}: "
                               + " | ".join(tail))
        return json.loads(out.read_text())


def tsid_timing(res: dict) -> dict:
    """The row's numbers from the worker's output (TSID's tau is never compared)."""
    med, p10, p90 = quantiles(res["whole_ns"])
    return {
        "median_us": med, "p10_us": p10, "p90_us": p90, "solve_us": quantiles(res["solve_ns"])[0],
        "samples": len(res["whole_ns"]), "tau": None, "tau_comparable": False,
        "tsid_version": res["tsid"], "tsid_pin_version": res["pin"],
        "n_variables": res["n_var"], "n_equalities": res["n_eq"], "n_inequalities": res["n_in"],
        "not_solved": res["failed"]}


def time_tsid_python(w: Workload, repeats: int, python: str | None,
                     tau_bounds: np.ndarray | None = None) -> dict:
    """Times TSID in `python` (a separate environment), with ``tau_bounds`` as its actuation
    bounds when given. Raises RuntimeError with a reason."""
    if w.urdf is None:
        raise RuntimeError("TSID loads robots from URDF; this model is built in code, and its "
                           "6-D contacts would be rank-deficient in a planar model")
    check_tsid_python(python)
    ctrl = Controller(w.system, kp=KP, kd=KD)
    states = []
    for s in w.states:
        ctrl.step(s.q, s.v, w.pose_argument(s), s.v_des, s.vdot_des)
        states.append({"q": s.q.tolist(), "v": s.v.tolist(), "a_des": ctrl.a_des.tolist()})
    res = run_tsid_worker({
        "urdf": w.urdf, "locked_joints": list(w.locked_joints),
        "joint_names": list(w.system.joint_names),
        "frames": [w.system.frame_a, w.system.frame_b], "states": states,
        "repeats": repeats,
        "tau_bounds": None if tau_bounds is None else np.asarray(tau_bounds).tolist()}, python)
    return {
        **tsid_timing(res),
        "note": (f"TSID {res['tsid']} (Pinocchio {res['pin']}, separate environment): both hands "
                 f"as rigid Contact6d (fixed in the world, friction pyramids), "
                 + ("the torque bounds of limits_binding_cpp as actuation bounds, "
                    if tau_bounds is not None else "") + f"joint-posture task "
                 f"tracking our a_des, eiquadprog-fast: {res['n_var']} variables, {res['n_eq']} "
                 f"equalities, {res['n_in']} inequalities. A comparable-size, not identical, "
                 f"problem (TSID cannot hold a free object): tau is not compared. solve_us: "
                 f"solver.solve + getActuatorForces after computeProblemData"),
    }
