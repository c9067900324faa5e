"""Shared helpers of the Python test suite: systems, constraint-consistent states, a closed-chain
plant built independently of the controller (Pinocchio's constrained dynamics with the object as
its own body welded to both hands), and ``assert_close``.

Conventions of the library under test ([Shahbazi], docs): k-vectors are world-aligned at their
point, linear part first; lambda_i is the force of the object on hand i.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before any import of mujoco: offscreen rendering

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import pytest
from scipy.linalg import null_space

import bimanual

#: Rows of a 6-D (linear; angular) spatial vector that the planar task space keeps: vx, vy, wz.
PLANAR_ROWS = [0, 1, 5]

SYSTEM_NAMES = ("paper", "authors", "baxter")


# --- assertions ------------------------------------------------------------------------------------


def assert_close(a, b, atol, name, rtol=0.0):
    """Assert |a - b| <= atol + rtol |b| elementwise; on failure print both values and the worst
    entry. Non-finite values always fail (nothing may be NaN silently)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    assert a.shape == b.shape, f"{name}: shapes differ, got {a.shape} and {b.shape}"
    assert np.all(np.isfinite(a)), f"{name}: non-finite values in the first argument:\n{a}"
    assert np.all(np.isfinite(b)), f"{name}: non-finite values in the second argument:\n{b}"
    err = np.abs(a - b)
    bound = atol + rtol * np.abs(b)
    if not np.all(err <= bound):
        worst = np.unravel_index(np.argmax(err - bound), err.shape) if err.ndim else ()
        with np.printoptions(precision=12, linewidth=150):
            pytest.fail(
                f"{name}: max |a - b| = {err.max():.3e} > atol = {atol:.1e} (rtol = {rtol:.1e}) "
                f"at index {tuple(int(i) for i in worst)}\n a = {a}\n b = {b}\n a - b = {a - b}"
            )


def fd_tolerance(step, scale=1.0):
    """Error bound of a central difference with this step: truncation ~ step^2 times a third
    derivative of order `scale`, rounding ~ eps |f| / step; a factor 10 of safety."""
    return 10.0 * scale * (step**2 + np.finfo(float).eps / step)


# --- systems ---------------------------------------------------------------------------------------


def baxter_system(**kwargs):
    """bimanual.baxter_box_system(): Baxter's arms (nv = 14, k = 6) holding a 2 kg box."""
    return bimanual.baxter_box_system(**kwargs)


def make_system(name):
    """A fresh SystemModel: "paper", "authors" (planar) or "baxter" (spatial)."""
    if name == "baxter":
        return baxter_system()
    return bimanual.paper_planar_system(name)


@pytest.fixture(params=SYSTEM_NAMES)
def system_name(request):
    return request.param


@pytest.fixture
def system(system_name):
    return make_system(system_name)


@pytest.fixture
def baxter():
    return baxter_system()


COSTS = (bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE)


@pytest.fixture(params=COSTS, ids=["torque", "contact_force"])
def cost(request):
    return request.param


# --- states and references -------------------------------------------------------------------------


def consistent_velocity(system, q, rng, speed=0.5):
    """v = N z with N an orthonormal basis of null(J_g(q)): J_g v = 0, eq. (6); |v| = speed."""
    ctrl = bimanual.Controller(system)
    ctrl.compute_terms(q, np.zeros(system.nv))
    N = null_space(ctrl.terms()["J_g"])  # (nv, nv - k)
    v = N @ rng.standard_normal(N.shape[1])
    return speed * v / np.linalg.norm(v)


def offset_reference(system, terms, rng, distance=0.03, angle=0.05, speed=0.1):
    """An object reference near the current pose: (pose_des, v_des, vdot_des) for Controller.step.
    Planar pose_des is z = (x, y, theta); spatial a 4x4 pose."""
    k = system.k
    v_des = speed * rng.standard_normal(k)
    vdot_des = speed * rng.standard_normal(k)
    if system.task_space == bimanual.TaskSpace.PLANAR:
        dz = np.array([distance, -distance, angle]) * rng.uniform(0.5, 1.0, 3)
        return terms["z_o"] + dz, v_des, vdot_des
    T = np.eye(4)
    T[:3, 3] = terms["p_o"] + distance * rng.uniform(-1.0, 1.0, 3)
    axis = rng.standard_normal(3)
    T[:3, :3] = pin.exp3(angle * axis / np.linalg.norm(axis)) @ terms["R_o"]
    return T, v_des, vdot_des


def stepped_controller(system, cost=bimanual.CostKind.TORQUE, seed=0, speed=0.5, **settings):
    """A Controller after one step at the reference configuration with a constraint-consistent
    nonzero velocity and a reference offset from the current pose. Returns (controller, q, v)."""
    rng = np.random.default_rng(seed)
    q = system.reference_configuration
    v = consistent_velocity(system, q, rng, speed)
    ctrl = bimanual.Controller(system, cost=cost, **settings)
    ctrl.compute_terms(q, v)
    pose_des, v_des, vdot_des = offset_reference(system, ctrl.terms(), rng)
    ctrl.step(q, v, pose_des, v_des, vdot_des)
    return ctrl, q, v


def random_spd(rng, n, condition=10.0):
    """A random symmetric positive definite n x n matrix with eigenvalues in [1, condition]."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ np.diag(np.linspace(1.0, condition, n)) @ Q.T


def skew(p):
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def lever_map(system, p):
    """G_oi of eq. (3) from p = p_{o/i}: v_i = v_o + p x w. Planar [[1, 0, p_y], [0, 1, -p_x],
    [0, 0, 1]]."""
    if system.task_space == bimanual.TaskSpace.PLANAR:
        return np.array([[1.0, 0.0, p[1]], [0.0, 1.0, -p[0]], [0.0, 0.0, 1.0]])
    G = np.eye(6)
    G[:3, 3:] = skew(p)
    return G


def task_rows(system):
    return PLANAR_ROWS if system.task_space == bimanual.TaskSpace.PLANAR else list(range(6))


# --- the robot in Pinocchio ------------------------------------------------------------------------


class PinocchioRobot:
    """The system's robot as a pinocchio.Model (bimanual.to_pinocchio) with forward kinematics of
    the hands and of the object (placed from hand b through grasp_b, eq. (4))."""

    def __init__(self, system):
        self.system = system
        self.model = bimanual.to_pinocchio(system)
        self.data = self.model.createData()
        self.fid_a = self.model.getFrameId(system.frame_a)
        self.fid_b = self.model.getFrameId(system.frame_b)
        obj = system.object
        self.b_M_o = pin.SE3(obj.grasp_b).inverse()  # object frame seen from hand b
        self.a_M_o = pin.SE3(obj.grasp_a).inverse()

    def placements(self, q):
        """World placements (SE3) of hand a, hand b and the object (from hand b)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMa = self.data.oMf[self.fid_a].copy()
        oMb = self.data.oMf[self.fid_b].copy()
        return oMa, oMb, oMb * self.b_M_o

    def integrate(self, q, v, t):
        return pin.integrate(self.model, q, t * v)

    def jacobians(self, q):
        """(6, nv) LOCAL_WORLD_ALIGNED Jacobians of both hands."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.framesForwardKinematics(self.model, self.data, q)
        J_a = pin.getFrameJacobian(self.model, self.data, self.fid_a, pin.LOCAL_WORLD_ALIGNED)
        J_b = pin.getFrameJacobian(self.model, self.data, self.fid_b, pin.LOCAL_WORLD_ALIGNED)
        return J_a, J_b

    def drifts(self, q, v):
        """Classical accelerations of both hands at a = 0 (Jdot_i v), 6-D, world-aligned."""
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
        pin.updateFramePlacements(self.model, self.data)
        acc = [
            pin.getFrameClassicalAcceleration(
                self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED
            ).vector
            for fid in (self.fid_a, self.fid_b)
        ]
        return acc[0], acc[1]


def rotation_rate(R_plus, R_minus, step):
    """World angular velocity from a central difference of rotations: log3(R+ R-^T) / (2 step)."""
    return pin.log3(R_plus @ R_minus.T) / (2.0 * step)


# --- an independent closed-chain plant -------------------------------------------------------------


class WeldedObjectPlant:
    """Robot + object as one Pinocchio model: the object is a free body (JointModelPlanar in the
    plane, JointModelFreeFlyer in space) with its CoM frame at its joint, welded to both hands by
    two CONTACT_6D RigidConstraintModels (joint1 = the hand's joint at the hand frame, joint2 = the
    object's joint at the grasp placement, LOCAL). Forward dynamics by
    pinocchio.constraintDynamics with a proximal solver: mu > 0 because the planar welds are
    redundant (out-of-plane directions).

    Nothing here uses the controller's formulation (no J_g, no M_hat, no projector)."""

    def __init__(self, system, mu=1e-8, accuracy=1e-12, max_iter=500):
        self.system = system
        self.planar = system.task_space == bimanual.TaskSpace.PLANAR
        model = bimanual.to_pinocchio(system)
        self.nq_r, self.nv_r = model.nq, model.nv
        obj = system.object
        joint = pin.JointModelPlanar() if self.planar else pin.JointModelFreeFlyer()
        self.jo = model.addJoint(0, joint, pin.SE3.Identity(), "held_object")
        model.appendBodyToJoint(
            self.jo, pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia)), pin.SE3.Identity()
        )
        self.model = model
        self.data = model.createData()
        self.hand_frames = [model.frames[model.getFrameId(n)] for n in (system.frame_a, system.frame_b)]
        self.constraints = [
            pin.RigidConstraintModel(
                pin.ContactType.CONTACT_6D, model, f.parentJoint, f.placement, self.jo,
                pin.SE3(G), pin.ReferenceFrame.LOCAL,
            )
            for f, G in zip(self.hand_frames, (obj.grasp_a, obj.grasp_b))
        ]
        self.constraint_datas = [c.createData() for c in self.constraints]
        pin.initConstraintDynamics(self.model, self.data, self.constraints, self.constraint_datas)
        self.prox = pin.ProximalSettings(accuracy, mu, max_iter)

    def full_state(self, q, v, p_o, R_o, v_o):
        """(q_full, v_full) from the arms' state and the object's CoM pose and world-aligned twist."""
        if self.planar:
            theta = np.arctan2(R_o[1, 0], R_o[0, 0])
            q_obj = np.array([p_o[0], p_o[1], np.cos(theta), np.sin(theta)])
            lin = R_o.T @ np.array([v_o[0], v_o[1], 0.0])
            v_obj = np.array([lin[0], lin[1], v_o[2]])
        else:
            q_obj = pin.SE3ToXYZQUAT(pin.SE3(R_o, p_o))
            v_obj = np.concatenate([R_o.T @ v_o[:3], R_o.T @ v_o[3:]])
        return np.concatenate([q, q_obj]), np.concatenate([v, v_obj])

    def forward(self, q, v, tau, p_o, R_o, v_o):
        """Returns (a (nv), lambda (2k), lambda_6d (12)) under joint torque S^T tau and the system's
        viscous damping. lambda is in the library's convention: world-aligned at the grasp point,
        linear first, force of the object on the hand (planar: x, y, theta components)."""
        s = self.system
        q_full, v_full = self.full_state(q, v, p_o, R_o, v_o)
        tau_joint = s.actuation.T @ tau - s.damping * v
        tau_full = np.concatenate([tau_joint, np.zeros(self.model.nv - self.nv_r)])
        a_full = pin.constraintDynamics(
            self.model, self.data, q_full, v_full, tau_full, self.constraints,
            self.constraint_datas, self.prox,
        )
        # data.lambda_c: the force on joint1 (the hand), in the LOCAL frame of joint1_placement
        # (the hand frame, origin at the grasp point): rotate it to the world's axes.
        pin.framesForwardKinematics(self.model, self.data, q_full)
        lam6 = []
        for i, frame_name in enumerate((s.frame_a, s.frame_b)):
            R = self.data.oMf[self.model.getFrameId(frame_name)].rotation
            f = self.data.lambda_c[6 * i : 6 * i + 6]
            lam6.append(np.concatenate([R @ f[:3], R @ f[3:]]))
        lam6 = np.concatenate(lam6)
        rows = PLANAR_ROWS if self.planar else list(range(6))
        lam = np.concatenate([lam6[rows], lam6[6 + np.array(rows)]])
        return a_full[: self.nv_r].copy(), lam, lam6


# --- isolated calls --------------------------------------------------------------------------------


def run_isolated(calls):
    """Run each Python expression (numpy as np, bimanual imported) in a fresh interpreter, so
    that a call that reads out of bounds cannot take the test session down. Returns, per
    expression, {"error": type name or None, "message": str, "result": repr, "crashed": bool}."""
    script = textwrap.dedent(
        """
        import json, sys
        import numpy as np
        import bimanual
        out = []
        for expr in json.loads(sys.argv[1]):
            try:
                value = eval(expr)
                out.append({"error": None, "message": "", "result": repr(value)})
            except Exception as e:
                out.append({"error": type(e).__name__, "message": str(e), "result": None,
                            "mro": [c.__name__ for c in type(e).__mro__]})
        print("RESULT" + json.dumps(out))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, json.dumps(list(calls))],
        capture_output=True, text=True, timeout=120,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT"):
            return json.loads(line[len("RESULT"):])
    return [{"error": None, "message": proc.stderr[-2000:], "result": None, "crashed": True}
            for _ in calls]
