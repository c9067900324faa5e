"""The projector (11), the desired acceleration (21) and the analytic torque (10) of
[Shahbazi] section III-A: literal numpy versions, invariance under the choice of projector, and
the W-weighted generalised inverse."""

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import bimanual
from conftest import (
    COSTS,
    SYSTEM_NAMES,
    assert_close,
    make_system,
    offset_reference,
    random_spd,
    stepped_controller,
)


def literal_weighted_inverse(A, W):
    """A^# = W^-1/2 (A W^-1/2)^+ exactly as printed below eq. (10), with scipy's matrix root."""
    W_inv_sqrt = np.linalg.inv(np.real(scipy.linalg.sqrtm(W)))
    return W_inv_sqrt @ np.linalg.pinv(A @ W_inv_sqrt, rcond=1e-10)


def literal_torque(P, S, M_hat, h_hat, a, W, tau0):
    """Eq. (10) in numpy."""
    A = P @ S.T
    A_sharp = literal_weighted_inverse(A, W)
    return A_sharp @ P @ (M_hat @ a + h_hat) + (np.eye(S.shape[0]) - A_sharp @ A) @ np.linalg.solve(W, tau0)


def test_projector_from_qr_eq11(system):
    """J_g^T = Q_hat [R_hat; 0], Q_hat orthogonal, P_QR = S_u Q_hat^T: P J_g^T = 0, P P^T = I."""
    ctrl, q, v = stepped_controller(system)
    t = ctrl.terms()
    nv, k = system.nv, system.k
    Q, R, P = t["Q_hat"], t["R_hat"], t["P_qr"]
    assert Q.shape == (nv, nv) and R.shape == (k, k) and P.shape == (nv - k, nv)
    assert_close(Q.T @ Q, np.eye(nv), 1e-12, "Q_hat orthogonal")
    assert_close(np.triu(R), R, 0.0, "R_hat upper triangular")
    assert_close(Q @ np.vstack([R, np.zeros((nv - k, k))]), t["J_g"].T, 1e-12, "J_g^T = Q [R; 0]")
    assert_close(P, Q[:, k:].T, 0.0, "P_QR = S_u Q_hat^T")
    assert_close(P @ t["J_g"].T, np.zeros((nv - k, k)), 1e-12, "P J_g^T = 0")
    assert_close(P @ P.T, np.eye(nv - k), 1e-12, "P P^T = I")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_desired_acceleration_eq21(system, seed):
    """a_des is constraint consistent (J_g a + Jdot_g v = 0), realises the object PD acceleration
    (J_ob a + Jdot_ob v = a_o) and is the minimum-norm such a."""
    rng = np.random.default_rng(seed)
    kp = random_spd(rng, system.k, 5.0) * 30.0
    kd = random_spd(rng, system.k, 5.0) * 5.0
    ctrl, q, v = stepped_controller(system, seed=seed, kp=kp, kd=kd)
    t = ctrl.terms()
    rng = np.random.default_rng(1000 + seed)
    pose_des, v_des, vdot_des = offset_reference(system, t, rng, distance=0.05, angle=0.2)
    a = ctrl.desired_acceleration(pose_des, v_des, vdot_des)
    if system.task_space == bimanual.TaskSpace.PLANAR:
        e = pose_des - t["z_o"]
        e[2] = np.remainder(e[2] + np.pi, 2 * np.pi) - np.pi
    else:
        e = np.concatenate([pose_des[:3, 3] - t["p_o"], pin.log3(pose_des[:3, :3] @ t["R_o"].T)])
    a_o = vdot_des + kd @ (v_des - t["v_o"]) + kp @ e
    assert_close(ctrl.pose_error, e, 1e-12, "pose error of eq. (21)")
    assert_close(t["J_g"] @ a + t["Jdot_g_v"], np.zeros(system.k), 1e-10, "J_g a + Jdot_g v = 0")
    assert_close(t["J_ob"] @ a + t["Jdot_ob_v"], a_o, 1e-10, "vdot_o = a_o")
    K = np.vstack([t["J_g"], t["J_ob"]])
    rhs = np.concatenate([-t["Jdot_g_v"], a_o - t["Jdot_ob_v"]])
    assert_close(a, np.linalg.pinv(K) @ rhs, 1e-10, "a_des = [J_g; J_ob]^+ (...), eq. (21)")


def test_planar_orientation_error_wraps():
    """A theta reference 2 pi away is the same pose: zero error, same a_des."""
    s = bimanual.paper_planar_system("paper")
    q = s.reference_configuration
    ctrl = bimanual.Controller(s)
    z = np.array([0.01, 0.9, 0.1])
    ctrl.step(q, np.zeros(6), z, np.zeros(3), np.zeros(3))
    a0 = ctrl.a_des
    ctrl.step(q, np.zeros(6), z + [0, 0, 2 * np.pi], np.zeros(3), np.zeros(3))
    assert_close(ctrl.a_des, a0, 1e-9, "a_des with theta + 2 pi")


@pytest.mark.parametrize("cost", COSTS, ids=["torque", "contact_force"])
def test_projected_dynamics_eq9_and_literal_eq10(system, cost):
    """P (M_hat a + h_hat) = P S^T tau (eq. 9), and tau is eq. (10) computed literally in numpy
    with the W and tau0 the controller used."""
    ctrl, q, v = stepped_controller(system, cost=cost, seed=3)
    t = ctrl.terms()
    P, S, a = t["P_qr"], system.actuation, ctrl.a_des
    assert_close(P @ (t["M_hat"] @ a + t["h_hat"]), P @ S.T @ ctrl.tau, 1e-9, "eq. (9)")
    tau = literal_torque(P, S, t["M_hat"], t["h_hat"], a, ctrl.weight, ctrl.tau0)
    assert_close(ctrl.tau, tau, 1e-8, "tau vs literal eq. (10)")


def test_torque_cost_weight_and_tau0_theorem1(system):
    """Theorem 1: W = W_tau, tau0 = -b_tau; tau minimises 1/2 tau^T W tau + b^T tau on the
    feasible set of eq. (9): the gradient is orthogonal to null(P S^T)."""
    rng = np.random.default_rng(7)
    W = random_spd(rng, system.nu, 20.0)
    b = rng.standard_normal(system.nu)
    ctrl, q, v = stepped_controller(system, W_tau=W, b_tau=b)
    assert_close(ctrl.weight, W, 0.0, "W = W_tau")
    assert_close(ctrl.tau0, -b, 0.0, "tau0 = -b_tau")
    A = ctrl.terms()["P_qr"] @ system.actuation.T
    N = scipy.linalg.null_space(A)
    assert N.shape[1] == system.nu - (system.nv - system.k)
    assert_close(N.T @ (W @ ctrl.tau + b), np.zeros(N.shape[1]), 1e-9, "stationarity")
    cost = lambda tau: 0.5 * tau @ W @ tau + b @ tau  # noqa: E731
    for _ in range(5):
        assert cost(ctrl.tau + N @ rng.standard_normal(N.shape[1]) * 0.1) > cost(ctrl.tau)


def projector_case(name, cost):
    """A stepped controller (random weights) and the three projectors of section III-A."""
    system = make_system(name)
    rng = np.random.default_rng(11)
    settings_ = {"W_tau": random_spd(rng, system.nu, 5.0), "b_tau": rng.standard_normal(system.nu)}
    if cost == bimanual.CostKind.CONTACT_FORCE:
        settings_ = {"W_lambda": random_spd(rng, 2 * system.k, 5.0)}
    ctrl, q, v = stepped_controller(system, cost=cost, seed=5, **settings_)
    t = ctrl.terms()
    projectors = {
        "P_QR": t["P_qr"],
        "P_J": bimanual.projector_pseudo_inverse(t["J_g"]),
        "P_M": bimanual.projector_dynamically_consistent(t["J_g"], t["M_hat"]),
    }
    return system, ctrl, t, projectors


@pytest.mark.parametrize("name", SYSTEM_NAMES)
@pytest.mark.parametrize("cost", COSTS, ids=["torque", "contact_force"])
def test_tau_does_not_depend_on_the_projector(name, cost):
    """Eq. (10) with P_QR, P_J = I - J_g^+ J_g and P_M = I - J_g^T (J_g M_hat^-1 J_g^T)^-1 J_g
    M_hat^-1 (footnote of III-A) gives the controller's tau (1e-10), for both costs: through
    bimanual.torque_with_projector and through eq. (10) evaluated literally in numpy. P_J and
    P_M are square of rank nv - k, so this also exercises the weighted inverse of a
    rank-deficient P S^T (regression: its rank threshold was once set after the decomposition
    and roundoff pivots were inverted)."""
    system, ctrl, t, projectors = projector_case(name, cost)
    J_g, M_hat = t["J_g"], t["M_hat"]
    assert_close(projectors["P_J"], np.eye(system.nv) - np.linalg.pinv(J_g) @ J_g, 1e-12, "P_J")
    Mi = np.linalg.inv(M_hat)
    P_M_np = np.eye(system.nv) - J_g.T @ np.linalg.solve(J_g @ Mi @ J_g.T, J_g @ Mi)
    assert_close(projectors["P_M"], P_M_np, 1e-9, "P_M")
    for label, P in projectors.items():
        assert_close(P @ J_g.T, np.zeros((P.shape[0], system.k)), 1e-9, f"{label} J_g^T = 0")
        tau = bimanual.torque_with_projector(P, system.actuation, M_hat, t["h_hat"], ctrl.a_des,
                                             ctrl.weight, ctrl.tau0)
        assert_close(tau, ctrl.tau, 1e-10, f"torque_with_projector({label})", rtol=1e-12)
        tau = literal_torque(P, system.actuation, M_hat, t["h_hat"], ctrl.a_des, ctrl.weight,
                             ctrl.tau0)
        assert_close(tau, ctrl.tau, 1e-10, f"literal eq. (10) with {label}", rtol=1e-12)


def test_weighted_inverse_of_a_numerically_rank_deficient_matrix():
    """Regression: A = [[1, 1], [1, 1 + 1e-15]] (rank 1 to rounding), W = I once gave
    [[4.9e-310, 4.9e-310], [0.5, 0.5]] instead of pinv(A) = 0.25 ones."""
    A = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-15]])
    assert_close(bimanual.weighted_pseudo_inverse(A, np.eye(2)), np.linalg.pinv(A, rcond=1e-10),
                 1e-8, "A^# of a rank-1 (to rounding) A")


def _spd_from(entries, n):
    X = entries.reshape(n, n)
    return X @ X.T + 0.1 * np.eye(n)


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(
    n=st.integers(2, 7),
    m=st.integers(1, 7),
    rank_drop=st.integers(0, 2),
    data=st.data(),
)
def test_weighted_inverse_is_the_literal_formula(n, m, rank_drop, data):
    """bimanual.weighted_pseudo_inverse(A, W) = W^-1/2 (A W^-1/2)^+ for random SPD W and A of
    any rank (rank-deficient up to rounding); and it is a W-weighted generalised inverse:
    A A^# A = A, A^# A A^# = A^#, W A^# A symmetric."""
    elems = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
    W = _spd_from(data.draw(arrays(np.float64, (n * n,), elements=elems)), n)
    A = data.draw(arrays(np.float64, (m, n), elements=elems))
    r = max(1, min(m, n) - rank_drop)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    s = np.where(np.arange(s.size) < r, np.maximum(s, 0.1), 0.0)
    A = (U * s) @ Vt  # rank r up to rounding, smallest nonzero singular value >= 0.1
    A_sharp = bimanual.weighted_pseudo_inverse(A, W)
    assert_close(A_sharp, literal_weighted_inverse(A, W), 1e-8, "A^#", rtol=1e-8)
    # Same through eigh, as a second literal route.
    w, V = np.linalg.eigh(W)
    W_inv_sqrt = V @ np.diag(w**-0.5) @ V.T
    assert_close(A_sharp, W_inv_sqrt @ np.linalg.pinv(A @ W_inv_sqrt, rcond=1e-10), 1e-8,
                 "A^# (eigh)", rtol=1e-8)
    assert_close(A @ A_sharp @ A, A, 1e-8, "A A^# A = A")
    assert_close(A_sharp @ A @ A_sharp, A_sharp, 1e-8, "A^# A A^# = A^#", rtol=1e-8)
    WAA = W @ A_sharp @ A
    assert_close(WAA, WAA.T, 1e-8, "W A^# A symmetric", rtol=1e-8)


def test_weighted_inverse_identity_weight_is_pinv():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 6))
    assert_close(bimanual.weighted_pseudo_inverse(A, np.eye(6)), np.linalg.pinv(A), 1e-12,
                 "A^# with W = I")


def test_posture_task_acts_in_the_null_space_of_the_object_task(baxter):
    """nv > 2k: with posture gains, a_des = K^+ (rhs - K a_post) + a_post, a_post =
    posture_kp (q_posture - q) - posture_kd v: the object task (eq. 21) is unchanged and the
    null-space part of a_des is that of a_post."""
    kp, kd = 10.0, 2.0
    q_post = baxter.neutral_configuration()
    ctrl, q, v = stepped_controller(baxter, seed=2, posture_kp=kp, posture_kd=kd,
                                    q_posture=q_post)
    plain, _, _ = stepped_controller(baxter, seed=2)
    t = ctrl.terms()
    K = np.vstack([t["J_g"], t["J_ob"]])
    assert_close(K @ ctrl.a_des, K @ plain.a_des, 1e-10, "object task unchanged by the posture")
    a_post = kp * (q_post - q) - kd * v
    N = np.eye(baxter.nv) - np.linalg.pinv(K) @ K
    assert_close(N @ ctrl.a_des, N @ a_post, 1e-10, "null-space part of a_des")
    assert np.abs(N @ a_post).max() > 1e-3


def test_posture_task_is_void_when_nv_is_2k():
    s = bimanual.paper_planar_system("paper")
    with_posture, _, _ = stepped_controller(s, seed=1, posture_kp=10.0, posture_kd=2.0)
    plain, _, _ = stepped_controller(s, seed=1)
    assert_close(with_posture.a_des, plain.a_des, 1e-10, "a_des (no null space)")
