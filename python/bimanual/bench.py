"""``bimanual bench``: the per-step cost of the analytic controller against QP whole-body control.

Answers, on this machine and in one run, how much a control step of [Shahbazi]'s analytic
controller costs next to the same problem solved as a QP (what TSID, OpenSoT or mc_rtc would
solve), for the paper's planar system, Baxter's two arms and TALOS's torso and arms (issue 5).

Workloads
    Each robot holds a box whose grasp placements are defined at a closing configuration (as
    :func:`bimanual.baxter_box_system` does). The states are a few hundred constraint-consistent
    (q, v) along a smooth motion of the closed chain: v = (I - J_g^+ J_g) u(t) with u(t) a sum of
    sinusoids, integrated with Pinocchio and projected back onto the closure manifold with a few
    Gauss-Newton steps. The reference of each state is the object's pose and velocity a few steps
    ahead on the same motion, so that the PD terms of eq. (21) are not zero.

Methods (every one timed per control step, from the same (q, v, reference) to tau)
    pinocchio_terms_cpp / _python   M, h, hand Jacobians and Jdot v alone: the unavoidable cost
    bimanual_cpp                    Controller::step from the C++ binary bench/bimanual_bench
    bimanual_python                 one Controller.step call
    kkt_cpp                         the QP in (a, tau, lambda), one dense KKT solve (Eigen LU)
    kkt_reduced_cpp                 the same with a = a_des substituted: (tau, lambda)
    proxsuite_cpp / _python         the (a, tau, lambda) QP with ProxSuite's dense solver,
                                    warm-started from the previous step
    <solver>_python                 the same QP through qpsolvers, when it is installed
    tsid_python                     TSID with the two hands as rigid contacts, in a separate
                                    interpreter (TSID's wheels pin another Pinocchio); it cannot
                                    hold a free object, so it solves a comparable-size problem,
                                    not the same one, and its tau is not compared
    The QP: arms' dynamics M a + h = S^T tau + J^T lambda (nv rows), object's dynamics
    M_o (J_ob a + Jdot_ob v) + h_o = -G_o^T lambda (k rows), the motion a = a_des of eq. (21)
    (nv rows; it satisfies the grasp constraint J_g a + Jdot_g v = 0, whose rows would be
    redundant), and the cost 1/2 tau^T tau (torque) or 1/2 lambda^T lambda (contact force).

Each row reports the whole step (median, p10, p90 over every step of every repeat), the part
after the shared Pinocchio terms (``solve_us``), heap allocations per step (C++ only), whether
tau agrees with bimanual_cpp on every state (max |dtau| / max(1, |tau|) <= 1e-6), and the ratios
to bimanual_cpp. ``--json FILE`` writes it all; the JSON schema (issue 5) only ever gains keys.
Rows whose cost does not apply (the Pinocchio terms, TSID) have ``"cost": null`` and are compared
with the torque-cost step; a value that was not measured is ``null``.

This module imports only the standard library and numpy at the top: ``python bench.py
--tsid-worker`` runs inside TSID's own virtual environment, where bimanual cannot be imported.
"""

from __future__ import annotations

import argparse
import gc
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: A tau agrees with bimanual_cpp's when max |dtau| / max(1, max |tau|) <= this on every state.
TAU_TOLERANCE = 1e-6
#: Control period of the generated motions [s] (the paper's 200 Hz).
CONTROL_PERIOD = 0.005
#: The reference of a state is the object's pose and velocity this many steps ahead.
REFERENCE_LOOKAHEAD = 3
#: Object PD gains of eq. (21) (the Controller's defaults).
KP, KD = 100.0, 20.0
#: ProxSuite's absolute accuracy (C++ and Python rows).
PROXSUITE_EPS_ABS = 1e-10
ROBOTS = ("planar", "baxter", "talos")
#: Arm lengths (links per arm) of the scaling study.
SCALING_PLANAR = (3, 4, 5, 6, 8, 10, 12, 14, 16, 18, 20)
SCALING_SPATIAL = (6, 7, 8, 10, 12, 14, 16, 18, 20)
BEGIN_MARKER = "<!-- bench:begin -->"
END_MARKER = "<!-- bench:end -->"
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


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ==================================================================================================
# Workloads
# ==================================================================================================


@dataclass
class State:
    q: np.ndarray  # (nq)
    v: np.ndarray  # (nv), J_g v = 0
    pose_des: np.ndarray  # (4, 4) object reference, world
    v_des: np.ndarray  # (k)
    vdot_des: np.ndarray  # (k)


@dataclass
class Workload:
    name: str
    system: object  # bimanual.SystemModel
    states: list[State]
    description: str
    #: For TSID: the URDF and the joints locked in it; None for models built in code.
    urdf: str | None = None
    locked_joints: tuple[str, ...] = ()
    #: Largest closure mismatch over the states [m, rad] and largest |J_g v|.
    closure_error: float = 0.0
    constraint_velocity_error: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.system.nv

    @property
    def k(self) -> int:
        return self.system.k

    def pose_argument(self, s: State):
        """pose_des as Controller.step takes it: z = (x, y, theta) planar, 4x4 spatial."""
        if self.k == 3:
            return np.array([s.pose_des[0, 3], s.pose_des[1, 3],
                             math.atan2(s.pose_des[1, 0], s.pose_des[0, 0])])
        return s.pose_des


def _box_inertia(mass: float, size) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def _hold_box(system, q: np.ndarray, mass: float, size) -> None:
    """Object midway between the hands at q, world orientation; q becomes the reference."""
    from bimanual import ObjectModel

    T_a, T_b = system.hand_poses(q)
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    system.object = ObjectModel.from_poses(mass, _box_inertia(mass, size), T_o, T_a, T_b)
    system.reference_configuration = q


#: TALOS's joints that are not its torso and arms (talos_reduced.urdf): locked at zero.
TALOS_LOCKED_JOINTS = tuple(
    [f"leg_{side}_{i}_joint" for side in ("left", "right") for i in range(1, 7)]
    + ["head_1_joint", "head_2_joint", "gripper_left_joint", "gripper_right_joint"]
)
#: TALOS holding posture: torso (2), left arm (7), right arm (7); hands ~0.7 m apart in front.
TALOS_Q_HOLD = np.array(
    [0.0, 0.1, -0.2, 0.25, 0.2, -1.6, 0.3, -0.2, 0.1, 0.2, -0.25, -0.2, -1.6, -0.3, -0.2, -0.1]
)


def talos_box_system(q: np.ndarray | None = None, mass: float = 2.0, size=(0.3, 0.6, 0.2)):
    """TALOS's torso and arms (n = 16, spatial) holding a box between the gripper base frames.

    Arm a is the right arm (``gripper_right_base_link``), arm b the left. Legs, head and
    grippers are locked at zero. Built like :func:`bimanual.baxter_box_system`.
    """
    from bimanual import ObjectModel, SystemModel, TaskSpace, example_robot_data_dir

    urdf = example_robot_data_dir() / "talos_data" / "robots" / "talos_reduced.urdf"
    system = SystemModel.from_urdf_file(
        str(urdf), "gripper_right_base_link", "gripper_left_base_link", TaskSpace.SPATIAL,
        ObjectModel(), list(TALOS_LOCKED_JOINTS))
    _hold_box(system, TALOS_Q_HOLD.copy() if q is None else np.asarray(q, float), mass, size)
    return system


def chain_system(links_per_arm: int, spatial: bool, seed: int = 0):
    """Two serial arms of ``links_per_arm`` revolute joints each, built in code with Pinocchio.

    Planar (k = 3): joints about z, links along x, gravity along -y, bases at x = +-0.3 m.
    Spatial (k = 6): joint axes cycling z, y, x, gravity along -z. Each arm is 1 m long and
    weighs 6 kg, split evenly over its links (thin rods). The object (1 kg box) is defined
    midway between the hands at a seeded generic configuration (the chain closes there).
    """
    import pinocchio as pin

    from bimanual import ObjectModel, TaskSpace, from_pinocchio

    n = int(links_per_arm)
    length, arm_mass = 1.0 / n, 6.0 / n
    model = pin.Model()
    axes = [pin.JointModelRZ, pin.JointModelRY, pin.JointModelRX]
    rng = np.random.default_rng(seed + 1000 * n + (1 if spatial else 0))
    q = []
    for side, base_x, sign in (("a", 0.3, 1.0), ("b", -0.3, -1.0)):
        parent = 0
        placement = pin.SE3(pin.utils.rotate("z", math.pi / 2), np.array([base_x, 0.0, 0.0]))
        for j in range(n):
            joint = (axes[j % 3] if spatial else pin.JointModelRZ)()
            jid = model.addJoint(parent, joint, placement, f"{side}_joint{j + 1}")
            rod = arm_mass * length * length / 12.0
            inertia = pin.Inertia(arm_mass, np.array([length / 2, 0.0, 0.0]),
                                  np.diag([1e-4, rod + 1e-4, rod + 1e-4]))
            model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
            placement = pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
            parent = jid
            # Arms that curl towards each other, with a seeded perturbation (generic rank).
            bend = sign * (0.3 if j == 0 else 1.6 / n)
            q.append(bend + rng.uniform(-0.25, 0.25) if (spatial or j > 0) else bend)
        model.addFrame(pin.Frame(f"{side}_hand", parent, placement, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81, 0, 0, 0]) if spatial
                               else np.array([0.0, -9.81, 0.0, 0, 0, 0]))
    space = TaskSpace.SPATIAL if spatial else TaskSpace.PLANAR
    system = from_pinocchio(model, "a_hand", "b_hand", space, ObjectModel())
    system.gravity = model.gravity.linear
    _hold_box(system, np.array(q), 1.0, (0.2, 0.2, 0.2))
    return system


def _skew(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def _task_rows(k: int):
    return np.array([0, 1, 5]) if k == 3 else np.arange(6)


def closed_chain_states(system, n_states: int, seed: int = 0, dt: float = CONTROL_PERIOD,
                        speed: float = 0.4):
    """Constraint-consistent states along a smooth motion of the closed chain.

    u(t) = speed * (sin(2 pi f1 t + phi1) + 0.5 sin(2 pi f2 t + phi2)) per joint [rad/s] (seeded
    frequencies 0.3-1 Hz and phases); v = (I - J_g^+ J_g) u; q integrates v (Pinocchio) and is
    projected back onto the closure with Gauss-Newton steps on the pose mismatch of hand a from
    the object seen through hand b. Returns (states, max closure error, max |J_g v|).
    """
    import pinocchio as pin

    from bimanual import Controller
    from bimanual.systems import to_pinocchio

    model = to_pinocchio(system)
    ctrl = Controller(system)
    obj = system.object
    b_to_a = np.linalg.inv(obj.grasp_b) @ obj.grasp_a  # hand b frame -> hand a frame
    k, nv = system.k, system.nv
    rows = _task_rows(k)
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.3, 1.0, (2, nv))
    phi = rng.uniform(0.0, 2.0 * math.pi, (2, nv))
    zero_v = np.zeros(nv)

    def closure(q):
        ctrl.compute_terms(q, zero_v)
        t = ctrl.terms()
        T_b = np.eye(4)
        T_b[:3, :3], T_b[:3, 3] = t["R_b"], t["p_b"]
        T_a_star = T_b @ b_to_a
        e6 = np.concatenate([t["p_a"] - T_a_star[:3, 3],
                             pin.log3(t["R_a"] @ T_a_star[:3, :3].T)])
        return e6[rows], t["J_g"]

    q = np.array(system.reference_configuration, dtype=float)
    raw = []
    closure_max = 0.0
    jgv_max = 0.0
    total = n_states + 2 * REFERENCE_LOOKAHEAD + 2
    for i in range(total):
        for _ in range(6):  # Gauss-Newton onto the closure manifold
            e, J_g = closure(q)
            if np.max(np.abs(e)) < 1e-13:
                break
            q = pin.integrate(model, q, -np.linalg.lstsq(J_g, e, rcond=None)[0])
        e, J_g = closure(q)
        closure_max = max(closure_max, float(np.max(np.abs(e))))
        t_s = i * dt
        u = speed * (np.sin(2 * math.pi * f[0] * t_s + phi[0])
                     + 0.5 * np.sin(2 * math.pi * f[1] * t_s + phi[1]))
        v = u - np.linalg.pinv(J_g) @ (J_g @ u)
        ctrl.compute_terms(q, v)
        t = ctrl.terms()
        jgv_max = max(jgv_max, float(np.max(np.abs(t["J_g"] @ v))))
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
        raw.append((q.copy(), v.copy(), pose, np.array(t["v_o"])))
        q = pin.integrate(model, q, v * dt)
    states = []
    L = REFERENCE_LOOKAHEAD
    for i in range(1, n_states + 1):
        q_i, v_i, _, _ = raw[i]
        _, _, pose_ref, v_ref = raw[i + L]
        vdot_ref = (raw[i + L + 1][3] - raw[i + L - 1][3]) / (2 * dt)
        if k == 3:  # the planar reference as ObjectReference.planar builds it
            theta = math.atan2(pose_ref[1, 0], pose_ref[0, 0])
            c, s = math.cos(theta), math.sin(theta)
            pose_ref = np.array([[c, -s, 0, pose_ref[0, 3]], [s, c, 0, pose_ref[1, 3]],
                                 [0, 0, 1, 0.0], [0, 0, 0, 1.0]])
        states.append(State(q_i, v_i, pose_ref, v_ref, vdot_ref))
    return states, closure_max, jgv_max


def make_workload(name: str, n_states: int, seed: int = 0) -> Workload:
    """One of ROBOTS, or "planar_chain_<links>" / "spatial_chain_<links>" (scaling study)."""
    from bimanual import baxter_box_system, example_robot_data_dir, paper_planar_system
    from bimanual.systems import BAXTER_LOCKED_JOINTS

    urdf, locked = None, ()
    if name == "planar":
        system = paper_planar_system()
        desc = "[Shahbazi] section IV: two planar 3-link arms, 2 kg object"
    elif name == "baxter":
        system = baxter_box_system()
        desc = "Baxter's two 7-DoF arms (example-robot-data), 2 kg box between the grippers"
        urdf = str(example_robot_data_dir() / "baxter_description" / "urdf" / "baxter.urdf")
        locked = tuple(BAXTER_LOCKED_JOINTS)
    elif name == "talos":
        system = talos_box_system()
        desc = ("TALOS torso (2) and arms (2 x 7) from example-robot-data, legs, head and "
                "grippers locked; 2 kg box between the gripper base frames")
        urdf = str(example_robot_data_dir() / "talos_data" / "robots" / "talos_reduced.urdf")
        locked = TALOS_LOCKED_JOINTS
    elif name.startswith(("planar_chain_", "spatial_chain_")):
        spatial = name.startswith("spatial")
        links = int(name.rsplit("_", 1)[1])
        system = chain_system(links, spatial, seed)
        desc = f"two {'spatial' if spatial else 'planar'} serial arms of {links} links"
    else:
        from bimanual import InvalidArgumentError

        raise InvalidArgumentError(
            f"robot: expected one of {ROBOTS} or planar_chain_<n> / spatial_chain_<n>, got {name!r}")
    states, closure_max, jgv_max = closed_chain_states(system, n_states, seed)
    return Workload(name, system, states, desc, urdf, locked, closure_max, jgv_max)


def _write_workload(w: Workload, folder: Path) -> Path:
    """The text file bench/bimanual_bench.cpp reads (keys, then numbers, row-major)."""
    s = w.system
    archive = folder / f"{w.name}.robot.txt"
    archive.write_text(s.serialized_robot())
    k = s.k

    def nums(x) -> str:
        return " ".join(repr(float(v)) for v in np.asarray(x, dtype=float).ravel())

    obj = s.object
    lines = [
        "bimanual-bench-workload 1",
        f"name {w.name}",
        f"robot_archive {archive}",
        f"frames {s.frame_a} {s.frame_b}",
        f"task_space {'planar' if k == 3 else 'spatial'}",
        f"sizes {s.nq} {s.nv} {s.nu}",
        f"object_mass {obj.mass!r}",
        f"object_inertia {nums(obj.inertia)}",
        f"grasp_a {nums(obj.grasp_a)}",
        f"grasp_b {nums(obj.grasp_b)}",
        f"gravity {nums(s.gravity)}",
        f"damping {nums(s.damping)}",
        f"actuation {nums(s.actuation)}",
        f"reference_configuration {nums(s.reference_configuration)}",
        f"kp {nums(KP * np.eye(k))}",
        f"kd {nums(KD * np.eye(k))}",
        f"states {len(w.states)}",
    ]
    for st in w.states:
        lines.append(" ".join([nums(st.q), nums(st.v), nums(st.pose_des[:3, 3]),
                               nums(st.pose_des[:3, :3]), nums(st.v_des), nums(st.vdot_des)]))
    lines.append("end")
    path = folder / f"{w.name}.workload.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


# ==================================================================================================
# The C++ binary: found or built on demand in the user's cache folder
# ==================================================================================================


def source_dir() -> Path | None:
    """The project's sources (with bench/), or None for an installed wheel without them."""
    candidates = []
    if os.environ.get("BIMANUAL_SOURCE_DIR"):
        candidates.append(Path(os.environ["BIMANUAL_SOURCE_DIR"]))
    candidates.append(Path(__file__).resolve().parents[2])  # an editable install or a clone
    candidates.append(Path.cwd())  # `bimanual bench` run from the root of a clone
    for c in candidates:
        if (c / "bench" / "bimanual_bench.cpp").is_file() and (c / "CMakeLists.txt").is_file():
            return c
    return None


def cache_dir() -> Path:
    root = os.environ.get("BIMANUAL_CACHE_DIR")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "bimanual"


def _cmeel_prefixes() -> list[str]:
    return sorted({str(Path(p) / "cmeel.prefix") for p in sys.path
                   if p and (Path(p) / "cmeel.prefix").is_dir()})


def installed_binary() -> Path | None:
    """The benchmark binary that `pip install .` builds with the extension, if present."""
    candidate = Path(__file__).resolve().parent / "bin" / "bimanual_bench"
    return candidate if candidate.is_file() and os.access(candidate, os.X_OK) else None


def build_binary(jobs: int = 2) -> tuple[Path | None, str, float]:
    """Configure (once) and build bench/bimanual_bench in the cache folder; ninja/make rebuild
    only what changed. Returns (binary or None, message, seconds spent)."""
    src = source_dir()
    if src is None:
        return None, ("the C++ sources are not available (an installed wheel does not contain "
                      "them; set BIMANUAL_SOURCE_DIR to a clone): timing the Python rows only"), 0.0
    cmake = shutil.which("cmake")
    if cmake is None:
        return None, "cmake was not found on PATH: timing the Python rows only", 0.0
    key = hashlib.sha1(f"{src.resolve()}|{sys.executable}".encode()).hexdigest()[:12]
    build = cache_dir() / "bench-build" / key
    build.mkdir(parents=True, exist_ok=True)
    log = build / "build.log"
    t0 = time.perf_counter()
    with open(log, "w") as out:
        if not (build / "CMakeCache.txt").is_file():
            _log(f"bench: configuring the C++ benchmark in {build} (sources {src})")
            cmd = [cmake, "-S", str(src), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                   "-DBIMANUAL_BUILD_BENCHMARKS=ON", "-DBIMANUAL_BUILD_TESTS=OFF",
                   "-DBIMANUAL_BUILD_EXAMPLES=OFF", f"-DPython_EXECUTABLE={sys.executable}",
                   "-DCMAKE_PREFIX_PATH=" + ";".join(_cmeel_prefixes())]
            if shutil.which("ninja"):
                cmd += ["-G", "Ninja"]
            if subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT).returncode != 0:
                shutil.rmtree(build / "CMakeCache.txt", ignore_errors=True)
                (build / "CMakeCache.txt").unlink(missing_ok=True)
                return None, f"configuring the C++ benchmark failed (see {log})", 0.0
        _log(f"bench: building bimanual_bench ({jobs} jobs; the first build of the core takes "
             f"minutes, later ones only recompile what changed); log {log}")
        r = subprocess.run([cmake, "--build", str(build), "--target", "bimanual_bench",
                            "--parallel", str(jobs)], stdout=out, stderr=subprocess.STDOUT)
    seconds = time.perf_counter() - t0
    binary = build / "bench" / "bimanual_bench"
    if r.returncode != 0 or not binary.is_file():
        tail = log.read_text(errors="replace").splitlines()[-15:]
        return None, "building the C++ benchmark failed:\n  " + "\n  ".join(tail), seconds
    return binary, f"C++ benchmark {binary} (built/checked in {seconds:.1f} s)", seconds


def run_binary(binary: Path, workloads: list[Workload], folder: Path, repeats: int,
               methods: list[str] | None = None) -> dict:
    """Runs the C++ binary on the workloads; returns its JSON with tau arrays attached."""
    paths = [_write_workload(w, folder) for w in workloads]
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


# ==================================================================================================
# Python-side methods
# ==================================================================================================


def _quantiles(samples_ns) -> tuple[float, float, float]:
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
        med, p10, p90 = _quantiles(whole[j])
        row = {"median_us": med, "p10_us": p10, "p90_us": p90,
               "solve_us": _quantiles(solve[j])[0] if m.split else None,
               "samples": len(whole[j]),
               "tau": None if taus[j][0] is None else np.array(taus[j])}
        if m.info is not None:
            row.update(m.info())
        out.append(row)
    return out


def _cost_kind(cost: str):
    from bimanual import CostKind

    return CostKind.TORQUE if cost == "torque" else CostKind.CONTACT_FORCE


def bimanual_python_method(w: Workload, cost: str) -> PyMethod:
    """One Controller.step call per control step."""
    from bimanual import Controller

    ctrl = Controller(w.system, cost=_cost_kind(cost), kp=KP, kd=KD)
    args = [(s.q, s.v, w.pose_argument(s), s.v_des, s.vdot_des) for s in w.states]

    def step(i, s):
        return ctrl.step(*args[i]), None

    return PyMethod("bimanual_python", cost, step, split=False, info=lambda: {
        "note": "one Controller.step call (numpy in, numpy out); solve_us: not split"})


class PythonTerms:
    """M, h, hand Jacobians, Jdot v and hand placements from Pinocchio's Python API, as
    bimanual::computeRobotTerms computes them (LOCAL_WORLD_ALIGNED, linear part first)."""

    def __init__(self, system):
        import pinocchio as pin
        from bimanual.systems import to_pinocchio

        self.pin = pin
        self.model = to_pinocchio(system)
        self.model.gravity = pin.Motion(np.concatenate([system.gravity, np.zeros(3)]))
        self.data = self.model.createData()
        self.fa = self.model.getFrameId(system.frame_a)
        self.fb = self.model.getFrameId(system.frame_b)
        self.damping = np.array(system.damping)
        self.rows = _task_rows(system.k)
        self.zero = np.zeros(system.nv)

    def __call__(self, q, v):
        pin, model, data, rows = self.pin, self.model, self.data, self.rows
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
    """(q, v, reference) -> tau: Pinocchio's Python API for the terms, numpy for the grasp
    (eqs. 2-7), the object's dynamics and a_des of eq. (21), then the (a, tau, lambda) QP."""

    def __init__(self, w: Workload, cost: str):
        s = w.system
        self.terms = PythonTerms(s)
        self.k, self.nv, self.nu = s.k, s.nv, s.nu
        k, nv, nu = self.k, self.nv, self.nu
        self.spatial = k == 6
        self.rows = _task_rows(k)
        obj = s.object
        self.mass = obj.mass
        self.inertia = np.array(obj.inertia)
        self.grasp_b_inv = np.linalg.inv(obj.grasp_b)
        self.gravity = np.array(s.gravity)
        self.Kp, self.Kd = KP * np.eye(k), KD * np.eye(k)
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

    def _lever(self, p):
        G = np.eye(6)
        G[:3, 3:] = _skew(p)
        return G if self.spatial else G[np.ix_(self.rows, self.rows)]

    def _lever_rate(self, p):
        G = np.zeros((6, 6))
        G[:3, 3:] = _skew(p)
        return G if self.spatial else G[np.ix_(self.rows, self.rows)]

    def _linear(self, x):
        return x[:3] if self.spatial else np.array([x[0], x[1], 0.0])

    def update(self, s: State, t) -> None:
        """Fills A and b at the state from the terms t. Eqs. (2)-(7), (21)."""
        M, h, J_a, Jd_a, v_a, p_a, R_a, J_b, Jd_b, v_b, p_b, R_b = t
        k, nv = self.k, self.nv
        T_b = np.eye(4)
        T_b[:3, :3], T_b[:3, 3] = R_b, p_b
        T_o = T_b @ self.grasp_b_inv  # eq. (4) through hand b
        p_o, R_o = T_o[:3, 3], T_o[:3, :3]
        p_oa, p_ob = p_o - p_a, p_o - p_b
        G_ob_inv = self._lever(-p_ob)
        v_o = G_ob_inv @ v_b  # eq. (5)
        w_o = v_o[3:] if self.spatial else np.array([0.0, 0.0, v_o[2]])
        pdot_o, pdot_a, pdot_b = self._linear(v_o), self._linear(v_a), self._linear(v_b)
        J_ob = G_ob_inv @ J_b
        Jd_ob_v = G_ob_inv @ (Jd_b - self._lever_rate(pdot_o - pdot_b) @ v_o)
        G_ab = self._lever(p_b - p_a)
        J_g = J_a - G_ab @ J_b  # eq. (7)
        Jd_g_v = Jd_a - self._lever_rate(pdot_b - pdot_a) @ v_b - G_ab @ Jd_b
        G_o = np.vstack([self._lever(p_oa), self._lever(p_ob)])
        # Object's inertia and bias, eq. (2).
        m = self.mass
        if self.spatial:
            I_w = R_o @ self.inertia @ R_o.T
            M_o = np.zeros((6, 6))
            M_o[:3, :3] = m * np.eye(3)
            M_o[3:, 3:] = I_w
            h_o = np.concatenate([-m * self.gravity, np.cross(w_o, I_w @ w_o)])
        else:
            M_o = np.diag([m, m, self.inertia[2, 2]])
            h_o = np.array([-m * self.gravity[0], -m * self.gravity[1], 0.0])
        # a_des, eq. (21): pose error, PD, minimum-norm joint acceleration.
        if self.spatial:
            e = np.concatenate([s.pose_des[:3, 3] - p_o,
                                self.terms.pin.log3(s.pose_des[:3, :3] @ R_o.T)])
        else:
            th_des = math.atan2(s.pose_des[1, 0], s.pose_des[0, 0])
            th = math.atan2(R_o[1, 0], R_o[0, 0])
            e = np.array([s.pose_des[0, 3] - p_o[0], s.pose_des[1, 3] - p_o[1],
                          math.remainder(th_des - th, 2 * math.pi)])
        a_o = s.vdot_des + self.Kd @ (s.v_des - v_o) + self.Kp @ e
        K = np.vstack([J_g, J_ob])
        rhs = np.concatenate([-Jd_g_v, a_o - Jd_ob_v])
        a_des = K.T @ np.linalg.solve(K @ K.T, rhs)
        A, b = self.A, self.b
        A[:nv, :nv] = M
        A[:nv, self.off_lambda:] = -np.vstack([J_a, J_b]).T
        A[nv:nv + k, :nv] = M_o @ J_ob
        A[nv:nv + k, self.off_lambda:] = G_o.T
        b[:nv] = -h
        b[nv:nv + k] = -(h_o + M_o @ Jd_ob_v)
        b[nv + k:] = a_des


def proxsuite_python_method(w: Workload, cost: str) -> PyMethod:
    import proxsuite

    qp_data = PythonQp(w, cost)
    qp = proxsuite.proxqp.dense.QP(qp_data.n_x, qp_data.n_eq, 0)
    qp.settings.eps_abs = PROXSUITE_EPS_ABS
    qp.settings.eps_rel = 0.0
    qp.settings.verbose = False
    qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    state = {"init": False, "iterations": 0, "solves": 0, "failed": 0}
    solver_ns: list[int] = []  # the ProxSuite calls alone
    solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED

    def step(i, s):
        t = qp_data.terms(s.q, s.v)
        t1 = time.perf_counter_ns()
        qp_data.update(s, t)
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
        return qp.results.x[qp_data.off_tau:qp_data.off_tau + qp_data.nu].copy(), t1

    def info():
        it = state["iterations"] / max(1, state["solves"])
        qp_us = _quantiles(solver_ns)[0]
        return {"mean_iterations": it, "not_solved": state["failed"], "qp_solver_us": qp_us,
                "note": (f"ProxSuite {proxsuite.__version__} dense QP in (a, tau, lambda) from "
                         f"Python ({qp_data.n_x} variables, {qp_data.n_eq} equalities, eps_abs "
                         f"{PROXSUITE_EPS_ABS:g}, warm start); terms with Pinocchio's Python "
                         f"API, grasp and eq. (21) in numpy; of the solve, the ProxSuite calls "
                         f"(update + solve) take {qp_us:.1f} us (median); mean {it:.1f} "
                         f"iterations")}

    return PyMethod("proxsuite_python", cost, step, info)


#: qpsolvers back-ends tried, in order, for the <solver>_python row (ProxSuite has its own row).
QPSOLVERS_BACKENDS = ("clarabel", "piqp", "daqp", "osqp", "quadprog", "cvxopt")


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
        t = qp_data.terms(s.q, s.v)
        t1 = time.perf_counter_ns()
        qp_data.update(s, t)
        t2 = time.perf_counter_ns()
        H, A = (csc_matrix(qp_data.H), csc_matrix(qp_data.A)) if sparse else (qp_data.H, qp_data.A)
        x = qpsolvers.solve_qp(H, qp_data.g, A=A, b=qp_data.b, solver=backend, **options)
        solver_ns.append(time.perf_counter_ns() - t2)
        if x is None:
            failed[0] += 1
            return np.full(qp_data.nu, np.nan), t1
        return x[qp_data.off_tau:qp_data.off_tau + qp_data.nu], t1

    return PyMethod(f"{backend}_python", cost, step, lambda: {
        "not_solved": failed[0], "qp_solver_us": _quantiles(solver_ns)[0],
        "note": (f"qpsolvers {qpsolvers.__version__}: solve_qp(solver={backend!r}) on the same "
                 f"(a, tau, lambda) QP (no warm start through this API"
                 f"{'; dense to CSC conversion included' if sparse else ''})")})


# --- TSID, in its own interpreter ------------------------------------------------------------------


def _tsid_worker(in_path: str, out_path: str) -> None:
    """Runs in TSID's virtual environment (no bimanual there): times TSID on the workload."""
    import pinocchio as pin

    try:
        import tsid
        tsid.InverseDynamicsFormulationAccForce  # noqa: B018  (wheels without __init__)
    except (ImportError, AttributeError):
        import tsid.tsid_pywrap as tsid  # TSID 1.7.1's wheel has no package __init__

    job = json.loads(Path(in_path).read_text())
    full = pin.buildModelFromUrdf(job["urdf"])
    locked = [full.getJointId(n) for n in job["locked_joints"]]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    names = list(model.names)[1:]
    if names != job["joint_names"]:
        raise RuntimeError(f"TSID's reduced model has joints {names}, bimanual's {job['joint_names']}")
    robot = tsid.RobotWrapper(model, tsid.FIXED_BASE_SYSTEM, False)
    formulation = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
    q0 = np.array(job["states"][0]["q"])
    v0 = np.zeros(robot.nv)
    formulation.computeProblemData(0.0, q0, v0)
    data = formulation.data()
    half = 0.03  # a 6 cm square contact surface in each hand frame
    points = np.array([[half, half, -half, -half], [half, -half, half, -half], [0, 0, 0, 0.0]])
    contacts = []
    for frame in job["frames"]:
        c = tsid.Contact6d(f"contact_{frame}", robot, frame, points, np.array([0, 0, 1.0]),
                           1.0, 0.0, 1.0e4)
        c.setKp(np.zeros(6))
        c.setKd(np.zeros(6))
        c.setReference(robot.framePosition(data, robot.model().getFrameId(frame)))
        formulation.addRigidContact(c, 1e-5)
        contacts.append(c)
    posture = tsid.TaskJointPosture("posture", robot)
    posture.setKp(np.zeros(robot.nv))
    posture.setKd(np.zeros(robot.nv))
    formulation.addMotionTask(posture, 1.0, 1, 0.0)
    sample = tsid.TrajectorySample(robot.nv)
    solver = tsid.SolverHQuadProgFast("eiquadprog-fast")
    solver.resize(formulation.nVar, formulation.nEq, formulation.nIn)
    states = [(np.array(s["q"]), np.array(s["v"]), np.array(s["a_des"])) for s in job["states"]]

    def step(st):
        q, v, a_des = st
        sample.value(q)
        sample.derivative(v)
        sample.second_derivative(a_des)
        posture.setReference(sample)
        hqp = formulation.computeProblemData(0.0, q, v)
        t1 = time.perf_counter_ns()
        sol = solver.solve(hqp)
        return formulation.getActuatorForces(sol), t1, sol.status

    for st in states:
        step(st)
    whole, solve, failed = [], [], 0
    gc.disable()
    for _ in range(job["repeats"]):
        for st in states:
            t0 = time.perf_counter_ns()
            _, t1, status = step(st)
            t2 = time.perf_counter_ns()
            whole.append(t2 - t0)
            solve.append(t2 - t1)
            failed += status != 0
    gc.enable()
    import importlib.metadata as md

    Path(out_path).write_text(json.dumps({
        "whole_ns": whole, "solve_ns": solve, "failed": failed,
        "n_var": formulation.nVar, "n_eq": formulation.nEq, "n_in": formulation.nIn,
        "tsid": md.version("tsid"), "pin": pin.__version__,
        "python": platform.python_version()}))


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
        _log(f"bench: creating {venv}")
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    _log("bench: installing " + " ".join(TSID_REQUIREMENTS) + " (binary wheels only)")
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--only-binary=:all:",
                    *TSID_REQUIREMENTS], check=True)
    probe = subprocess.run(
        [str(python), "-I", "-c", "import pinocchio, tsid.tsid_pywrap as t; "
         "print(pinocchio.__version__, t.InverseDynamicsFormulationAccForce.__name__)"],
        capture_output=True, text=True)
    if probe.returncode != 0:
        raise RuntimeError(f"TSID does not import in {venv}: {probe.stderr.strip()[-500:]}")
    _log(f"bench: TSID ready in {venv} (Pinocchio {probe.stdout.split()[0]})")
    return str(python)


def time_tsid_python(w: Workload, repeats: int, python: str | None) -> dict:
    """Times TSID in `python` (a separate environment). Raises RuntimeError with a reason."""
    if w.urdf is None:
        raise RuntimeError("TSID loads robots from URDF; this model is built in code, and its "
                           "6-D contacts would be rank-deficient in a planar model")
    if not python:
        raise RuntimeError("TSID is not configured: " + TSID_SKIP_HINT)
    if not Path(python).exists():
        raise RuntimeError(f"TSID interpreter {python} does not exist: " + TSID_SKIP_HINT)
    from bimanual import Controller

    ctrl = Controller(w.system, kp=KP, kd=KD)
    states = []
    for s in w.states:
        ctrl.step(s.q, s.v, w.pose_argument(s), s.v_des, s.vdot_des)
        states.append({"q": s.q.tolist(), "v": s.v.tolist(), "a_des": ctrl.a_des.tolist()})
    with tempfile.TemporaryDirectory() as tmp:
        job, out = Path(tmp) / "job.json", Path(tmp) / "out.json"
        job.write_text(json.dumps({
            "urdf": w.urdf, "locked_joints": list(w.locked_joints),
            "joint_names": list(w.system.joint_names),
            "frames": [w.system.frame_a, w.system.frame_b], "states": states,
            "repeats": repeats}))
        r = subprocess.run([python, "-I", str(Path(__file__).resolve()), "--tsid-worker",
                            str(job), str(out)], capture_output=True, text=True, timeout=600)
        if r.returncode != 0 or not out.is_file():
            tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
            raise RuntimeError(f"TSID ({python}) failed with exit code {r.returncode}: "
                               + " | ".join(tail))
        res = json.loads(out.read_text())
    med, p10, p90 = _quantiles(res["whole_ns"])
    return {
        "median_us": med, "p10_us": p10, "p90_us": p90, "solve_us": _quantiles(res["solve_ns"])[0],
        "samples": len(res["whole_ns"]), "tau": None, "tau_comparable": False,
        "tsid_version": res["tsid"], "tsid_pin_version": res["pin"],
        "n_variables": res["n_var"], "n_equalities": res["n_eq"], "n_inequalities": res["n_in"],
        "not_solved": res["failed"],
        "note": (f"TSID {res['tsid']} (Pinocchio {res['pin']}, separate environment): both hands "
                 f"as rigid Contact6d (fixed in the world, friction pyramids), joint-posture task "
                 f"tracking our a_des, eiquadprog-fast: {res['n_var']} variables, {res['n_eq']} "
                 f"equalities, {res['n_in']} inequalities. A comparable-size, not identical, "
                 f"problem (TSID cannot hold a free object): tau is not compared. solve_us: "
                 f"solver.solve + getActuatorForces after computeProblemData"),
    }


# ==================================================================================================
# The run
# ==================================================================================================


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


def _versions(cpp: dict | None) -> dict:
    import importlib.metadata as md

    import bimanual

    v = {"bimanual": bimanual.__version__}
    for dist, key in (("pin", "pin"), ("proxsuite", "proxsuite"), ("numpy", "numpy"),
                      ("qpsolvers", "qpsolvers")):
        try:
            v[key] = md.version(dist)
        except md.PackageNotFoundError:
            v[key] = None
    v["compiler"] = cpp.get("compiler") if cpp else None
    v["eigen"] = cpp.get("eigen") if cpp else None
    v["pinocchio_cpp"] = cpp.get("pinocchio") if cpp else None
    v["proxsuite_cpp"] = cpp.get("proxsuite") if cpp else None
    return v


def _tau_check(tau, ref) -> tuple[bool | None, float | None]:
    if tau is None or ref is None:
        return None, None
    tau, ref = np.asarray(tau), np.asarray(ref)
    if tau.shape != ref.shape or not np.all(np.isfinite(tau)):
        return False, None
    diff = np.max(np.abs(tau - ref), axis=1)
    scale = np.maximum(1.0, np.max(np.abs(ref), axis=1))
    return bool(np.all(diff / scale <= TAU_TOLERANCE)), float(np.max(diff))


def _row(w: Workload, method: str, cost: str | None, m: dict | None, language: str,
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


def _finish_rows(rows: list[dict], taus: dict, reference_taus: dict) -> None:
    """tau_agrees against the reference tau of the same robot and cost; ratios to bimanual_cpp."""
    ours = {(r["robot"], r["cost"]): r for r in rows
            if r["method"] == "bimanual_cpp" and r.get("median_us") is not None}
    for i, r in enumerate(rows):
        if r.get("skipped"):
            continue
        if i in taus:
            ok, diff = _tau_check(taus[i], reference_taus.get((r["robot"], r["cost"])))
            r["tau_agrees"] = ok
            if diff is not None:
                r["tau_max_abs_diff"] = diff
        ref = ours.get((r["robot"], r["cost"] or "torque"))
        if ref is not None and r.get("median_us") is not None:
            r["ratio_to_bimanual_cpp"] = r["median_us"] / ref["median_us"]
            if r.get("solve_us") is not None and ref.get("solve_us"):
                r["solve_ratio_to_bimanual_cpp"] = r["solve_us"] / ref["solve_us"]


def run_benchmark(robots=ROBOTS, n_states: int = 300, repeats: int = 10, scaling: bool = True,
                  scaling_states: int = 60, scaling_repeats: int = 5, use_cpp: bool = True,
                  binary: str | None = None, jobs: int = 2, tsid_python: str | None = None,
                  fast: bool = False) -> dict:
    """The whole benchmark; returns the JSON document (tau arrays removed)."""
    wall0 = time.perf_counter()
    machine = machine_info()
    skipped: list[dict] = []
    build_seconds = 0.0
    bin_path: Path | None = None
    if use_cpp:
        installed = installed_binary()
        if binary:
            bin_path = Path(binary)
            cpp_message = f"C++ benchmark {bin_path} (given)"
        elif installed is not None:
            bin_path = installed
            cpp_message = f"C++ benchmark {bin_path} (installed with the package)"
        else:
            bin_path, cpp_message, build_seconds = build_binary(jobs)
        _log("bench: " + cpp_message)
        if bin_path is None:
            skipped.append({"method": "*_cpp", "robot": "*", "reason": cpp_message})
    else:
        cpp_message = "C++ rows disabled (--no-cpp)"
        skipped.append({"method": "*_cpp", "robot": "*", "reason": cpp_message})
    qp_backend, qp_message = qpsolvers_backend()
    if qp_backend is None:
        skipped.append({"method": "<solver>_python (qpsolvers)", "robot": "*",
                        "reason": qp_message})

    rows: list[dict] = []
    taus: dict[int, np.ndarray] = {}
    reference_taus: dict = {}
    cpp_meta: dict | None = None
    workload_info = []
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
                "generation_s": time.perf_counter() - t0})
            _log(f"bench: {name} (n = {w.n}, k = {w.k}): {len(w.states)} states, closure error "
                 f"<= {w.closure_error:.1e}")
            start = len(rows)
            # --- C++ rows
            cw = None
            if bin_path is not None:
                try:
                    cpp = run_binary(bin_path, [w], folder, repeats)
                    cpp_meta = cpp
                    cw = cpp["workloads"][0]
                except (RuntimeError, OSError, ValueError) as e:
                    _log(f"bench: the C++ binary failed on {name}: {e}")
                    skipped.append({"method": "*_cpp", "robot": name, "reason": str(e)})
            if cw is not None:
                for m in cw["rows"]:
                    if m.get("skipped"):
                        rows.append(_row(w, m["method"], m["cost"], None, "cpp", m["skipped"]))
                        continue
                    rows.append(_row(w, m["method"], m["cost"], m, "cpp"))
                    if m["cost"] is not None:
                        if m["method"] == "bimanual_cpp":
                            reference_taus[(w.name, m["cost"])] = cw["tau"][m["cost"]]
                        rows[-1]["tau_agrees"] = (
                            m.get("tau_max_scaled_diff", math.inf) <= TAU_TOLERANCE)
                        rows[-1]["tau_max_abs_diff"] = m.get("tau_max_abs_diff")
                        rows[-1].pop("tau_max_scaled_diff", None)
            # --- Python rows, passes interleaved
            py = [pinocchio_python_method(w)]
            for cost in ("torque", "contact_force"):
                py += [bimanual_python_method(w, cost), proxsuite_python_method(w, cost)]
                if qp_backend is not None:
                    py.append(qpsolvers_python_method(w, cost, qp_backend))
            try:
                measured = time_interleaved(w.states, repeats, py)
            except Exception as e:  # e.g. a qpsolvers back-end that fails: retry without it
                if qp_backend is None:
                    raise
                _log(f"bench: qpsolvers/{qp_backend} failed ({e}); timing without it")
                skipped.append({"method": f"{qp_backend}_python", "robot": w.name,
                                "reason": f"qpsolvers/{qp_backend} failed: {e}"})
                py = [m for m in py if not m.method.endswith(f"{qp_backend}_python")]
                measured = time_interleaved(w.states, repeats, py)
            for m, res in zip(py, measured):
                rows.append(_row(w, m.method, m.cost, res, "python"))
                if res["tau"] is not None:
                    taus[len(rows) - 1] = res["tau"]
                    if m.method == "bimanual_python" and (w.name, m.cost) not in reference_taus:
                        reference_taus[(w.name, m.cost)] = res["tau"]  # no C++: ours in Python
            try:
                m = time_tsid_python(w, repeats, tsid_python)
                rows.append(_row(w, "tsid_python", None, m, "python"))
            except RuntimeError as e:
                rows.append(_row(w, "tsid_python", None, None, "python", str(e)))
                skipped.append({"method": "tsid_python", "robot": w.name, "reason": str(e)})
            _log(f"bench: {name} done in {time.perf_counter() - t0:.1f} s "
                 f"({len(rows) - start} rows)")
        _finish_rows(rows, taus, reference_taus)

        # --- scaling
        scaling_rows: list[dict] = []
        if scaling and bin_path is not None:
            t0 = time.perf_counter()
            planar = SCALING_PLANAR[::5] if fast else SCALING_PLANAR
            spatial = SCALING_SPATIAL[::8] if fast else SCALING_SPATIAL
            names = [f"planar_chain_{n}" for n in planar] + [f"spatial_chain_{n}" for n in spatial]
            for name in names:
                w = make_workload(name, scaling_states)
                cpp = run_binary(bin_path, [w], folder, scaling_repeats)
                family = name.rsplit("_", 1)[0]
                for m in cpp["workloads"][0]["rows"]:
                    r = _row(w, m["method"], m["cost"], m, "cpp", m.get("skipped"))
                    r["family"] = family
                    r["links_per_arm"] = int(name.rsplit("_", 1)[1])
                    r.pop("note", None)
                    if m["cost"] is not None and not m.get("skipped"):
                        r["tau_agrees"] = m.get("tau_max_scaled_diff", math.inf) <= TAU_TOLERANCE
                        r.pop("tau_max_scaled_diff", None)
                    scaling_rows.append(r)
                # Our step from Python too.
                (m,) = time_interleaved(w.states, scaling_repeats,
                                        [bimanual_python_method(w, "torque")])
                r = _row(w, "bimanual_python", "torque", m, "python")
                r.update(family=family, links_per_arm=int(name.rsplit("_", 1)[1]))
                r.pop("note", None)
                scaling_rows.append(r)
            _finish_rows(scaling_rows, {}, {})
            _log(f"bench: scaling ({len(names)} chains) done in {time.perf_counter() - t0:.1f} s")
        elif scaling:
            skipped.append({"method": "scaling", "robot": "*",
                            "reason": "the scaling study times the C++ binary, which is unavailable"})

    versions = _versions(cpp_meta)
    import importlib.metadata as md

    for r in rows:
        if r["method"] == "tsid_python" and r.get("tsid_version"):
            versions["tsid"] = r["tsid_version"]
            versions["tsid_pin"] = r["tsid_pin_version"]
    if qp_backend:
        try:
            versions[qp_backend] = md.version(qp_backend)
        except md.PackageNotFoundError:
            pass
    doc = {
        "schema": "bimanual-bench/1",
        "machine": machine,
        "versions": versions,
        "conditions": {
            "fast": fast, "states_per_robot": n_states, "repeats": repeats,
            "timing": ("each control step timed on its own (C++ steady_clock, Python "
                       "perf_counter_ns, garbage collector off); median, p10, p90 over every "
                       "step of every repeat, after one warm-up pass"),
            "solve_us": "median of the part after the shared Pinocchio terms",
            "tau_agrees": (f"max |tau - tau_bimanual_cpp| / max(1, max |tau_bimanual_cpp|) <= "
                           f"{TAU_TOLERANCE:g} on every state (vs bimanual_python when the C++ "
                           f"binary is unavailable); null where no tau is compared"),
            "qp": ("x = (a, tau, lambda); equalities: M a + h = S^T tau + J^T lambda, "
                   "M_o (J_ob a + Jdot_ob v) + h_o = -G_o^T lambda, a = a_des (eq. 21); cost "
                   "1/2 tau^T tau (torque) or 1/2 lambda^T lambda (contact_force); kkt_reduced "
                   "substitutes a = a_des"),
            "proxsuite_eps_abs": PROXSUITE_EPS_ABS,
            "object_gains": {"kp": KP, "kd": KD},
            "workloads": workload_info,
            "scaling": {"states": scaling_states, "repeats": scaling_repeats} if scaling else None,
            "cpp_binary": str(bin_path) if bin_path else None,
            "cpp_message": cpp_message,
            "cpp_build_s": build_seconds,
        },
        "rows": rows,
        "scaling": scaling_rows,
        "skipped": skipped,
    }
    doc["wall_time_s"] = time.perf_counter() - wall0
    return doc


# ==================================================================================================
# Output: table, README section, plot
# ==================================================================================================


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
            "allocs", "tau ok", "x ours", "x solve")
    table = [head]
    for r in doc["rows"]:
        if r.get("skipped"):
            table.append((r["robot"], str(r["n"]), str(r["k"]), r["method"], r["cost"] or "-",
                          "skipped", "", "", "", "", "", "", ""))
            continue
        tau_ok = r.get("tau_agrees")
        if r["method"] == "tsid_python":
            tau_ok_s = "n/a"
        else:
            tau_ok_s = _fmt(tau_ok) if tau_ok is not None else "-"
        allocs = r.get("allocations_per_step")
        table.append((r["robot"], str(r["n"]), str(r["k"]), r["method"], r["cost"] or "-",
                      _fmt(r["median_us"]), _fmt(r["p10_us"]), _fmt(r["p90_us"]),
                      _fmt(r.get("solve_us")), "-" if allocs is None else f"{allocs:g}",
                      tau_ok_s, _ratio(r.get("ratio_to_bimanual_cpp")),
                      _ratio(r.get("solve_ratio_to_bimanual_cpp"))))
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    for j, row in enumerate(table):
        lines.append("  ".join(c.ljust(widths[i]) if i < 5 else c.rjust(widths[i])
                               for i, c in enumerate(row)).rstrip())
        if j == 0:
            lines.append("  ".join("-" * wd for wd in widths))
    skipped = [r for r in doc["rows"] if r.get("skipped")]
    seen = set()
    for r in skipped:
        if r["skipped"] not in seen:
            seen.add(r["skipped"])
            lines.append(f"skipped {r['method']} ({r['robot']}): {r['skipped']}")
    for s in doc.get("skipped", []):
        if s["reason"] not in seen and s["method"] != "tsid_python":
            seen.add(s["reason"])
            lines.append(f"skipped {s['method']}: {s['reason']}")
    lines.append("")
    lines.append(
        "median/p10/p90: whole control step (q, v, reference) -> tau, Pinocchio terms included "
        "[us]; solve: after the shared terms; allocs: heap allocations per step; tau ok: tau "
        f"agrees with bimanual_cpp to {TAU_TOLERANCE:g} on every state; x ours: ratio to "
        "bimanual_cpp with the same cost (torque for rows without a cost).")
    tsid = [r for r in doc["rows"] if r["method"] == "tsid_python" and not r.get("skipped")]
    if tsid:
        lines.append("tsid_python solves a comparable-size problem (both hands as rigid contacts "
                     "with the world, no object), not the same one: its tau is not compared.")
    return "\n".join(lines)


README_METHODS = {
    "pinocchio_terms_cpp": "Pinocchio terms alone (C++)",
    "bimanual_cpp": "**bimanual, C++**",
    "bimanual_python": "bimanual, one Python call",
    "kkt_cpp": "dense KKT in (q̈, τ, λ) (Eigen LU, C++)",
    "kkt_reduced_cpp": "dense KKT in (τ, λ), q̈ = q̈_des (C++)",
    "proxsuite_cpp": "ProxSuite dense QP, warm-started (C++)",
    "pinocchio_terms_python": "Pinocchio terms alone (Python)",
    "proxsuite_python": "ProxSuite dense QP (Python)",
    "tsid_python": "TSID, two hand contacts (Python)†",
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
        if r.get(ratio_name) is not None and r["method"] != "bimanual_cpp":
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
        ok = "n/a" if method == "tsid_python" else (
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
        ("bimanual_cpp", "torque", "bimanual C++, torque cost", "C0", "-"),
        ("bimanual_cpp", "contact_force", "bimanual C++, contact-force cost", "C0", "--"),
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


def _strip(doc: dict) -> dict:
    """JSON-safe copy (numpy scalars to floats)."""
    return json.loads(json.dumps(doc, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


# ==================================================================================================
# Command line
# ==================================================================================================


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Registers the ``bench`` subcommand on an argparse subparsers object."""
    p = subparsers.add_parser(
        "bench",
        help="time one control step against QP whole-body control (C++ and Python); print the table",
        description=__doc__.split("\n\n")[0],
    )
    _add_arguments(p)
    return p


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="FILE", help="write the table (and the scaling study) as JSON")
    p.add_argument("--fast", action="store_true",
                   help="CI mode: few states and repeats, two chain sizes; checks that every "
                        "method runs and that tau agrees, not the speed")
    p.add_argument("--repeats", type=int, default=None,
                   help="passes through the states per method (default 10, --fast 2)")
    p.add_argument("--states", type=int, default=None,
                   help="states per robot (default 300, --fast 20)")
    p.add_argument("--robots", default=",".join(ROBOTS),
                   help=f"comma-separated workloads (default {','.join(ROBOTS)})")
    p.add_argument("--no-scaling", action="store_true", help="skip the scaling study")
    p.add_argument("--plot", metavar="PNG", default=None,
                   help="scaling plot (default bench_scaling.png next to --json, or here)")
    p.add_argument("--no-cpp", action="store_true", help="time the Python rows only")
    p.add_argument("--binary", metavar="PATH", default=os.environ.get("BIMANUAL_BENCH_BINARY"),
                   help="a built bimanual_bench (default: build it in the cache folder)")
    p.add_argument("--jobs", type=int, default=2, help="parallel compile jobs (default 2)")
    p.add_argument("--tsid-python", metavar="PYTHON", default=None,
                   help="interpreter of a separate environment with TSID (default: "
                        "BIMANUAL_TSID_PYTHON, else the one --setup-tsid made)")
    p.add_argument("--setup-tsid", action="store_true",
                   help="first create or update a separate virtual environment with TSID's "
                        "binary wheels in the cache folder (downloads ~150 MB from PyPI)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    fast = bool(args.fast)
    states = args.states or (20 if fast else 300)
    repeats = args.repeats or (2 if fast else 10)
    robots = [r.strip() for r in args.robots.split(",") if r.strip()]
    tsid_python = args.tsid_python
    if args.setup_tsid:
        tsid_python = setup_tsid()
    elif tsid_python is None:
        tsid_python = default_tsid_python()
    doc = run_benchmark(
        robots=robots, n_states=states, repeats=repeats, scaling=not args.no_scaling,
        scaling_states=10 if fast else 60, scaling_repeats=2 if fast else 5,
        use_cpp=not args.no_cpp, binary=args.binary, jobs=args.jobs,
        tsid_python=tsid_python, fast=fast)
    plot = Path(args.plot) if args.plot else (
        Path(args.json).with_name("bench_scaling.png") if args.json else Path("bench_scaling.png"))
    if doc["scaling"]:
        plot.parent.mkdir(parents=True, exist_ok=True)
        written = plot_scaling(doc, plot)
        if written:
            doc["conditions"]["scaling_plot"] = str(written)
    doc = _strip(doc)
    print(format_table(doc))
    if doc["scaling"]:
        print(f"\nscaling plot: {plot}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
        print(f"wrote {args.json}")
    print(f"bench wall time {doc['wall_time_s']:.1f} s (C++ build/check "
          f"{doc['conditions']['cpp_build_s']:.1f} s)")
    status = 0
    bad = [r for r in doc["rows"] + doc["scaling"] if r.get("tau_agrees") is False]
    if bad:
        print("tau DISAGREES for: " + ", ".join(f"{r['robot']}/{r['method']}/{r['cost']}"
                                               for r in bad))
        status = 1
    allocating = [r for r in doc["rows"] + doc["scaling"] if r["method"] == "bimanual_cpp"
                  and (r.get("allocations_per_step") or 0) > 0]
    if allocating:
        print("bimanual_cpp ALLOCATES in a control step: " + ", ".join(
            f"{r['robot']}/{r['cost']}: {r['allocations_per_step']:g}" for r in allocating))
        status = 1
    return status


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--tsid-worker"]:
        _tsid_worker(argv[1], argv[2])
        return 0
    parser = argparse.ArgumentParser(prog="python -m bimanual.bench",
                                     description=__doc__.split("\n\n")[0])
    _add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
