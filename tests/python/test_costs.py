"""Costs that resolve the torque redundancy, [Shahbazi] section III-B: the torque cost (13), the
contact-force cost (14)-(15), and the split of the force into motion-inducing and squeeze parts
(16)."""

import numpy as np
import pytest
import scipy.linalg

import bimanual
from conftest import SYSTEM_NAMES, assert_close, make_system, random_spd, stepped_controller

TORQUE, FORCE = bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE


def both_costs(system, seed=0, **settings):
    """Controllers of the two costs after the same step (same a_des)."""
    c_tau, q, v = stepped_controller(system, cost=TORQUE, seed=seed,
                                     **{k: w for k, w in settings.items() if k != "W_lambda"})
    c_lam, _, _ = stepped_controller(system, cost=FORCE, seed=seed,
                                     **{k: w for k, w in settings.items() if k == "W_lambda"})
    assert_close(c_lam.a_des, c_tau.a_des, 1e-12, "a_des does not depend on the cost")
    return c_tau, c_lam


def arm_force(t, S, a, tau):
    """lambda as a function of a feasible tau, eq. (14): (J^T)^+ (M a + h - S^T tau)."""
    return np.linalg.pinv(t["J"].T) @ (t["M"] @ a + t["h"] - S.T @ tau)


@pytest.mark.parametrize("seed", [0, 1])
def test_squeeze_split_eq16(system, cost, seed):
    """lambda_m = (G_o^T)^+ G_o^T lambda, lambda_s = lambda - lambda_m: G_o^T lambda_s = 0, the
    parts are orthogonal, lambda_m lies in range(G_o), and the squeeze forces of the two hands are
    opposite."""
    ctrl, q, v = stepped_controller(system, cost=cost, seed=seed)
    t = ctrl.terms()
    G_o, lam = t["G_o"], ctrl.lambda_c
    k = system.k
    lm, ls = ctrl.lambda_m, ctrl.lambda_s
    assert_close(G_o.T @ ls, np.zeros(k), 1e-10, "G_o^T lambda_s = 0")
    assert_close(lm, np.linalg.pinv(G_o.T) @ G_o.T @ lam, 1e-10, "lambda_m = G_o^T# G_o^T lambda")
    assert_close(lm @ ls, 0.0, 1e-9, "lambda_m . lambda_s")
    assert_close(lm, G_o @ np.linalg.lstsq(G_o, lm, rcond=None)[0], 1e-10, "lambda_m in range(G_o)")
    n_lin = 2 if system.task_space == bimanual.TaskSpace.PLANAR else 3
    assert_close(ls[:n_lin], -ls[k : k + n_lin], 1e-10, "squeeze forces are opposite")


@pytest.mark.parametrize("seed", [0, 1])
def test_costs_share_the_motion_inducing_force(system, seed):
    """Minimising the contact force changes only the squeeze part: lambda_m is the same for both
    costs (it is fixed by the object's motion, eq. 2)."""
    c_tau, c_lam = both_costs(system, seed=seed)
    assert_close(c_lam.lambda_m, c_tau.lambda_m, 1e-9, "lambda_m of both costs")


@pytest.mark.parametrize("seed", [0, 1])
def test_each_cost_wins_its_own_measure(system, seed):
    """Case 1 (min tau) has the smaller tau^T W tau, case 2 (min lambda) the smaller
    lambda^T lambda (section IV-B), with W_tau = I, W_lambda = I."""
    c_tau, c_lam = both_costs(system, seed=seed)
    assert c_tau.tau @ c_tau.tau <= c_lam.tau @ c_lam.tau + 1e-9
    assert c_lam.lambda_c @ c_lam.lambda_c <= c_tau.lambda_c @ c_tau.lambda_c + 1e-9
    assert np.linalg.norm(c_lam.lambda_s) <= np.linalg.norm(c_tau.lambda_s) + 1e-9


@pytest.mark.parametrize("name", SYSTEM_NAMES)
def test_min_force_with_identity_weight_has_no_squeeze(name):
    """With W_lambda = I and S = I every lambda consistent with eq. (2) is reachable, so the
    minimum-norm force is lambda_m: lambda_s = 0 (the printed planar system; also Baxter)."""
    system = make_system(name)
    for seed in (0, 1, 2):
        ctrl, q, v = stepped_controller(system, cost=FORCE, seed=seed)
        assert_close(ctrl.lambda_s, np.zeros(2 * system.k), 1e-9, f"lambda_s (seed {seed})")


@pytest.mark.parametrize("seed", [0, 1])
def test_min_force_is_optimal_with_a_weight(system, seed):
    """With a random SPD W_lambda the controller's tau minimises 1/2 lambda^T W_lambda lambda
    over the constraint-consistent torques: stationarity on null(P S^T) and every feasible
    perturbation costs more."""
    rng = np.random.default_rng(seed)
    W_lam = random_spd(rng, 2 * system.k, 10.0)
    ctrl, q, v = stepped_controller(system, cost=FORCE, seed=seed, W_lambda=W_lam)
    t = ctrl.terms()
    S, a = system.actuation, ctrl.a_des
    assert_close(arm_force(t, S, a, ctrl.tau), ctrl.lambda_c, 1e-9, "eq. (14) at tau")
    N = scipy.linalg.null_space(t["P_qr"] @ S.T)
    C = np.linalg.pinv(t["J"].T)
    grad = -(C @ S.T).T @ W_lam @ ctrl.lambda_c  # d/dtau of 1/2 lambda^T W lambda
    assert_close(N.T @ grad, np.zeros(N.shape[1]), 1e-8, "stationarity of the force cost")
    cost = lambda tau: 0.5 * arm_force(t, S, a, tau) @ W_lam @ arm_force(t, S, a, tau)  # noqa
    for _ in range(5):
        assert cost(ctrl.tau + 0.1 * N @ rng.standard_normal(N.shape[1])) > cost(ctrl.tau)


def test_contact_force_cost_as_torque_cost_eq15(system):
    """Eq. (15): on the feasible torques the weight is S W_c S^T with W_c = C^T W_lambda C,
    C = R^-1 S_c Q^T = (J^T)^+, and tau0 = -b_tau = S W_c (M a + h). (The controller adds
    alpha (P S^T)^T (P S^T), constant on the feasible set, to make W positive definite when
    nv > 2k.)"""
    rng = np.random.default_rng(3)
    W_lam = random_spd(rng, 2 * system.k, 5.0)
    ctrl, q, v = stepped_controller(system, cost=FORCE, seed=2, W_lambda=W_lam)
    t = ctrl.terms()
    S, a = system.actuation, ctrl.a_des
    C = np.linalg.pinv(t["J"].T)
    W_c = C.T @ W_lam @ C
    assert_close(ctrl.tau0, S @ W_c @ (t["M"] @ a + t["h"]), 1e-9, "tau0 = -b_tau, eq. (15)",
                 rtol=1e-12)
    A = t["P_qr"] @ S.T
    N = scipy.linalg.null_space(A)
    assert_close(N.T @ ctrl.weight @ N, N.T @ S @ W_c @ S.T @ N, 1e-9,
                 "W on null(P S^T) = S W_c S^T, eq. (15)")
    W = ctrl.weight
    assert_close(W, W.T, 1e-10, "W symmetric")
    assert np.linalg.eigvalsh(W).min() > 0
    residual = W - S @ W_c @ S.T  # = alpha A^T A
    alpha = residual.trace() / np.trace(A.T @ A)
    assert alpha > 0
    assert_close(residual, alpha * A.T @ A, 1e-9, "regulariser alpha A^T A", rtol=1e-9)


def test_torque_cost_with_linear_term(system):
    """b_tau shifts the optimum: with b the torque is argmin 1/2 tau^T W tau + b^T tau, which for
    W = I is the feasible tau nearest -b."""
    rng = np.random.default_rng(5)
    b = 5.0 * rng.standard_normal(system.nu)
    ctrl, q, v = stepped_controller(system, b_tau=b)
    base, _, _ = stepped_controller(system)
    N = scipy.linalg.null_space(ctrl.terms()["P_qr"] @ system.actuation.T)
    # Both torques are feasible: they differ by a null-space torque ...
    d = ctrl.tau - base.tau
    assert_close(N @ (N.T @ d), d, 1e-9, "difference in null(P S^T)")
    # ... which is the projection of -b onto null(P S^T) (W = I).
    assert_close(d, -N @ (N.T @ b), 1e-9, "tau(b) - tau(0) = -N N^T b")
