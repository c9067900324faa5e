"""Two routes to one torque: the analytic tau of [Shahbazi] eq. (10) equals the optimum of the
same equality-constrained QP in x = (tau, lambda), solved by ProxSuite's dense solver.

    minimise   1/2 tau^T W_tau tau + b_tau^T tau      (case 1, eq. 13)
           or  1/2 lambda^T W_lambda lambda            (case 2, eq. 14)
    subject to M a_des + h = S^T tau + J^T lambda                         eq. (1)
               -G_o^T lambda = M_o vdot_o + h_o, vdot_o = J_ob a_des + Jdot_ob v   eq. (2)

No regularisation of the other block is needed: ProxSuite's proximal method handles the
positive semi-definite Hessian, and the optimum is unique because lambda is fixed by tau through
eq. (1) (J has full row rank) and tau by lambda (S = I).
"""

import numpy as np
import pytest
from proxsuite import proxqp

import bimanual
from conftest import SYSTEM_NAMES, assert_close, make_system, random_spd, stepped_controller

QP_TOL = 1e-8


def solve_qp(system, ctrl, cost, W_tau, b_tau, W_lambda):
    t = ctrl.terms()
    nv, k, nu = system.nv, system.k, system.nu
    a = ctrl.a_des
    n = nu + 2 * k
    A = np.zeros((nv + k, n))
    b = np.zeros(nv + k)
    A[:nv, :nu] = system.actuation.T
    A[:nv, nu:] = t["J"].T
    b[:nv] = t["M"] @ a + t["h"]
    A[nv:, nu:] = -t["G_o"].T
    b[nv:] = t["M_o"] @ (t["J_ob"] @ a + t["Jdot_ob_v"]) + t["h_o"]
    H = np.zeros((n, n))
    g = np.zeros(n)
    if cost == bimanual.CostKind.TORQUE:
        H[:nu, :nu] = W_tau
        g[:nu] = b_tau
    else:
        H[nu:, nu:] = W_lambda
    qp = proxqp.dense.QP(n, nv + k, 0)
    qp.settings.eps_abs = 1e-12
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = 10_000
    qp.settings.verbose = False
    qp.init(H, g, A, b, None, None, None)
    qp.solve()
    assert qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED, qp.results.info.status
    x = qp.results.x
    assert_close(A @ x, b, 1e-9, "QP equality residual")
    return x[:nu], x[nu:]


@pytest.mark.parametrize("name", SYSTEM_NAMES)
@pytest.mark.parametrize("cost", [bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE],
                         ids=["torque", "contact_force"])
@pytest.mark.parametrize("weights", ["identity", "random"])
@pytest.mark.parametrize("seed", [0, 1])
def test_analytic_tau_is_the_qp_optimum(name, cost, weights, seed):
    system = make_system(name)
    rng = np.random.default_rng(seed)
    nu, k2 = system.nu, 2 * system.k
    if weights == "identity":
        W_tau, b_tau, W_lambda = np.eye(nu), np.zeros(nu), np.eye(k2)
    else:
        W_tau = random_spd(rng, nu, 20.0)
        b_tau = rng.standard_normal(nu)
        W_lambda = random_spd(rng, k2, 20.0)
    settings = ({"W_tau": W_tau, "b_tau": b_tau} if cost == bimanual.CostKind.TORQUE
                else {"W_lambda": W_lambda})
    ctrl, q, v = stepped_controller(system, cost=cost, seed=seed, **settings)
    tau, lam = solve_qp(system, ctrl, cost, W_tau, b_tau, W_lambda)
    assert_close(ctrl.tau, tau, QP_TOL, "analytic tau vs ProxSuite", rtol=1e-10)
    assert_close(ctrl.lambda_c, lam, QP_TOL, "analytic lambda vs ProxSuite", rtol=1e-10)


@pytest.mark.parametrize("name", ["paper", "baxter"])
@pytest.mark.parametrize("cost", [bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE],
                         ids=["torque", "contact_force"])
@pytest.mark.parametrize("passive", [[5], [0, 3]], ids=["one-passive", "two-passive"])
def test_underactuated_tau_is_the_qp_optimum(name, cost, passive):
    """With passive joints (S = rows of I, nu < nv) the analytic tau is still the optimum."""
    system = make_system(name)
    system.actuation = np.delete(np.eye(system.nv), passive, axis=0)
    nu, k2 = system.nu, 2 * system.k
    ctrl, q, v = stepped_controller(system, cost=cost, seed=1)
    tau, lam = solve_qp(system, ctrl, cost, np.eye(nu), np.zeros(nu), np.eye(k2))
    assert tau.shape == (nu,)
    assert_close(ctrl.tau, tau, QP_TOL, "analytic tau vs ProxSuite (underactuated)", rtol=1e-10)
    assert_close(ctrl.lambda_c, lam, QP_TOL, "analytic lambda vs ProxSuite (underactuated)",
                 rtol=1e-10)
