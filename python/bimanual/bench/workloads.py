"""The bench's workloads: robots holding a box, and constraint-consistent states along a motion.

Each robot holds a box whose grasp placements are defined at a closing configuration (as
:func:`bimanual.baxter_box_system` does). The states are a few hundred constraint-consistent
(q, v) along a smooth motion of the closed chain: v = (I - J_g^+ J_g) u(t) with u(t) a sum of
sinusoids, integrated with Pinocchio and projected back onto the closure manifold with a few
Gauss-Newton steps. The reference of each state is the object's pose and velocity a few steps
ahead on the same motion, so that the PD terms of eq. (21) are not zero.

A workload is written to a text file (:func:`write_workload`) that the C++ binary
bench/bimanual_bench reads, so that both languages time the same states. The floating-base
workloads (TALOS and CENTAURO standing, WholeBodyController) are built in
:mod:`bimanual.bench.whole_body`; their file (format 2) adds the world contacts and a CoM
reference per state.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from bimanual import (
    Controller,
    InvalidArgumentError,
    ObjectModel,
    SystemModel,
    TaskSpace,
    baxter_box_system,
    example_robot_data_dir,
    from_pinocchio,
    paper_planar_system,
    projector_pseudo_inverse,
    to_pinocchio,
)
from bimanual.sim.kinematics import ClosedChainIk
from bimanual.sim.spatial import PLANAR_ROWS, box_inertia, planar_coordinates, planar_pose, pose
from bimanual.systems import BAXTER_LOCKED_JOINTS

#: Control period of the generated motions [s] (the paper's 200 Hz).
CONTROL_PERIOD = 0.005
#: The reference of a state is the object's pose and velocity this many steps ahead.
REFERENCE_LOOKAHEAD = 3
#: Object PD gains of eq. (21) (the Controller's defaults), for every method.
KP, KD = 100.0, 20.0
ROBOTS = ("planar", "baxter", "talos", "talos_standing", "centauro_standing")


def log(msg: str) -> None:
    """A progress line of the bench, on stderr (the table goes to stdout)."""
    print(msg, file=sys.stderr, flush=True)


@dataclass
class State:
    q: np.ndarray  # (nq)
    v: np.ndarray  # (nv), J_g v = 0
    pose_des: np.ndarray  # (4, 4) object reference, world
    v_des: np.ndarray  # (k)
    vdot_des: np.ndarray  # (k)
    #: The CoM reference of a whole-body state (position, velocity, acceleration); None otherwise.
    com_des: np.ndarray | None = None
    vcom_des: np.ndarray | None = None
    acom_des: np.ndarray | None = None


@dataclass
class Workload:
    name: str
    system: SystemModel
    states: list[State]
    description: str
    #: For TSID: the URDF and the joints locked in it; None for models built in code.
    urdf: str | None = None
    locked_joints: tuple[str, ...] = ()
    #: Largest closure mismatch over the states [m, rad] and largest |J_g v|.
    closure_error: float = 0.0
    constraint_velocity_error: float = 0.0
    extra: dict = field(default_factory=dict)
    #: A floating base on world contacts, timed with WholeBodyController (bench/whole_body.py).
    whole_body: bool = False

    @property
    def n(self) -> int:
        return self.system.nv

    @property
    def k(self) -> int:
        return self.system.k

    def pose_argument(self, s: State):
        """pose_des as Controller.step takes it: z = (x, y, theta) planar, 4x4 spatial."""
        return planar_coordinates(s.pose_des) if self.k == 3 else s.pose_des


# --- robots --------------------------------------------------------------------------------------


def _hold_box(system: SystemModel, q: np.ndarray, mass: float, size) -> None:
    """Object midway between the hands at q, world orientation; q becomes the reference."""
    T_a, T_b = system.hand_poses(q)
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    system.object = ObjectModel.from_poses(mass, box_inertia(mass, size), T_o, T_a, T_b)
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


def talos_urdf() -> Path:
    return example_robot_data_dir() / "talos_data" / "robots" / "talos_reduced.urdf"


def talos_box_system(q: np.ndarray | None = None, mass: float = 2.0, size=(0.3, 0.6, 0.2)):
    """TALOS's torso and arms (n = 16, spatial) holding a box between the gripper base frames.

    Arm a is the right arm (``gripper_right_base_link``), arm b the left. Legs, head and
    grippers are locked at zero. Built like :func:`bimanual.baxter_box_system`.
    """
    system = SystemModel.from_urdf_file(
        str(talos_urdf()), "gripper_right_base_link", "gripper_left_base_link",
        TaskSpace.SPATIAL, ObjectModel(), list(TALOS_LOCKED_JOINTS))
    _hold_box(system, TALOS_Q_HOLD.copy() if q is None else np.asarray(q, float), mass, size)
    return system


#: Longest arm of the scaling study's chains (a bound on the workload's size, not a limit of the
#: method).
MAX_CHAIN_LINKS = 200


def chain_system(links_per_arm: int, spatial: bool, seed: int = 0) -> SystemModel:
    """Two serial arms of ``links_per_arm`` revolute joints each, built in code with Pinocchio.

    Planar (k = 3): joints about z, links along x, gravity along -y, bases at x = +-0.3 m.
    Spatial (k = 6): joint axes cycling z, y, x, gravity along -z. Each arm is 1 m long and
    weighs 6 kg, split evenly over its links (thin rods). The object (1 kg box) is defined
    midway between the hands at a seeded generic configuration (the chain closes there).
    """
    n = int(links_per_arm)
    length, arm_mass = 1.0 / n, 6.0 / n  # [m], [kg] per link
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


# --- states --------------------------------------------------------------------------------------


def _task_rows(k: int) -> np.ndarray:
    """Rows of a 6-D world-aligned vector (linear first) that the task space keeps."""
    return PLANAR_ROWS if k == 3 else np.arange(6)


def closed_chain_states(system: SystemModel, n_states: int, seed: int = 0,
                        dt: float = CONTROL_PERIOD, speed: float = 0.4):
    """Constraint-consistent states along a smooth motion of the closed chain.

    u(t) = speed * (sin(2 pi f1 t + phi1) + 0.5 sin(2 pi f2 t + phi2)) per joint [rad/s] (seeded
    frequencies 0.3-1 Hz and phases); v = (I - J_g^+ J_g) u; q integrates v (Pinocchio) and is
    projected back onto the closure by ``bimanual.sim.kinematics.ClosedChainIk`` (Gauss-Newton
    steps q <- integrate(q, -J_g^+ e) on the mismatch of eq. (4)). Returns (states, max
    closure error, max |J_g v|).
    """
    model = to_pinocchio(system)
    ctrl = Controller(system)
    ik = ClosedChainIk(system)
    k, nv = system.k, system.nv
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.3, 1.0, (2, nv))  # [Hz]
    phi = rng.uniform(0.0, 2.0 * math.pi, (2, nv))
    q = np.array(system.reference_configuration, dtype=float)
    raw = []  # (q, v, object pose (4, 4), object velocity (k)) per control period
    closure_max = 0.0
    jgv_max = 0.0
    for i in range(n_states + 2 * REFERENCE_LOOKAHEAD + 2):
        r = ik.solve(q, tol=1e-13, max_iter=6)
        q = r.q
        closure_max = max(closure_max, r.position_error, r.orientation_error)
        ctrl.compute_terms(q, np.zeros(nv))
        J_g = ctrl.terms()["J_g"]
        t_s = i * dt
        u = speed * (np.sin(2 * math.pi * f[0] * t_s + phi[0])
                     + 0.5 * np.sin(2 * math.pi * f[1] * t_s + phi[1]))
        v = projector_pseudo_inverse(J_g) @ u
        ctrl.compute_terms(q, v)
        t = ctrl.terms()
        jgv_max = max(jgv_max, float(np.max(np.abs(t["J_g"] @ v))))
        raw.append((q.copy(), v.copy(), pose(t["R_o"], t["p_o"]), np.array(t["v_o"])))
        q = pin.integrate(model, q, v * dt)
    states = []
    L = REFERENCE_LOOKAHEAD
    for i in range(1, n_states + 1):
        q_i, v_i, _, _ = raw[i]
        _, _, pose_ref, v_ref = raw[i + L]
        vdot_ref = (raw[i + L + 1][3] - raw[i + L - 1][3]) / (2 * dt)
        if k == 3:  # the planar reference as ObjectReference.planar builds it
            pose_ref = planar_pose(planar_coordinates(pose_ref))
        states.append(State(q_i, v_i, pose_ref, v_ref, vdot_ref))
    return states, closure_max, jgv_max


def make_workload(name: str, n_states: int, seed: int = 0) -> Workload:
    """One of ROBOTS, or "planar_chain_<links>" / "spatial_chain_<links>" (scaling study)."""
    urdf, locked = None, ()
    if name in ("talos_standing", "centauro_standing"):  # floating base: bench/whole_body.py
        from bimanual.bench.whole_body import make_whole_body_workload

        return make_whole_body_workload(name, n_states, seed)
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
        urdf = str(talos_urdf())
        locked = TALOS_LOCKED_JOINTS
    elif name.startswith(("planar_chain_", "spatial_chain_")):
        spatial = name.startswith("spatial")
        tail = name.rsplit("_", 1)[1]
        low = 6 if spatial else 3  # eq. (21) needs nv >= 2k
        if not tail.isdigit() or not low <= int(tail) <= MAX_CHAIN_LINKS:
            raise InvalidArgumentError(
                f"--robots {name!r}: expected {name.rsplit('_', 1)[0]}_<links> with {low} <= links <= "
                f"{MAX_CHAIN_LINKS} (eq. (21) needs nv >= 2k), got {tail!r}")
        links = int(tail)
        system = chain_system(links, spatial, seed)
        desc = f"two {'spatial' if spatial else 'planar'} serial arms of {links} links"
    else:
        raise InvalidArgumentError(
            f"--robots: expected one of {ROBOTS} or planar_chain_<n> / spatial_chain_<n>, got {name!r}")
    states, closure_max, jgv_max = closed_chain_states(system, n_states, seed)
    return Workload(name, system, states, desc, urdf, locked, closure_max, jgv_max)


def write_workload(w: Workload, folder: Path) -> Path:
    """The text file bench/bimanual_bench.cpp reads (keys, then numbers, row-major)."""
    s = w.system
    archive = folder / f"{w.name}.robot.txt"
    archive.write_text(s.serialized_robot())
    k = s.k

    def nums(x) -> str:
        return " ".join(repr(float(v)) for v in np.asarray(x, dtype=float).ravel())

    obj = s.object
    lines = [
        f"bimanual-bench-workload {2 if w.whole_body else 1}",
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
    ]
    if w.whole_body:  # format 2: the world contacts, and a CoM reference per state
        lines.append(f"world_contacts {len(s.world_contacts)}")
        for c in s.world_contacts:
            lines.append(f"{c['frame']} {c['type'].name.lower()} {c['friction']!r} "
                         f"{c['half_length_x']!r} {c['half_length_y']!r}")
    lines.append(f"states {len(w.states)}")
    for st in w.states:
        row = [nums(st.q), nums(st.v), nums(st.pose_des[:3, 3]), nums(st.pose_des[:3, :3]),
               nums(st.v_des), nums(st.vdot_des)]
        if w.whole_body:
            row += [nums(st.com_des), nums(st.vcom_des), nums(st.acom_des)]
        lines.append(" ".join(row))
    lines.append("end")
    path = folder / f"{w.name}.workload.txt"
    path.write_text("\n".join(lines) + "\n")
    return path
