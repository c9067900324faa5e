"""Two routes to one motion: the analytic tau of [Shahbazi], fed to a forward dynamics built
another way, must give back a_des and the predicted contact forces.

Route 1: Pinocchio's constrained forward dynamics with the object as its own free body welded to
both hands (conftest.WeldedObjectPlant).
Route 2: a dense KKT system assembled from Pinocchio's own M, h, hand Jacobians and drifts, plus
the object's Newton-Euler equations, unknowns (a, vdot_o, lambda).
"""

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from conftest import (
    PinocchioRobot,
    WeldedObjectPlant,
    assert_close,
    lever_map,
    make_system,
    stepped_controller,
    task_rows,
)

TOL = 1e-8


@pytest.mark.parametrize("seed", [0, 1])
def test_constrained_forward_dynamics_gives_back_a_des_and_lambda(system, cost, seed):
    ctrl, q, v = stepped_controller(system, cost=cost, seed=seed)
    t = ctrl.terms()
    plant = WeldedObjectPlant(system)
    a, lam, lam6 = plant.forward(q, v, ctrl.tau, t["p_o"], t["R_o"], t["v_o"])
    assert np.linalg.norm(ctrl.a_des) > 0.1
    assert_close(a, ctrl.a_des, TOL, "Pinocchio constraintDynamics a vs a_des")
    assert_close(lam, ctrl.lambda_c, TOL, "Pinocchio contact forces vs lambda_c")
    if system.task_space == bimanual.TaskSpace.PLANAR:
        # The out-of-plane components (fz, mx, my) of the redundant welds carry nothing.
        out = [2, 3, 4, 8, 9, 10]
        assert_close(lam6[out], np.zeros(6), TOL, "out-of-plane constraint forces")


def test_pinocchio_force_sign_is_the_object_on_the_hand(system):
    """Sign check of the conversion, without the library's forces: at rest under the analytic
    holding torque, Pinocchio's constraint forces on the hands add up to m_o g (the object
    weighs on the hands)."""
    q = system.reference_configuration
    ctrl = bimanual.Controller(system)
    ctrl.compute_terms(q, np.zeros(system.nv))
    t = ctrl.terms()
    if system.task_space == bimanual.TaskSpace.PLANAR:
        pose = t["z_o"]
    else:
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
    zero = np.zeros(system.k)
    tau = ctrl.step(q, np.zeros(system.nv), pose, zero, zero)
    a, _, lam6 = WeldedObjectPlant(system).forward(q, np.zeros(system.nv), tau, t["p_o"],
                                                   t["R_o"], zero)
    assert_close(a, np.zeros(system.nv), TOL, "the chain holds still")
    weight = system.object.mass * np.asarray(system.gravity)
    assert_close(lam6[:3] + lam6[6:9], weight, TOL, "f_a + f_b = m_o g")


def test_pinocchio_route_detects_a_wrong_torque(baxter):
    """The comparison has teeth: a slightly different torque gives a different motion."""
    ctrl, q, v = stepped_controller(baxter)
    t = ctrl.terms()
    plant = WeldedObjectPlant(baxter)
    tau = ctrl.tau.copy()
    tau[3] += 0.1
    a, lam, _ = plant.forward(q, v, tau, t["p_o"], t["R_o"], t["v_o"])
    assert np.abs(a - ctrl.a_des).max() > 1e-3


def dense_kkt_forward(system, q, v, tau):
    """Unknowns x = (a (nv), vdot_o (k), lambda (2k)):
        M a - J^T lambda                 = S^T tau - h                  eq. (1)
        M_o vdot_o + G_o^T lambda        = -h_o                         eq. (2)
        J_i a - G_oi vdot_o              = Gdot_oi v_o - Jdot_i v       d/dt of v_i = G_oi v_o
    with every term from Pinocchio and the object model (not from the library's terms)."""
    robot = PinocchioRobot(system)
    model, data = robot.model, robot.data
    rows = task_rows(system)
    nv, k = system.nv, system.k
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v) + system.damping * v
    J6_a, J6_b = robot.jacobians(q)
    acc_a, acc_b = robot.drifts(q, v)
    oMa, oMb, oMo = robot.placements(q)
    J_a, J_b = J6_a[rows], J6_b[rows]
    p_o, R_o = oMo.translation, oMo.rotation
    G = [lever_map(system, p_o - oMa.translation), lever_map(system, p_o - oMb.translation)]
    v_o = np.linalg.solve(G[1], J_b @ v)
    obj = system.object
    m, g = obj.mass, np.asarray(system.gravity)
    planar = system.task_space == bimanual.TaskSpace.PLANAR
    if planar:
        M_o = np.diag([m, m, obj.inertia[2][2]])
        h_o = np.array([-m * g[0], -m * g[1], 0.0])
        pdot_o = np.array([v_o[0], v_o[1], 0.0])
    else:
        I_w = R_o @ np.asarray(obj.inertia) @ R_o.T
        M_o = np.block([[m * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), I_w]])
        w = v_o[3:]
        h_o = np.concatenate([-m * g, np.cross(w, I_w @ w)])
        pdot_o = v_o[:3]
    drifts = [acc_a[rows], acc_b[rows]]
    n = nv + 3 * k
    K = np.zeros((n, n))
    r = np.zeros(n)
    K[:nv, :nv] = M
    K[:nv, nv + k :] = -np.vstack([J_a, J_b]).T
    r[:nv] = system.actuation.T @ tau - h
    K[nv : nv + k, nv : nv + k] = M_o
    K[nv : nv + k, nv + k :] = np.vstack(G).T
    r[nv : nv + k] = -h_o
    for i, (J_i, v_i_lin) in enumerate(((J_a, (J6_a @ v)[:3]), (J_b, (J6_b @ v)[:3]))):
        Gdot = lever_map(system, pdot_o - v_i_lin) - np.eye(k)  # d/dt [[I, p x], [0, I]]
        block = slice(nv + k + i * k, nv + k + (i + 1) * k)
        K[block, :nv] = J_i
        K[block, nv : nv + k] = -G[i]
        r[block] = Gdot @ v_o - drifts[i]
    x = np.linalg.solve(K, r)
    return x[:nv], x[nv : nv + k], x[nv + k :]


@pytest.mark.parametrize("seed", [0, 1])
def test_dense_kkt_gives_back_a_des_and_lambda(system, cost, seed):
    ctrl, q, v = stepped_controller(system, cost=cost, seed=seed)
    t = ctrl.terms()
    a, vdot_o, lam = dense_kkt_forward(system, q, v, ctrl.tau)
    assert_close(a, ctrl.a_des, TOL, "dense KKT a vs a_des")
    assert_close(lam, ctrl.lambda_c, TOL, "dense KKT lambda vs lambda_c")
    assert_close(vdot_o, t["J_ob"] @ ctrl.a_des + t["Jdot_ob_v"], TOL, "vdot_o")


def test_routes_agree_on_the_object_acceleration(system):
    """Pinocchio's object acceleration (spatial, body frame) matches the KKT's vdot_o."""
    ctrl, q, v = stepped_controller(system, seed=3)
    t = ctrl.terms()
    plant = WeldedObjectPlant(system)
    q_full, v_full = plant.full_state(q, v, t["p_o"], t["R_o"], t["v_o"])
    tau_full = np.concatenate([system.actuation.T @ ctrl.tau - system.damping * v,
                               np.zeros(plant.model.nv - system.nv)])
    a_full = pin.constraintDynamics(plant.model, plant.data, q_full, v_full, tau_full,
                                    plant.constraints, plant.constraint_datas, plant.prox)
    R = t["R_o"]
    if system.task_space == bimanual.TaskSpace.PLANAR:
        v_loc = np.array([*v_full[-3:-1], 0.0])
        w_loc = np.array([0.0, 0.0, v_full[-1]])
        a_lin = np.array([*a_full[-3:-1], 0.0])
        a_ang = np.array([0.0, 0.0, a_full[-1]])
    else:
        v_loc, w_loc = v_full[-6:-3], v_full[-3:]
        a_lin, a_ang = a_full[-6:-3], a_full[-3:]
    pddot = R @ (a_lin + np.cross(w_loc, v_loc))  # classical acceleration of the CoM, world
    wdot = R @ a_ang
    vdot6 = np.concatenate([pddot, wdot])
    _, vdot_o, _ = dense_kkt_forward(system, q, v, ctrl.tau)
    assert_close(vdot6[task_rows(system)], vdot_o, TOL, "object acceleration, two routes")


@pytest.mark.parametrize("name", ["paper", "baxter"])
def test_underactuated_torque_gives_back_a_des(name, cost):
    """A passive joint (S = I without one row): the plant still realises a_des and lambda."""
    system = make_system(name)
    system.actuation = np.delete(np.eye(system.nv), [2], axis=0)
    ctrl, q, v = stepped_controller(system, cost=cost, seed=2)
    t = ctrl.terms()
    a, lam, _ = WeldedObjectPlant(system).forward(q, v, ctrl.tau, t["p_o"], t["R_o"], t["v_o"])
    assert_close(a, ctrl.a_des, TOL, "a with a passive joint")
    assert_close(lam, ctrl.lambda_c, TOL, "lambda with a passive joint")
