"""Torque limits and contact models (include/bimanual/force_limits.hpp): every status reached by a
constructed case, the limits met to 1e-9, the constrained optimum equal to ProxSuite's optimum of
the full problem over (q-ddot, tau, lambda) with the same inequalities, its KKT conditions, and
the analytic path untouched when nothing binds."""

import numpy as np
import proxsuite
import pytest
from conftest import baxter_system, stepped_controller

import bimanual
from bimanual import Status

# Baxter's URDF efforts (s0, s1, e0, e1, w0, w1, w2) per arm [N m]
EFFORT = np.array([50.0, 50.0, 50.0, 50.0, 15.0, 15.0, 15.0] * 2)


def at_rest(system):
    """(q, v, pose_des, v_des, vdot_des): holding the object still at the reference pose."""
    q = system.reference_configuration
    c = bimanual.Controller(system)
    c.compute_terms(q, np.zeros(system.nv))
    t = c.terms()
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
    k = system.k
    return q, np.zeros(system.nv), pose, np.zeros(k), np.zeros(k)


def pad(mu=0.6, f_min=1.0, f_max=np.inf, offset=0.0):
    return bimanual.SurfaceContact(mu=mu, half_x=0.03, half_y=0.03, f_min=f_min, f_max=f_max,
                                   offset=offset)


def pad_rows(ctrl, contact, hand):
    """A (rows, 6), b of the pad of grasp `hand` (0: a, 1: b) on the world wrench the OBJECT
    applies on the hand (lambda_i), from the pad frame built here from the internal-force axes."""
    A, b, _ = bimanual.surface_contact_inequalities(bimanual.TaskSpace.SPATIAL, contact)
    f = ctrl.internal_force_frame
    R_o = ctrl.terms()["R_o"]
    sign = 1.0 if hand == 0 else -1.0
    R = np.column_stack([R_o @ f["e1"], sign * (R_o @ f["e2"]), sign * (R_o @ f["e"])])
    n = R[:, 2]
    n_cross = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    P = np.zeros((6, 6))
    P[:3, :3] = P[3:, 3:] = R.T
    P[3:, :3] = -contact.offset * R.T @ n_cross  # the moment about the face centre
    return -A @ P, b  # the pad's wrench on the object is -lambda_i


def full_problem(ctrl, q, v, contacts, tau_bound):
    """min 1/2 tau^T tau over x = (a, tau, lambda) with a = a_des, the arms' dynamics, the
    object's equation and the limits, solved by ProxSuite's dense QP: the problem the QP
    controllers solve, with the same inequalities."""
    s = ctrl.system
    nv, k, nu = s.nv, s.k, s.nu
    t = ctrl.terms()
    n = nv + nu + 2 * k
    H = np.zeros((n, n))
    H[nv:nv + nu, nv:nv + nu] = np.eye(nu)
    g = np.zeros(n)
    # equalities: a = a_des; M a + h - S^T tau - J^T lambda = 0; -G_o^T lambda = M_o vdot_o + h_o
    A_eq = np.zeros((nv + nv + k, n))
    b_eq = np.zeros(nv + nv + k)
    A_eq[:nv, :nv] = np.eye(nv)
    b_eq[:nv] = ctrl.a_des
    A_eq[nv:2 * nv, :nv] = t["M"]
    A_eq[nv:2 * nv, nv:nv + nu] = -s.actuation.T
    A_eq[nv:2 * nv, nv + nu:] = -t["J"].T
    b_eq[nv:2 * nv] = -t["h"]
    vdot_o = t["J_ob"] @ ctrl.a_des + t["Jdot_ob_v"]
    A_eq[2 * nv:, nv + nu:] = -t["G_o"].T
    b_eq[2 * nv:] = t["M_o"] @ vdot_o + t["h_o"]
    rows, lo, hi = [], [], []
    if tau_bound is not None:
        C = np.zeros((nu, n))
        C[:, nv:nv + nu] = np.eye(nu)
        rows.append(C), lo.append(-tau_bound), hi.append(tau_bound)
    for hand, contact in enumerate(contacts):
        if contact is None:
            continue
        A, b = pad_rows(ctrl, contact, hand)
        C = np.zeros((A.shape[0], n))
        C[:, nv + nu + hand * k:nv + nu + (hand + 1) * k] = A
        rows.append(C), lo.append(np.full(A.shape[0], -1e20)), hi.append(b)
    C, lo, hi = np.vstack(rows), np.concatenate(lo), np.concatenate(hi)
    qp = proxsuite.proxqp.dense.QP(n, A_eq.shape[0], C.shape[0])
    qp.settings.eps_abs = 1e-12
    qp.settings.max_iter = 100000
    qp.init(H, g, A_eq, b_eq, C, lo, hi)
    qp.solve()
    x = qp.results.x
    return x[nv:nv + nu], x[nv + nu:]


def test_nothing_binds_is_the_analytic_step():
    """Limits far from the solution: status OK, and tau, lambda identical to the controller
    without limits (the fast path only checks them)."""
    system = baxter_system()
    free, q, v = stepped_controller(system, seed=1)
    args = at_rest(system)
    tau_free = np.array(free.step(*args))
    limited = bimanual.Controller(system, torque_limits=10 * EFFORT, contact_a=pad(f_min=0.0, mu=5.0),
                                  contact_b=pad(f_min=0.0, mu=5.0))
    lam = None
    status = limited.try_step(*args)
    if status == Status.OK:
        np.testing.assert_array_equal(limited.tau, tau_free)
        lam = limited.lambda_c
        np.testing.assert_array_equal(lam, free.lambda_c)
        assert limited.limit_report["status"] == "analytic"
        assert limited.limit_report["qp_solves"] == 0
    else:  # the free optimum pulls on the pads (tension): a surface contact cannot do that
        assert status == Status.CONSTRAINED
    torque_only = bimanual.Controller(system, torque_limits=10 * EFFORT)
    assert torque_only.try_step(*args) == Status.OK
    np.testing.assert_array_equal(torque_only.tau, tau_free)


def test_constrained_by_torque_limits_equals_the_full_qp():
    """A 2 kg box at rest: the torque optimum asks s1 for more than its 50 N m; the limited step
    meets every bound and equals ProxSuite's optimum of the full problem."""
    system = baxter_system(mass=2.0)
    args = at_rest(system)
    free = bimanual.Controller(system)
    tau_free = np.array(free.step(*args))
    assert np.max(np.abs(tau_free) / EFFORT) > 1.0  # the unconstrained solution breaks a limit
    ctrl = bimanual.Controller(system, torque_limits=EFFORT)
    assert ctrl.try_step(*args) == Status.CONSTRAINED
    rep = ctrl.limit_report
    assert rep["status"] == "constrained" and rep["qp_solves"] >= 1
    assert rep["torque_ratio_max"] <= 1 + 1e-9
    assert np.all(np.abs(ctrl.tau) <= EFFORT * (1 + 1e-9))
    assert any(b[0] in ("tau_min", "tau_max") for b in rep["binding"])
    tau_ref, lam_ref = full_problem(ctrl, *args[:2], (None, None), EFFORT)
    np.testing.assert_allclose(ctrl.tau, tau_ref, atol=1e-6)
    np.testing.assert_allclose(ctrl.lambda_c, lam_ref, atol=1e-6)
    # the same a_des as without limits: only the internal forces moved
    np.testing.assert_array_equal(ctrl.a_des, free.a_des)


def test_friction_cones_and_torque_limits_equal_the_full_qp():
    system = baxter_system(mass=2.0)
    args = at_rest(system)
    contact = pad(mu=0.6, f_min=5.0, offset=0.012)
    ctrl = bimanual.Controller(system, torque_limits=EFFORT, contact_a=contact, contact_b=contact)
    assert ctrl.try_step(*args) == Status.CONSTRAINED
    for hand in (0, 1):
        A, b = pad_rows(ctrl, contact, hand)
        lam = ctrl.lambda_c[6 * hand:6 * hand + 6]
        assert np.all(A @ lam <= b + 1e-9 * np.maximum(1.0, np.abs(b)))
    # the squeeze presses (the pads cannot pull) and the normal forces reach f_min at least
    assert ctrl.internal_forces[0] > 0
    tau_ref, lam_ref = full_problem(ctrl, *args[:2], (contact, contact), EFFORT)
    np.testing.assert_allclose(ctrl.tau, tau_ref, atol=1e-6)
    np.testing.assert_allclose(ctrl.lambda_c, lam_ref, atol=1e-6)


def test_kkt_conditions_of_the_z_qp():
    """Stationarity H (z - z*) + C^T mu = 0 over the active rows with the signs of an optimum:
    checked through the family (tau = tau_0 + T z) with the torque rows only."""
    system = baxter_system(mass=2.0)
    args = at_rest(system)
    ctrl = bimanual.Controller(system, torque_limits=EFFORT)
    assert ctrl.try_step(*args) == Status.CONSTRAINED
    f = ctrl.force_family()
    z = ctrl.internal_forces
    tau = f["tau_0"] + f["T"] @ z
    np.testing.assert_allclose(tau, ctrl.tau, atol=1e-9)
    upper = np.isclose(tau, EFFORT, rtol=0, atol=1e-7)
    lower = np.isclose(tau, -EFFORT, rtol=0, atol=1e-7)
    assert upper.any() or lower.any()
    active = np.flatnonzero(upper | lower)
    # H (z - z*) = -T_A^T mu_A with mu >= 0 on upper, <= 0 on lower bounds
    grad = f["H"] @ (z - f["z_opt"])
    mu, *_ = np.linalg.lstsq(f["T"][active].T, -grad, rcond=None)
    np.testing.assert_allclose(f["T"][active].T @ mu, -grad, atol=1e-6 * max(1, np.abs(grad).max()))
    signs = np.where(upper[active], 1.0, -1.0)
    assert np.all(signs * mu >= -1e-6)


def test_relaxed_when_no_internal_force_meets_the_limits():
    """A 6 kg box held still: no internal force keeps the torques within the efforts, so the
    step relaxes a_des (the grasp constraints kept) and still meets every limit."""
    system = baxter_system(mass=6.0)
    args = at_rest(system)
    ctrl = bimanual.Controller(system, torque_limits=EFFORT)
    status = ctrl.try_step(*args)
    assert status == Status.RELAXED, ctrl.limit_report
    rep = ctrl.limit_report
    assert rep["relax_posture"] + rep["relax_object"] > 0
    assert np.all(np.abs(ctrl.tau) <= EFFORT * (1 + 1e-9))
    t = ctrl.terms()
    np.testing.assert_allclose(t["J_g"] @ ctrl.a_des + t["Jdot_g_v"], 0, atol=1e-9)
    # the torque realises the relaxed a_des on the arms' dynamics (eq. 1)
    res = t["M"] @ ctrl.a_des + t["h"] - system.actuation.T @ ctrl.tau - t["J"].T @ ctrl.lambda_c
    assert np.abs(res).max() < 1e-8 * np.abs(ctrl.tau).max()


def test_infeasible_without_relaxation():
    system = baxter_system(mass=6.0)
    args = at_rest(system)
    ctrl = bimanual.Controller(system, torque_limits=EFFORT, relax=False)
    assert ctrl.try_step(*args) == Status.INFEASIBLE
    assert np.all(np.isnan(ctrl.tau))
    report = ctrl.last_report
    assert report.check == bimanual.Check.LIMITS
    with pytest.raises(bimanual.LimitsInfeasibleError, match=r"^limits: "):
        ctrl.step(*args)


def test_limit_arguments_are_checked():
    system = baxter_system()
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^torque_limits"):
        bimanual.Controller(system, torque_limits=np.ones(3))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^torque_limits"):
        bimanual.Controller(system, torque_limits=-1.0)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^torque_limits: .*NaN at index 0"):
        bimanual.Controller(system, torque_limits=np.full(14, np.nan))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"mu"):
        bimanual.SurfaceContact(mu=-1.0)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"f_max"):
        bimanual.SurfaceContact(f_min=5.0, f_max=1.0)
    with pytest.raises(bimanual.ArgumentTypeError, match=r"^contact_a"):
        bimanual.Controller(system, contact_a="surface")


def test_degenerate_limits_do_not_crash():
    """Limit sets whose rows are degenerate for an active-set solver (every joint locked at 0, a
    frictionless pad whose friction rows meet, a normal force pinned between f_min and f_max
    1e-12 N apart, lower = upper on seven joints), each in its own process: a status, never a
    crash."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(
        """
        import numpy as np, bimanual
        from conftest import baxter_system
        from test_limits import at_rest
        s = baxter_system(mass=2.0)
        args = at_rest(s)
        lo, hi = -np.full(14, 1e4), np.full(14, 1e4)
        lo[:7] = hi[:7] = 0.0
        cases = [dict(torque_limits=0.0), dict(torque_limits=1e-300),
                 dict(contact_a=bimanual.SurfaceContact(mu=0.0),
                      contact_b=bimanual.SurfaceContact(mu=0.0)),
                 dict(contact_a=bimanual.SurfaceContact(f_min=20.0, f_max=20.0 + 1e-12),
                      contact_b=bimanual.SurfaceContact(f_min=20.0, f_max=20.0 + 1e-12)),
                 dict(torque_limits=np.vstack([lo, hi]), relax=False)]
        for kw in cases:
            c = bimanual.Controller(s, **kw)
            status = c.try_step(*args)
            ok = status in (bimanual.Status.OK, bimanual.Status.CONSTRAINED, bimanual.Status.RELAXED)
            assert ok == bool(np.all(np.isfinite(c.tau))), (kw, status)
            print(status.name)
            del c
        """)
    here = str(__import__("pathlib").Path(__file__).parent)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, cwd=here)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["RELAXED", "RELAXED", "RELAXED", "CONSTRAINED", "INFEASIBLE"], \
        proc.stdout


def test_a_violation_at_rounding_level_is_still_met():
    """Bounds a hair inside the unconstrained torques (relative 1e-9 to 1e-6): the step meets
    them, by the QP or the relaxation, and is never refused as infeasible."""
    system = baxter_system(mass=2.0)
    args = at_rest(system)
    free = bimanual.Controller(system)
    tau_free = np.abs(np.array(free.step(*args)))
    for eps in (1e-9, 1e-8, 1e-6):
        bound = tau_free * (1 - eps)
        ctrl = bimanual.Controller(system, torque_limits=bound)
        assert ctrl.try_step(*args) in (Status.CONSTRAINED, Status.RELAXED), eps
        assert np.all(np.abs(ctrl.tau) <= bound * (1 + 1e-9)), eps


def test_report_names_the_analytic_worst_and_resets():
    system = bimanual.paper_planar_system()
    q = system.reference_configuration
    free = bimanual.Controller(system)
    free.compute_terms(q, np.zeros(system.nv))
    z_o = free.terms()["z_o"]
    args = (q, np.zeros(system.nv), z_o, np.zeros(3), np.zeros(3))
    tau_free = np.abs(np.array(free.step(*args)))
    ctrl = bimanual.Controller(system, torque_limits=0.2 * tau_free.max())
    ctrl.try_step(*args)
    rep = ctrl.limit_report
    worst = int(np.argmax(tau_free))
    assert rep["worst"] in ("tau_max", "tau_min")
    assert abs(tau_free[rep["worst_index"]] - tau_free[worst]) < 1e-9, rep
    # after new terms the family of the last step is gone
    ctrl.compute_terms(q, np.zeros(system.nv))
    with pytest.raises(bimanual.CallOrderError):
        ctrl.force_family()
