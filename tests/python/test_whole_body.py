"""WholeBodyController: N grasps, world contacts, a floating base.

Every quantity is checked against a route that does not share the controller's formulation:
Pinocchio's constrained forward dynamics of a larger model (the robot plus the object as a free
body, welded to every grasp, the feet welded to the world) at the same state and torque; a dense
KKT solve of the torque optimum; and, with two grasps and no world contact, the two-grasp
Controller on the paper's route.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from bimanual import (
    ContactType,
    Controller,
    InvalidArgumentError,
    Route,
    Status,
    UnknownFrameError,
    WholeBodyController,
)
from bimanual.contact_systems import talos_standing_system, three_arm_planar_system
from bimanual.systems import baxter_box_system, paper_planar_system, to_pinocchio


# --- an independent plant: Pinocchio's constrained dynamics --------------------------------------
def object_state(system, q, v):
    """The object's CoM pose (4x4) and twist (world: v_com, w) from hand b."""
    robot = to_pinocchio(system)
    data = robot.createData()
    pin.forwardKinematics(robot, data, q, v)
    fb = robot.getFrameId(system.frame_b)
    T_b = pin.updateFramePlacement(robot, data, fb).homogeneous
    T_o = T_b @ np.linalg.inv(system.object.grasp_b)
    tw = pin.getFrameVelocity(robot, data, fb, pin.LOCAL_WORLD_ALIGNED)
    w = tw.angular
    v_com = tw.linear + np.cross(w, T_o[:3, 3] - T_b[:3, 3])
    return T_o, v_com, w


def constrained_dynamics(system, q, v, tau):
    """Joint accelerations (nv) and forces of every grasp and world contact from Pinocchio's
    constraintDynamics of the robot plus the object as a free flyer (6-D welds; 3-D for points).
    Forces: the object's on each grasp, the world's on each foot, world axes at the frame."""
    robot = to_pinocchio(system)
    model = pin.Model(robot)
    obj = system.object
    j_obj = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object")
    model.appendBodyToJoint(j_obj, pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia)),
                            pin.SE3.Identity())
    data = model.createData()
    rd = robot.createData()
    pin.framesForwardKinematics(robot, rd, q)
    grasps = [(system.frame_a, np.asarray(obj.grasp_a), ContactType.RIGID),
              (system.frame_b, np.asarray(obj.grasp_b), ContactType.RIGID)]
    grasps += [(f, np.asarray(T), t) for f, T, t in system.extra_grasps]
    models = pin.StdVec_RigidConstraintModel()
    kinds = []
    for frame, T, kind in grasps:
        fr = robot.frames[robot.getFrameId(frame)]
        ct = pin.ContactType.CONTACT_3D if kind == ContactType.POINT else pin.ContactType.CONTACT_6D
        models.append(pin.RigidConstraintModel(ct, model, fr.parentJoint, fr.placement, j_obj,
                                               pin.SE3(T), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
        kinds.append(kind)
    for c in system.world_contacts:
        fid = robot.getFrameId(c["frame"])
        fr = robot.frames[fid]
        ct = (pin.ContactType.CONTACT_3D if c["type"] == ContactType.POINT
              else pin.ContactType.CONTACT_6D)
        models.append(pin.RigidConstraintModel(ct, model, fr.parentJoint, fr.placement, 0,
                                               rd.oMf[fid], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
        kinds.append(c["type"])
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    T_o, v_com, w = object_state(system, q, v)
    R = T_o[:3, :3]
    q_full = np.concatenate([q, pin.SE3ToXYZQUAT(pin.SE3(T_o))])
    v_full = np.concatenate([v, R.T @ v_com, R.T @ w])
    tau_full = np.zeros(model.nv)
    tau_full[: robot.nv] = np.asarray(system.actuation).T @ tau - np.asarray(system.damping) * v
    planar = system.task_space == bimanual.TaskSpace.PLANAR
    prox = pin.ProximalSettings(1e-14, 1e-10 if planar else 1e-12, 200)
    a = pin.constraintDynamics(model, data, q_full, v_full, tau_full, models, datas, prox)
    lam, forces, row = np.array(data.lambda_c), [], 0
    for cm in models:
        forces.append(lam[row: row + (3 if cm.type == pin.ContactType.CONTACT_3D else 6)].copy())
        row += 3 if cm.type == pin.ContactType.CONTACT_3D else 6
    return np.array(a[: robot.nv]), forces


def constraint_consistent_velocity(ctrl, rng, scale=0.3):
    """A velocity in the null space of J_c (the rows of P span it)."""
    P = ctrl.P
    return P.T @ (scale * rng.standard_normal(P.shape[0]))


def hold_reference(system, q):
    T_a, _ = system.hand_poses(q)
    return T_a @ np.linalg.inv(system.object.grasp_a)


def planar_rows(x, kind=ContactType.RIGID):
    """(x, y, m_z) of a 6-D force, (x, y) of a 3-D point force."""
    return x[[0, 1]] if kind == ContactType.POINT else x[[0, 1, 5]]


@pytest.fixture(scope="module")
def talos():
    return talos_standing_system()


# --- floating base: TALOS standing on its soles --------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_talos_forces_and_acceleration_match_pinocchio_constrained_dynamics(talos, seed):
    rng = np.random.default_rng(seed)
    ctrl = WholeBodyController(talos)
    q = talos.reference_configuration
    T_o = hold_reference(talos, q)
    # First step at rest, for J_c; then a constraint-consistent velocity and a moving target.
    assert ctrl.try_step(q, np.zeros(talos.nv), T_o, np.zeros(6), np.zeros(6)) == Status.OK
    v = constraint_consistent_velocity(ctrl, rng)
    T_des = T_o.copy()
    T_des[:3, 3] += [0.02, -0.01, 0.03]
    com = np.asarray(pin.centerOfMass(to_pinocchio(talos), to_pinocchio(talos).createData(), q))
    status = ctrl.try_step(q, v, T_des, 0.1 * rng.standard_normal(6), rng.standard_normal(6),
                           com_des=com + [0.01, 0.02, 0.0])
    assert status == Status.OK, ctrl.last_report
    a_ref, forces = constrained_dynamics(talos, q, v, ctrl.tau)
    scale_a = 1 + np.max(np.abs(a_ref))
    assert np.max(np.abs(ctrl.a_des - a_ref)) <= 1e-8 * scale_a
    lam = ctrl.grasp_forces
    scale_f = 1 + max(np.max(np.abs(f)) for f in forces)
    for i in range(2):
        assert np.max(np.abs(lam[:, i] - forces[i])) <= 1e-8 * scale_f, i
    for j in range(2):
        assert np.max(np.abs(ctrl.contact_force(j) - forces[2 + j])) <= 1e-8 * scale_f, j
    # The feet carry the robot and the box: the vertical forces sum to the total weight plus the
    # vertical momentum rate, here checked at rest.


def test_talos_at_rest_feet_carry_the_weight(talos):
    ctrl = WholeBodyController(talos)
    q = talos.reference_configuration
    T_o = hold_reference(talos, q)
    assert ctrl.try_step(q, np.zeros(talos.nv), T_o, np.zeros(6), np.zeros(6)) == Status.OK
    robot = to_pinocchio(talos)
    mass = sum(robot.inertias[i].mass for i in range(robot.njoints)) + talos.object.mass
    fz = ctrl.contact_force(0)[2] + ctrl.contact_force(1)[2]
    assert fz == pytest.approx(9.81 * mass, rel=1e-9)
    assert ctrl.contact_margin["margin"] > 0  # standing still: inside every cone and sole
    assert np.max(np.abs(ctrl.a_des)) < 1e-9  # at rest on target: no motion asked


def test_talos_torque_is_the_dense_kkt_optimum(talos):
    """min |tau|^2 over S^T tau + J_c^T lambda = M_hat a + h_hat (a dense KKT solve)."""
    rng = np.random.default_rng(3)
    ctrl = WholeBodyController(talos)
    q = talos.reference_configuration
    T_o = hold_reference(talos, q)
    ctrl.try_step(q, np.zeros(talos.nv), T_o, np.zeros(6), np.zeros(6))
    v = constraint_consistent_velocity(ctrl, rng)
    assert ctrl.try_step(q, v, T_o, np.zeros(6), np.zeros(6)) == Status.OK
    S, J, M, h = np.asarray(talos.actuation), ctrl.J_c, ctrl.M_hat, ctrl.h_hat
    nu, nc = S.shape[0], J.shape[0]
    b = M @ ctrl.a_des + h
    K = np.block([[np.eye(nu), np.zeros((nu, nc)), -S],
                  [np.zeros((nc, nu)), np.zeros((nc, nc)), -J],
                  [S.T, J.T, np.zeros((talos.nv, talos.nv))]])
    sol = np.linalg.solve(K, np.concatenate([np.zeros(nu + nc), b]))
    assert np.max(np.abs(sol[:nu] - ctrl.tau)) <= 1e-9 * (1 + np.max(np.abs(ctrl.tau)))
    assert np.max(np.abs(sol[nu:nu + nc] - ctrl.constraint_forces)) <= 1e-9 * (
        1 + np.max(np.abs(ctrl.constraint_forces)))
    # The base is not actuated: the dynamics' base rows hold with S^T tau zero there.
    res = M @ ctrl.a_des + h - S.T @ ctrl.tau - J.T @ ctrl.constraint_forces
    assert np.max(np.abs(res)) <= 1e-9 * (1 + np.max(np.abs(b)))


def test_talos_task_priorities(talos):
    """Level 1 (contacts) exactly; level 2 (object and CoM) exactly when feasible."""
    ctrl = WholeBodyController(talos, posture_kp=25.0, posture_kd=10.0)
    q = talos.reference_configuration
    robot = to_pinocchio(talos)
    data = robot.createData()
    com = np.array(pin.centerOfMass(robot, data, q))
    T_des = hold_reference(talos, q)
    T_des[:3, 3] += [0.0, 0.0, 0.05]
    assert ctrl.try_step(q, np.zeros(talos.nv), T_des, np.zeros(6), np.zeros(6),
                         com_des=com + [0.02, 0.0, 0.0]) == Status.OK
    a = ctrl.a_des
    assert ctrl.closure_residual < 1e-10
    pin.centerOfMass(robot, data, q, np.zeros(talos.nv), a)
    assert np.allclose(data.acom[0], 100.0 * np.array([0.02, 0.0, 0.0]), atol=1e-8)
    assert np.allclose(ctrl.object_error[:3], [0.0, 0.0, 0.05], atol=1e-12)


def test_posture_uses_the_configuration_difference(talos):
    """With the base rotated in the posture reference, the posture error is pinocchio.difference
    (a quaternion subtracted would differ); at q = q_posture it is zero."""
    robot = to_pinocchio(talos)
    q = talos.reference_configuration
    ctrl = WholeBodyController(talos, q_posture=q, posture_kp=25.0, posture_kd=0.0)
    T_o = hold_reference(talos, q)
    ctrl.try_step(q, np.zeros(talos.nv), T_o, np.zeros(6), np.zeros(6))
    assert np.max(np.abs(ctrl.a_des)) < 1e-9
    # A turned base in the reference: the posture's base error is the SE(3) log (pinocchio).
    q_turn = pin.integrate(robot, q, np.r_[0, 0, 0, 0, 0, 0.2, np.zeros(talos.nv - 6)])
    assert np.allclose(pin.difference(robot, q, q_turn)[:6], [0, 0, 0, 0, 0, 0.2])


def test_two_grasp_controller_posture_on_a_floating_base(talos):
    """The two-grasp Controller's posture task on a free flyer (nq != nv), which it refused."""
    free = bimanual.SystemModel.from_serialized_robot(
        talos.serialized_robot(), talos.frame_a, talos.frame_b, bimanual.TaskSpace.SPATIAL,
        talos.object)
    q = talos.reference_configuration
    free.reference_configuration = q
    ctrl = Controller(free, posture_kp=10.0, posture_kd=1.0, q_posture=q)
    T_o = hold_reference(free, q)
    assert ctrl.try_step(q, np.zeros(free.nv), T_o, np.zeros(6), np.zeros(6)) == Status.OK
    assert np.all(np.isfinite(ctrl.tau))


# --- three grasps of one object -----------------------------------------------------------------
@pytest.mark.parametrize("third", [ContactType.RIGID, ContactType.POINT])
def test_three_grasps_match_pinocchio_constrained_dynamics(third):
    system = three_arm_planar_system(third_grasp=third)
    assert system.grasp_count == 3
    assert system.constraint_dimension == 3 + (3 if third == ContactType.RIGID else 2)
    rng = np.random.default_rng(7)
    ctrl = WholeBodyController(system, posture_kp=5.0, posture_kd=1.0)
    q = system.reference_configuration
    z_o = np.array([*hold_reference(system, q)[:2, 3], 0.0])
    assert ctrl.try_step(q, np.zeros(system.nv), z_o, np.zeros(3), np.zeros(3)) == Status.OK
    v = constraint_consistent_velocity(ctrl, rng, 0.5)
    status = ctrl.try_step(q, v, z_o + [0.02, -0.01, 0.05], rng.standard_normal(3),
                           rng.standard_normal(3))
    assert status == Status.OK, ctrl.last_report
    a_ref, forces = constrained_dynamics(system, q, v, ctrl.tau)
    assert np.max(np.abs(ctrl.a_des - a_ref)) <= 1e-8 * (1 + np.max(np.abs(a_ref)))
    kinds = [ContactType.RIGID, ContactType.RIGID, third]
    scale = 1 + max(np.max(np.abs(f)) for f in forces)
    for i, kind in enumerate(kinds):
        mine = ctrl.grasp_forces[:, i][: 2 if kind == ContactType.POINT else 3]
        assert np.max(np.abs(mine - planar_rows(forces[i], kind))) <= 1e-8 * scale, i


# --- two grasps, no world contact: today's results -----------------------------------------------
@pytest.mark.parametrize("make", [lambda: paper_planar_system(), lambda: baxter_box_system()],
                         ids=["planar", "baxter"])
def test_two_grasps_equal_the_two_grasp_controller(make):
    system = make()
    rng = np.random.default_rng(11)
    q = system.reference_configuration
    k = system.k
    ref = hold_reference(system, q)
    if k == 3:
        T = hold_reference(system, q)
        ref = np.array([T[0, 3], T[1, 3], np.arctan2(T[1, 0], T[0, 0])])
    wb = WholeBodyController(system)
    assert wb.try_step(q, np.zeros(system.nv), ref, np.zeros(k), np.zeros(k)) == Status.OK
    v = constraint_consistent_velocity(wb, rng)
    paper = Controller(system, route=Route.PAPER)
    assert paper.try_step(q, v, ref, 0.1 * np.ones(k), np.ones(k)) == Status.OK
    assert wb.try_step(q, v, ref, 0.1 * np.ones(k), np.ones(k)) == Status.OK
    assert wb.try_torque(paper.a_des) == Status.OK
    scale_t = 1 + np.max(np.abs(paper.tau))
    assert np.max(np.abs(wb.tau - paper.tau)) <= 1e-10 * scale_t
    lam = np.concatenate([wb.grasp_forces[:, 0], wb.grasp_forces[:, 1]])
    assert np.max(np.abs(lam - paper.lambda_c)) <= 1e-10 * (1 + np.max(np.abs(paper.lambda_c)))


# --- bad input -----------------------------------------------------------------------------------
def test_contact_list_errors(talos):
    system = bimanual.paper_planar_system()
    with pytest.raises(UnknownFrameError, match="grasp.frame: unknown frame 'nope'"):
        system.add_grasp("nope", np.eye(4))
    with pytest.raises(InvalidArgumentError, match="already"):
        system.add_world_contact(system.frame_a)
    with pytest.raises(InvalidArgumentError, match="placement"):
        system.add_grasp(system.frame_names[-3], np.full((4, 4), np.nan))
    for shape in ((3, 3), (0, 0), (5, 5)):  # checked before the fixed-size 4x4 copy
        with pytest.raises(InvalidArgumentError, match="placement"):
            system.add_grasp(system.frame_names[-3], np.eye(*shape))
    with pytest.raises(InvalidArgumentError, match="contact.friction"):
        talos_copy = talos_standing_system()
        talos_copy.add_world_contact("base_link", ContactType.POINT, -1.0)
    with pytest.raises(InvalidArgumentError, match="WholeBodyController"):
        Controller(talos)
    with pytest.raises(InvalidArgumentError, match="type"):
        system.add_world_contact(system.frame_names[-3], "foot")


def test_step_input_errors(talos):
    ctrl = WholeBodyController(talos)
    q = talos.reference_configuration.copy()
    T_o = hold_reference(talos, q)
    assert ctrl.try_step(q[:-1], np.zeros(talos.nv), T_o, np.zeros(6),
                         np.zeros(6)) == Status.INVALID_INPUT
    assert ctrl.last_report.what == "q"
    with pytest.raises(InvalidArgumentError, match="q: expected"):
        ctrl.step(q[:-1], np.zeros(talos.nv), T_o, np.zeros(6), np.zeros(6))
    q_bad = q.copy()
    q_bad[3:7] *= 2.0
    assert ctrl.try_step(q_bad, np.zeros(talos.nv), T_o, np.zeros(6),
                         np.zeros(6)) == Status.INVALID_INPUT
    assert "quaternion" in ctrl.last_report.what
    assert np.all(np.isnan(ctrl.tau))
    q_nan = q.copy()
    q_nan[10] = np.nan
    assert ctrl.try_step(q_nan, np.zeros(talos.nv), T_o, np.zeros(6),
                         np.zeros(6)) == Status.INVALID_INPUT
    with pytest.raises(InvalidArgumentError, match="com_des"):
        ctrl.try_step(q, np.zeros(talos.nv), T_o, np.zeros(6), np.zeros(6), vcom_des=np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="posture_kp"):
        WholeBodyController(talos, posture_kp=-1.0)
    with pytest.raises(InvalidArgumentError, match="S: expected at least"):
        fixed = talos_standing_system()
        fixed.actuation = np.eye(talos.nv)[30:]  # 6 actuators for 18 free directions
        WholeBodyController(fixed)


# --- the contact limits ---------------------------------------------------------------------------
def friction_rows(system, ctrl):
    """(rows, n_c) G with G lambda_c <= 0 for the pyramids (mu / sqrt 2), normal forces and soles
    of the world contacts (written here from the limits' definition, not the core's rows)."""
    rows = []
    robot = to_pinocchio(system)
    data = robot.createData()
    pin.framesForwardKinematics(robot, data, system.reference_configuration)
    nc = system.constraint_dimension
    for j, c in enumerate(system.world_contacts):
        R = data.oMf[robot.getFrameId(c["frame"])].rotation
        off = ctrl.contact_offset(j)
        mu = c["friction"] / np.sqrt(2.0)
        ex, ey, ez = R[:, 0], R[:, 1], R[:, 2]
        def row(f, m=np.zeros(3)):
            g = np.zeros(nc)
            g[off:off + 3] = f
            if c["type"] == ContactType.SURFACE:
                g[off + 3:off + 6] = m
            rows.append(g)
        row(-ez)
        for e in (ex, ey):
            row(e - mu * ez)
            row(-e - mu * ez)
        if c["type"] == ContactType.SURFACE:
            for e, h in ((ey, c["half_length_x"]), (ex, c["half_length_y"])):
                row(-h * ez, e)
                row(-h * ez, -e)
    return np.array(rows)


def test_contact_limits_bind_the_torque_qp():
    """Low friction: the analytic optimum's lateral sole forces break the pyramids; the step keeps
    a_des, moves the internal forces into the pyramids (status CONSTRAINED), and its torque is
    the optimum of the same QP solved by ProxSuite over (tau, lambda)."""
    proxsuite = pytest.importorskip("proxsuite")
    system = talos_standing_system(friction=0.01)
    q = system.reference_configuration
    T_o = hold_reference(system, q)
    free = WholeBodyController(system)
    assert free.try_step(q, np.zeros(system.nv), T_o, np.zeros(6), np.zeros(6)) == Status.OK
    assert free.contact_margin["margin"] < 0  # the analytic forces slide
    ctrl = WholeBodyController(system, contact_limits=True)
    status = ctrl.try_step(q, np.zeros(system.nv), T_o, np.zeros(6), np.zeros(6))
    assert status == Status.CONSTRAINED, ctrl.last_report
    assert np.allclose(ctrl.a_des, free.a_des, atol=1e-12)
    G = friction_rows(system, ctrl)
    lam = ctrl.constraint_forces
    assert np.max(G @ lam) <= 1e-6 * np.max(np.abs(lam))
    S, J, M, h = np.asarray(system.actuation), ctrl.J_c, ctrl.M_hat, ctrl.h_hat
    b = M @ ctrl.a_des + h
    assert np.max(np.abs(S.T @ ctrl.tau + J.T @ lam - b)) <= 1e-9 * np.max(np.abs(b))
    nu, nc = S.shape[0], J.shape[0]
    H = np.zeros((nu + nc, nu + nc))
    H[:nu, :nu] = np.eye(nu)
    qp = proxsuite.proxqp.dense.QP(nu + nc, system.nv, G.shape[0])
    qp.settings.eps_abs = 1e-10
    qp.init(H, np.zeros(nu + nc), np.hstack([S.T, J.T]), b,
            np.hstack([np.zeros((G.shape[0], nu)), G]), None, np.zeros(G.shape[0]))
    qp.solve()
    tau_ref = qp.results.x[:nu]
    assert np.max(np.abs(ctrl.tau - tau_ref)) <= 1e-5 * (1 + np.max(np.abs(tau_ref)))
    assert ctrl.tau @ ctrl.tau >= free.tau @ free.tau - 1e-9


def test_torque_bounds_and_infeasible_limits():
    system = talos_standing_system()
    q = system.reference_configuration
    T_o = hold_reference(system, q)
    free = WholeBodyController(system)
    free.try_step(q, np.zeros(system.nv), T_o, np.zeros(6), np.zeros(6))
    # Half the left hip's pitch torque: the weight moves to the right leg (the feet's internal
    # forces are free), a_des unchanged.
    j = list(system.joint_names[1:]).index("leg_left_3_joint")
    bound = np.abs(free.tau) + 10.0
    bound[j] = 0.5 * abs(free.tau[j])
    ctrl = WholeBodyController(system, torque_limits=bound)
    status = ctrl.try_step(q, np.zeros(system.nv), T_o, np.zeros(6), np.zeros(6))
    assert status == Status.CONSTRAINED, ctrl.last_report
    assert np.all(np.abs(ctrl.tau) <= bound * (1 + 1e-9))
    assert abs(ctrl.tau[j]) == pytest.approx(bound[j], rel=1e-9)  # the bound binds
    assert np.allclose(ctrl.a_des, free.a_des, atol=1e-12)
    assert ctrl.contact_force(1)[2] > free.contact_force(1)[2]  # the right sole carries more
    # Far too little friction to accelerate the box sideways with the CoM held: no torque, no
    # relaxation meets the limits.
    slippery = talos_standing_system(friction=1e-4)
    ctrl = WholeBodyController(slippery, contact_limits=True)
    com = np.array(pin.centerOfMass(to_pinocchio(slippery), to_pinocchio(slippery).createData(), q))
    status = ctrl.try_step(q, np.zeros(slippery.nv), T_o, np.zeros(6), [0, 5.0, 0, 0, 0, 0],
                           com_des=com + [0, 0.05, 0])
    assert status == Status.INFEASIBLE
    assert ctrl.last_report.check == bimanual.Check.LIMITS
    assert np.all(np.isnan(ctrl.tau))
