"""The arms' dynamics (1), the object's dynamics (2) and the combined dynamics (8) of
[Shahbazi] section II, against Pinocchio and against the printed formulas."""

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from conftest import PinocchioRobot, assert_close, consistent_velocity, task_rows


def terms_at(system, q, v):
    ctrl = bimanual.Controller(system)
    ctrl.compute_terms(q, v)
    return ctrl.terms()


def state(system, seed, consistent=True):
    rng = np.random.default_rng(seed)
    q = system.reference_configuration
    if consistent:
        return q, consistent_velocity(system, q, rng, speed=1.0)
    return q, rng.standard_normal(system.nv)


@pytest.mark.parametrize("seed", [0, 1])
def test_arm_terms_match_pinocchio(system, seed):
    """M (crba) and h = nle + diag(d) v of eq. (1)."""
    q, v = state(system, seed, consistent=False)
    t = terms_at(system, q, v)
    robot = PinocchioRobot(system)
    M = pin.crba(robot.model, robot.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(robot.model, robot.data, q, v) + system.damping * v
    assert_close(t["M"], M, 1e-12, "M, eq. (1)")
    assert_close(t["h"], h, 1e-12, "h, eq. (1)")
    assert_close(t["M"], t["M"].T, 0.0, "M symmetric")


def test_authors_variant_has_damping_and_no_gravity():
    s = bimanual.paper_planar_system("authors")
    assert_close(s.damping, np.full(6, 2.0), 0.0, "damping of the authors' variant")
    assert_close(s.gravity, np.zeros(3), 0.0, "gravity of the authors' variant")
    p = bimanual.paper_planar_system("paper")
    assert_close(p.damping, np.zeros(6), 0.0, "damping of the printed variant")
    assert_close(p.gravity, [0.0, -9.81, 0.0], 0.0, "gravity of the printed variant")


@pytest.mark.parametrize("seed", [0, 1])
def test_object_dynamics_match_pinocchio_rnea(system, seed):
    """M_o vdot_o + h_o of eq. (2) is the wrench (world-aligned, at the CoM) that Pinocchio's RNEA
    needs to move a free body with the object's inertia that way."""
    rng = np.random.default_rng(seed)
    q, v = state(system, seed)
    t = terms_at(system, q, v)
    obj = system.object
    planar = system.task_space == bimanual.TaskSpace.PLANAR
    body = pin.Model()
    body.gravity.linear = np.asarray(system.gravity)
    joint = body.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object")
    body.appendBodyToJoint(joint, pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia)),
                           pin.SE3.Identity())
    data = body.createData()
    R, p_o = t["R_o"], t["p_o"]
    rows = task_rows(system)
    vdot6 = np.zeros(6)
    v6 = np.zeros(6)
    vdot6[rows] = rng.standard_normal(system.k)
    v6[rows] = t["v_o"]
    # Free-flyer velocity and (spatial) acceleration in the body frame from the world-aligned
    # CoM twist (pdot, w) and its classical derivative (pddot, wdot).
    v_loc = np.concatenate([R.T @ v6[:3], R.T @ v6[3:]])
    a_loc = np.concatenate([R.T @ vdot6[:3] - np.cross(v_loc[3:], v_loc[:3]), R.T @ vdot6[3:]])
    f_loc = pin.rnea(body, data, pin.SE3ToXYZQUAT(pin.SE3(R, p_o)), v_loc, a_loc)
    wrench = np.concatenate([R @ f_loc[:3], R @ f_loc[3:]])
    assert_close(t["M_o"] @ vdot6[rows] + t["h_o"], wrench[rows], 1e-10,
                 "M_o vdot_o + h_o vs RNEA of the object")
    if planar:
        assert_close(t["M_o"], np.diag([obj.mass, obj.mass, obj.inertia[2][2]]), 0.0, "planar M_o")


@pytest.mark.parametrize("seed", [0, 1])
def test_combined_dynamics_printed_formula_eq8(system, seed):
    """M_hat = M + J_b^T G_ob^-T M_o G_ob^-1 J_b and
    h_hat = h + J_b^T G_ob^-T (h_o + M_o G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v)."""
    q, v = state(system, seed)
    t = terms_at(system, q, v)
    Gi = np.linalg.inv(t["G_ob"])
    J_b, M_o = t["J_b"], t["M_o"]
    M_hat = t["M"] + J_b.T @ Gi.T @ M_o @ Gi @ J_b
    drift = Gi @ (t["Jdot_b_v"] - t["Gdot_ob"] @ Gi @ J_b @ v)
    h_hat = t["h"] + J_b.T @ Gi.T @ (t["h_o"] + M_o @ drift)
    assert_close(t["M_hat"], M_hat, 1e-11, "M_hat, eq. (8)")
    assert_close(t["h_hat"], h_hat, 1e-11, "h_hat, eq. (8)")
    assert_close(t["Jdot_ob_v"], drift, 1e-12, "G_ob^-1 (Jdot_b - Gdot_ob G_ob^-1 J_b) v")
    assert_close(t["M_hat"], t["M_hat"].T, 1e-12, "M_hat symmetric")
    assert np.linalg.eigvalsh(t["M_hat"]).min() > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_eliminating_lambda_b_gives_eq8(system, seed):
    """For any a and lambda_a, with lambda_b from eq. (2), the arms' generalised force
    M a + h - J^T lambda equals M_hat a + h_hat - J_g^T lambda_a (the derivation of eq. 8)."""
    rng = np.random.default_rng(100 + seed)
    q, v = state(system, seed)
    t = terms_at(system, q, v)
    a = rng.standard_normal(system.nv)
    lambda_a = rng.standard_normal(system.k)
    vdot_o = t["J_ob"] @ a + t["Jdot_ob_v"]
    lambda_b = -np.linalg.solve(t["G_ob"].T, t["G_oa"].T @ lambda_a + t["M_o"] @ vdot_o + t["h_o"])
    lhs = t["M"] @ a + t["h"] - t["J_a"].T @ lambda_a - t["J_b"].T @ lambda_b
    rhs = t["M_hat"] @ a + t["h_hat"] - t["J_g"].T @ lambda_a
    assert_close(lhs, rhs, 1e-10, "eq. (1) with eq. (2) substituted = eq. (8)")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_combined_kinetic_energy(system, seed):
    """On a constraint-consistent v, v^T M_hat v = v^T M v + v_o^T M_o v_o: the combined inertia
    is the arms' plus the object's."""
    q, v = state(system, seed)
    t = terms_at(system, q, v)
    assert_close(v @ t["M_hat"] @ v, v @ t["M"] @ v + t["v_o"] @ t["M_o"] @ t["v_o"], 1e-12,
                 "kinetic energy")


def test_object_terms_follow_the_object_model():
    """Changing the object changes M_o, h_o, M_hat, h_hat but not the arms' terms or J_g."""
    base = bimanual.paper_planar_system("paper")
    heavy = bimanual.paper_planar_system("paper")
    obj = heavy.object
    obj.mass = 5.0
    heavy.object = obj
    q = base.reference_configuration
    v = consistent_velocity(base, q, np.random.default_rng(3))
    t0, t1 = terms_at(base, q, v), terms_at(heavy, q, v)
    for key in ("M", "h", "J_a", "J_b", "J_g", "Jdot_g_v"):
        assert_close(t1[key], t0[key], 0.0, key)
    assert_close(t1["M_o"][0, 0], 5.0, 0.0, "m_o")
    assert_close(t1["h_o"], [0.0, 5.0 * 9.81, 0.0], 1e-12, "h_o = -m_o g")
    assert not np.allclose(t1["M_hat"], t0["M_hat"])
