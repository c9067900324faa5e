"""The bench's floating-base workloads: a robot standing on its contacts with a box in both hands,
controlled by ``bimanual.WholeBodyController`` (the projector route of eq. 10 with S = [0 I]).

    talos_standing     bimanual.contact_systems.talos_standing_system(): TALOS on a free flyer
                       (nv = 36, nu = 30), both soles surface contacts, a 2 kg box in the grippers
    centauro_standing  centauro_standing_system(): CENTAURO (nv = 39, nu = 33), its four locked
                       wheels point contacts, a 2 kg box between the ball hands

The states follow a smooth motion of the standing robot that keeps every contact: v = P^T z with
z = P u(t), P the rows of the controller's projector at q (an orthonormal basis of the null space
of the stacked constraints J_c: grasps and world contacts), u(t) a sum of sinusoids per velocity
coordinate (seeded frequencies 0.3-1 Hz and phases, FLOATING_SPEED); q integrates v
(pinocchio.integrate) and a few Gauss-Newton steps put the grasp closure and the contact frames
back where they were (feet and wheels at their first placement). Each state's reference is the
object's pose and twist and the robot's CoM a few steps ahead on the same motion.

Methods (rows), all with the torque cost 1/2 tau^T tau of the controller:

    bimanual_whole_body_python   one WholeBodyController.try_step call (numpy in, numpy out)
    proxsuite_whole_body_python  the same problem as a ProxSuite dense QP, warm-started: x = (a,
                                 tau, lambda_c), M_hat a + h_hat = S^T tau + J_c^T lambda_c and
                                 a = a_des, its matrices and a_des from the controller
    tsid_whole_body_python       TSID's own floating-base formulation (a comparable problem, not
                                 the same one: TSID cannot hold a free object; tau not compared)

The C++ binary times WholeBodyController::step on the same states (bimanual_whole_body_cpp).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin

from bimanual import (
    ContactType, InvalidArgumentError, Status, WholeBodyController, example_robot_data_dir)
from bimanual.bench.methods import PROXSUITE_EPS_ABS, PyMethod, proxsuite_dense_method
from bimanual.bench.workloads import (
    CONTROL_PERIOD, KD, KP, REFERENCE_LOOKAHEAD, State, Workload)
from bimanual.contact_systems import (
    CENTAURO_LOCKED_JOINTS, TALOS_LOCKED_JOINTS, centauro_standing_system, talos_standing_system)
from bimanual.systems import to_pinocchio

WHOLE_BODY_ROBOTS = ("talos_standing", "centauro_standing")
#: Amplitude of u(t) [rad/s, m/s per coordinate]: a slow sway that keeps TALOS and CENTAURO well
#: inside their joint limits over a few seconds.
FLOATING_SPEED = 0.1
#: How the states were made (the JSON's conditions.workloads[].motion).
MOTION = (f"v = P^T z, z = P u(t), P the projector's rows at q (null space of the stacked grasp "
          f"and world-contact constraints), u(t) = {FLOATING_SPEED:g} (sin(2 pi f1 t + phi1) + "
          f"0.5 sin(2 pi f2 t + phi2)) per coordinate (seeded, 0.3-1 Hz); q integrated "
          f"(pinocchio.integrate) and put back on the grasp closure and the contacts' first "
          f"placements by Gauss-Newton; references (object, CoM) {REFERENCE_LOOKAHEAD} steps ahead")
#: Statuses of a step whose tau is valid (level 2 may be relaxed when rank deficient).
SUCCEEDED = (Status.OK, Status.CONSTRAINED, Status.RELAXED)
#: The controller's gains (the binding's defaults), given to TSID's tasks as well.
COM_KP, COM_KD, POSTURE_KP, POSTURE_KD = 100.0, 20.0, 25.0, 10.0


def _frame_error_and_jacobian(model, data, fid, T0, rows):
    """World-aligned error of frame fid from placement T0 (linear p - p0, angular log3(R R0^T))
    and its LOCAL_WORLD_ALIGNED Jacobian, the rows kept."""
    M = data.oMf[fid]
    e = np.concatenate([M.translation - T0[:3, 3], pin.log3(M.rotation @ T0[:3, :3].T)])
    J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return e[rows], J[rows]


class ContactProjection:
    """Gauss-Newton steps that close the grasps (hand a where hand b and the object put it) and
    put every world contact frame back at its placement at the first configuration."""

    def __init__(self, system, q0):
        self.model = to_pinocchio(system)
        self.data = self.model.createData()
        m = self.model
        self.fa, self.fb = m.getFrameId(system.frame_a), m.getFrameId(system.frame_b)
        obj = system.object
        self.X = np.linalg.inv(np.asarray(obj.grasp_b)) @ np.asarray(obj.grasp_a)  # T_a = T_b X
        pin.framesForwardKinematics(m, self.data, q0)
        self.contacts = []
        for c in system.world_contacts:
            fid = m.getFrameId(c["frame"])
            rows = np.arange(3) if c["type"] == ContactType.POINT else np.arange(6)
            self.contacts.append((fid, self.data.oMf[fid].homogeneous.copy(), rows))

    def residual(self, q):
        """(stacked errors, their Jacobian) at q."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        T_b = d.oMf[self.fb].homogeneous
        T_a_star = T_b @ self.X
        e_a, J_a = _frame_error_and_jacobian(m, d, self.fa, T_a_star, np.arange(6))
        J_b = pin.getFrameJacobian(m, d, self.fb, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = T_a_star[:3, 3] - T_b[:3, 3]  # d(R_b r)/dt = w_b x (R_b r)
        J_a[:3] -= J_b[:3] - pin.skew(r) @ J_b[3:]
        J_a[3:] -= J_b[3:]
        errors, jacobians = [e_a], [J_a]
        for fid, T0, rows in self.contacts:
            e, J = _frame_error_and_jacobian(m, d, fid, T0, rows)
            errors.append(e)
            jacobians.append(J)
        return np.concatenate(errors), np.vstack(jacobians)

    def solve(self, q, tol=1e-13, max_iter=6):
        """q moved onto the contacts; returns (q, largest error left [m, rad])."""
        for _ in range(max_iter):
            e, J = self.residual(q)
            if np.max(np.abs(e)) < tol:
                break
            q = pin.integrate(self.model, q, -np.linalg.lstsq(J, e, rcond=None)[0])
        e, _ = self.residual(q)
        return q, float(np.max(np.abs(e)))


def object_motion(model, data, system, q, v):
    """The object's CoM pose (4x4) and twist (world: v_com, w) from hand b, and the robot's CoM
    position and velocity."""
    pin.forwardKinematics(model, data, q, v)
    fb = model.getFrameId(system.frame_b)
    T_b = pin.updateFramePlacement(model, data, fb).homogeneous
    T_o = T_b @ np.linalg.inv(np.asarray(system.object.grasp_b))
    tw = pin.getFrameVelocity(model, data, fb, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    w = np.array(tw.angular)
    v_com = tw.linear + np.cross(w, T_o[:3, 3] - T_b[:3, 3])
    pin.centerOfMass(model, data, q, v)
    return T_o, np.concatenate([v_com, w]), data.com[0].copy(), data.vcom[0].copy()


def standing_states(system, n_states: int, seed: int = 0, dt: float = CONTROL_PERIOD,
                    speed: float = FLOATING_SPEED):
    """Constraint-consistent states of the standing robot along a smooth motion (module
    docstring). Returns (states, max contact and closure error, max |J_c v|)."""
    model = to_pinocchio(system)
    data = model.createData()
    ctrl = WholeBodyController(system, kp=KP, kd=KD)
    q = np.array(system.reference_configuration, dtype=float)
    projection = ContactProjection(system, q)
    nv = system.nv
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.3, 1.0, (2, nv))  # [Hz]
    phi = rng.uniform(0.0, 2.0 * math.pi, (2, nv))
    zero6 = np.zeros(6)
    raw = []  # (q, v, object pose, object twist, com, vcom) per control period
    closure_max = jcv_max = 0.0
    for i in range(n_states + 2 * REFERENCE_LOOKAHEAD + 2):
        q, err = projection.solve(q)
        closure_max = max(closure_max, err)
        T_o, _, _, _ = object_motion(model, data, system, q, np.zeros(nv))
        status = ctrl.try_step(q, np.zeros(nv), T_o, zero6, zero6)
        if status not in SUCCEEDED:
            raise InvalidArgumentError(f"whole-body workload {system.frame_a}: the step at state "
                                       f"{i} failed ({ctrl.last_report})")
        P = ctrl.P
        t_s = i * dt
        u = speed * (np.sin(2 * math.pi * f[0] * t_s + phi[0])
                     + 0.5 * np.sin(2 * math.pi * f[1] * t_s + phi[1]))
        v = P.T @ (P @ u)  # v = P^T z, z = P u: in the null space of J_c
        jcv_max = max(jcv_max, float(np.max(np.abs(ctrl.J_c @ v))))
        T_o, tw, com, vcom = object_motion(model, data, system, q, v)
        raw.append((q.copy(), v, T_o, tw, com, vcom))
        q = pin.integrate(model, q, v * dt)
    states = []
    L = REFERENCE_LOOKAHEAD
    for i in range(1, n_states + 1):
        q_i, v_i = raw[i][:2]
        _, _, pose_ref, v_ref, com_ref, vcom_ref = raw[i + L]
        vdot_ref = (raw[i + L + 1][3] - raw[i + L - 1][3]) / (2 * dt)
        acom_ref = (raw[i + L + 1][5] - raw[i + L - 1][5]) / (2 * dt)
        states.append(State(q_i, v_i, pose_ref, v_ref, vdot_ref, com_ref, vcom_ref, acom_ref))
    return states, closure_max, jcv_max


def _locked_values(name: str) -> dict:
    """The values at which the standing system locks its joints (for TSID's reduced model)."""
    if name == "centauro_standing":
        return {j: 0.0 for j in CENTAURO_LOCKED_JOINTS}
    root = example_robot_data_dir() / "talos_data"
    full = pin.buildModelFromUrdf(str(root / "robots" / "talos_reduced.urdf"),
                                  pin.JointModelFreeFlyer())
    pin.loadReferenceConfigurations(full, str(root / "srdf" / "talos.srdf"), False)
    q_half = np.array(full.referenceConfigurations["half_sitting"])
    return {j: float(q_half[full.joints[full.getJointId(j)].idx_q]) for j in TALOS_LOCKED_JOINTS}


def make_whole_body_workload(name: str, n_states: int, seed: int = 0) -> Workload:
    if name == "talos_standing":
        system = talos_standing_system()
        desc = ("TALOS on a free flyer (example-robot-data, fingers locked), both soles as "
                "surface contacts, 2 kg box between the gripper base frames")
        urdf = example_robot_data_dir() / "talos_data" / "robots" / "talos_reduced.urdf"
    elif name == "centauro_standing":
        system = centauro_standing_system()
        desc = ("CENTAURO on a free flyer (example-robot-data), its four locked wheels as point "
                "contacts, 2 kg box between the ball hands")
        urdf = example_robot_data_dir() / "centauro_description" / "urdf" / "centauro.urdf"
    else:
        raise InvalidArgumentError(f"--robots: expected one of {WHOLE_BODY_ROBOTS}, got {name!r}")
    states, closure_max, jcv_max = standing_states(system, n_states, seed)
    locked = _locked_values(name)
    return Workload(name, system, states, desc, str(urdf), tuple(locked), closure_max, jcv_max,
                    extra={"locked_values": locked, "motion": MOTION}, whole_body=True)


# --- methods timed from Python -------------------------------------------------------------------


def _com_arguments(s: State) -> dict:
    return dict(com_des=s.com_des, vcom_des=s.vcom_des, acom_des=s.acom_des)


def bimanual_whole_body_method(w: Workload):
    """One WholeBodyController.try_step call per control step (the tau it wrote is read after)."""
    ctrl = WholeBodyController(w.system, kp=KP, kd=KD)
    args = [((s.q, s.v, s.pose_des, s.v_des, s.vdot_des), _com_arguments(s)) for s in w.states]
    failed = [0]

    def step(i, s):
        status = ctrl.try_step(*args[i][0], **args[i][1])
        failed[0] += status not in SUCCEEDED
        return ctrl.tau, None

    return PyMethod("bimanual_whole_body_python", "torque", step, split=False, info=lambda: {
        "not_solved": failed[0],
        "note": "one WholeBodyController.try_step call, then its tau (numpy in, numpy out); "
                "solve_us: not split"})


class WholeBodyQp:
    """The whole-body QP at a state: x = (a (nv), tau (nu), lambda_c (n_c)); equalities
    M_hat a - S^T tau - J_c^T lambda_c = -h_hat (nv rows) and a = a_des (nv rows); cost
    1/2 tau^T tau. M_hat, h_hat, J_c and a_des come from WholeBodyController.try_step at the
    state (the binding has no call that stops before the torque)."""

    def __init__(self, w: Workload):
        s = w.system
        self.ctrl = WholeBodyController(s, kp=KP, kd=KD)
        self.args = [((st.q, st.v, st.pose_des, st.v_des, st.vdot_des), _com_arguments(st))
                     for st in w.states]
        self.nv, self.nu, self.nc = s.nv, s.nu, s.constraint_dimension
        nv, nu, nc = self.nv, self.nu, self.nc
        self.off_tau, self.off_lambda = nv, nv + nu
        self.n_x, self.n_eq = nv + nu + nc, 2 * nv
        self.H = np.zeros((self.n_x, self.n_x))
        self.H[nv:nv + nu, nv:nv + nu] = np.eye(nu)
        self.g = np.zeros(self.n_x)
        self.A = np.zeros((self.n_eq, self.n_x))
        self.b = np.zeros(self.n_eq)
        self.A[:nv, nv:nv + nu] = -np.asarray(s.actuation).T
        self.A[nv:, :nv] = np.eye(nv)

    def assemble(self, i: int, _s: State | None = None) -> int:
        """The terms at state i into A and b; returns perf_counter_ns() after the controller's
        step (the start of solve_us)."""
        c, nv = self.ctrl, self.nv
        c.try_step(*self.args[i][0], **self.args[i][1])
        t1 = time.perf_counter_ns()
        self.A[:nv, :nv] = c.M_hat
        self.A[:nv, self.off_lambda:] = -c.J_c.T
        self.b[:nv] = -c.h_hat
        self.b[nv:] = c.a_des
        return t1

    def tau(self, x: np.ndarray) -> np.ndarray:
        return x[self.off_tau:self.off_tau + self.nu]


def proxsuite_whole_body_method(w: Workload):
    qp_data = WholeBodyQp(w)
    return proxsuite_dense_method(
        "proxsuite_whole_body_python", "torque", qp_data, lambda version, qp_us, it: (
            f"ProxSuite {version} dense QP in (a, tau, lambda_c) from Python ({qp_data.n_x} "
            f"variables, {qp_data.n_eq} equalities: M_hat a + h_hat = S^T tau + J_c^T lambda_c, "
            f"a = a_des), cost 1/2 tau^T tau; M_hat, h_hat, J_c and a_des from one "
            f"WholeBodyController.try_step (which also computes the analytic tau: the whole step "
            f"counts it), solve_us: after it; eps_abs {PROXSUITE_EPS_ABS:g}, warm start; the "
            f"ProxSuite calls (update + solve) take {qp_us:.1f} us (median); mean {it:.1f} "
            f"iterations"))


# --- TSID's job ----------------------------------------------------------------------------------


def tsid_whole_body_job(w: Workload) -> dict:
    """The job of tsid_worker.py's floating-base formulation: the URDF, the joints locked and
    their values, the contacts, the hand frames and, per state, q, v, the hands' references
    (from the object's: pose, twist and classical acceleration of each grasp frame), the CoM
    reference; the controller's gains."""
    s = w.system
    obj = s.object
    grasps = [np.asarray(obj.grasp_a), np.asarray(obj.grasp_b)]
    states = []
    for st in w.states:
        v_o, w_o = st.v_des[:3], st.v_des[3:]
        a_o, al_o = st.vdot_des[:3], st.vdot_des[3:]
        hands = []
        for G in grasps:
            T = st.pose_des @ G
            r = T[:3, 3] - st.pose_des[:3, 3]
            vel = np.concatenate([v_o + np.cross(w_o, r), w_o])
            acc = np.concatenate([a_o + np.cross(al_o, r) + np.cross(w_o, np.cross(w_o, r)), al_o])
            hands.append({"pose": T.tolist(), "velocity": vel.tolist(), "acceleration": acc.tolist()})
        states.append({"q": st.q.tolist(), "v": st.v.tolist(), "hands": hands,
                       "com": st.com_des.tolist(), "vcom": st.vcom_des.tolist(),
                       "acom": st.acom_des.tolist()})
    return {
        "floating_base": True, "urdf": w.urdf, "locked_values": w.extra["locked_values"],
        "joint_names": list(s.joint_names), "frames": [s.frame_a, s.frame_b],
        "contacts": [{"frame": c["frame"], "point": c["type"] == ContactType.POINT,
                      "friction": c["friction"], "half_lengths": [c["half_length_x"],
                                                                  c["half_length_y"]]}
                     for c in s.world_contacts],
        "q_posture": np.asarray(s.reference_configuration).tolist(),
        "gains": {"hand_kp": KP, "hand_kd": KD, "com_kp": COM_KP, "com_kd": COM_KD,
                  "posture_kp": POSTURE_KP, "posture_kd": POSTURE_KD},
        "states": states,
    }


def time_tsid_whole_body_python(w: Workload, repeats: int, python: str | None) -> dict:
    """Times TSID's floating-base formulation in `python` (a separate environment). Raises
    RuntimeError with a reason."""
    from bimanual.bench.methods import check_tsid_python, run_tsid_worker, tsid_timing

    check_tsid_python(python)
    res = run_tsid_worker({**tsid_whole_body_job(w), "repeats": repeats}, python)
    contacts = ", ".join(f"{c['frame']} ({c['type'].name.lower()})" for c in w.system.world_contacts)
    return {
        **tsid_timing(res),
        "note": (f"TSID {res['tsid']} (Pinocchio {res['pin']}, separate environment): its own "
                 f"floating-base formulation (InverseDynamicsFormulationAccForce, free-flyer "
                 f"RobotWrapper, {res['n_actuated']} actuated joints): the world contacts "
                 f"{contacts} as rigid contacts (Contact6d on the soles' corners, ContactPoint "
                 f"for points; friction pyramids), a CoM task, both hands as SE3 tasks tracking "
                 f"the object's reference through the grasps, a posture task (weight 1e-3), "
                 f"eiquadprog-fast: {res['n_var']} variables, {res['n_eq']} equalities, "
                 f"{res['n_in']} inequalities. A comparable problem, not the same one (TSID "
                 f"cannot hold a free object: its hands carry no box): tau is not compared. "
                 f"solve_us: solver.solve + getActuatorForces after computeProblemData"),
    }
