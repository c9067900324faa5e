"""The contact forces of [Shahbazi] eqs. (12), (2) and (14): residuals of the defining equations
(1), (2), (8) at the computed tau and lambda, and the literal formulas in numpy."""

import numpy as np
import pytest

import bimanual
from conftest import assert_close, stepped_controller

RESIDUAL_TOL = 1e-9


@pytest.mark.parametrize("seed", [0, 1])
def test_residuals_of_eqs_1_2_8(system, cost, seed):
    """With tau and lambda_c from one step (reference offset from the current pose, nonzero
    constraint-consistent velocity): eq. (1) M a + h = S^T tau + J^T lambda, eq. (2)
    M_o vdot_o + h_o = -G_o^T lambda with vdot_o = J_ob a + Jdot_ob v, eq. (8)
    M_hat a + h_hat = S^T tau + J_g^T lambda_a, and eq. (6) J_g v = 0."""
    ctrl, q, v = stepped_controller(system, cost=cost, seed=seed)
    t = ctrl.terms()
    a, tau, lam = ctrl.a_des, ctrl.tau, ctrl.lambda_c
    S = system.actuation
    assert np.linalg.norm(v) > 0.1 and np.linalg.norm(a) > 0.1
    assert_close(t["J_g"] @ v, np.zeros(system.k), 1e-12, "eq. (6)")
    assert_close(t["M"] @ a + t["h"], S.T @ tau + t["J"].T @ lam, RESIDUAL_TOL, "eq. (1)")
    vdot_o = t["J_ob"] @ a + t["Jdot_ob_v"]
    assert_close(t["M_o"] @ vdot_o + t["h_o"], -t["G_o"].T @ lam, RESIDUAL_TOL, "eq. (2)")
    assert_close(t["M_hat"] @ a + t["h_hat"], S.T @ tau + t["J_g"].T @ ctrl.lambda_a,
                 RESIDUAL_TOL, "eq. (8)")


def test_lambda_layout(system, cost):
    ctrl, q, v = stepped_controller(system, cost=cost)
    k = system.k
    assert ctrl.lambda_c.shape == (2 * k,)
    assert_close(ctrl.lambda_c, np.concatenate([ctrl.lambda_a, ctrl.lambda_b]), 0.0,
                 "lambda_c = [lambda_a; lambda_b]")
    assert_close(ctrl.lambda_m + ctrl.lambda_s, ctrl.lambda_c, 1e-12, "lambda = lambda_m + lambda_s")


def test_lambda_a_literal_eq12(system, cost):
    """lambda_a = R_hat^-1 S_c Q_hat^T (M_hat a + h_hat - S^T tau), eq. (12)."""
    ctrl, q, v = stepped_controller(system, cost=cost, seed=4)
    t = ctrl.terms()
    k = system.k
    residual = t["M_hat"] @ ctrl.a_des + t["h_hat"] - system.actuation.T @ ctrl.tau
    lambda_a = np.linalg.solve(t["R_hat"], (t["Q_hat"].T @ residual)[:k])
    assert_close(ctrl.lambda_a, lambda_a, 1e-10, "eq. (12)")
    # The same from an independent QR of J_g^T (signs of Q, R may differ; the product does not).
    Q, R = np.linalg.qr(t["J_g"].T)
    assert_close(ctrl.lambda_a, np.linalg.solve(R, Q.T @ residual), 1e-10, "eq. (12), numpy QR")


def test_contact_force_from_arms_eq14(system, cost):
    """Eq. (14) lambda = R^-1 S_c Q^T (M a + h - S^T tau) with J^T = Q [R; 0], from the arms'
    dynamics alone, equals the full-model lambda (eqs. 12 and 2) when the model is exact."""
    ctrl, q, v = stepped_controller(system, cost=cost, seed=6)
    t = ctrl.terms()
    k2 = 2 * system.k
    Q, R = np.linalg.qr(t["J"].T, mode="complete")
    residual = t["M"] @ ctrl.a_des + t["h"] - system.actuation.T @ ctrl.tau
    lam = np.linalg.solve(R[:k2], (Q.T @ residual)[:k2])
    assert_close(ctrl.contact_force_from_arms, lam, 1e-9, "eq. (14) literal")
    assert_close(ctrl.contact_force_from_arms, ctrl.lambda_c, 1e-9, "eq. (14) = eqs. (12), (2)")


def test_static_hold_carries_the_weight(system, cost):
    """At rest with the reference at the current pose, a_des = 0 and the hands carry the object:
    the forces of the object on the hands add up to m_o g, and G_o^T lambda = -h_o."""
    q = system.reference_configuration
    ctrl = bimanual.Controller(system, cost=cost)
    ctrl.compute_terms(q, np.zeros(system.nv))
    t = ctrl.terms()
    if system.task_space == bimanual.TaskSpace.PLANAR:
        pose = t["z_o"]
    else:
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
    ctrl.step(q, np.zeros(system.nv), pose, np.zeros(system.k), np.zeros(system.k))
    assert_close(ctrl.a_des, np.zeros(system.nv), 1e-12, "a_des at rest")
    assert_close(ctrl.pose_error, np.zeros(system.k), 1e-12, "pose error at rest")
    m, g = system.object.mass, np.asarray(system.gravity)
    k = system.k
    n_lin = 2 if system.task_space == bimanual.TaskSpace.PLANAR else 3
    lam = ctrl.lambda_c
    assert_close(lam[:n_lin] + lam[k : k + n_lin], m * g[:n_lin], 1e-9, "f_a + f_b = m_o g")
    assert_close(t["G_o"].T @ lam, -t["h_o"], 1e-9, "G_o^T lambda = -h_o at rest")


def test_paper_static_hold_numbers():
    """The printed planar system at q0, held still: each hand carries half the weight in y
    (lambda_y = -9.81 N for m_o = 2 kg), with x forces and moments of opposite signs."""
    s = bimanual.paper_planar_system("paper")
    for cost in (bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE):
        ctrl = bimanual.Controller(s, cost=cost)
        ctrl.step(s.reference_configuration, np.zeros(6), np.array([0.0, 0.9, 0.0]),
                  np.zeros(3), np.zeros(3))
        assert_close(ctrl.lambda_a[1], -9.81, 1e-9, "lambda_a,y")
        assert_close(ctrl.lambda_b[1], -9.81, 1e-9, "lambda_b,y")
        assert_close(ctrl.lambda_a[[0, 2]], -ctrl.lambda_b[[0, 2]], 1e-9, "symmetric x, moment")
