"""The grasp map and the grasp Jacobian, [Shahbazi] eqs. (3)-(7), against finite differences of
Pinocchio's forward kinematics on the configuration manifold (pinocchio.integrate)."""

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from conftest import (
    PinocchioRobot,
    assert_close,
    consistent_velocity,
    fd_tolerance,
    lever_map,
    rotation_rate,
    task_rows,
)

STEP = 1e-5


def terms_at(system, q, v):
    ctrl = bimanual.Controller(system)
    ctrl.compute_terms(q, v)
    return ctrl.terms()


def random_state(system, seed, spread=0.2):
    """A configuration near the reference (the chain need not close for kinematic checks) and a
    unit-norm velocity."""
    rng = np.random.default_rng(seed)
    q = system.reference_configuration + spread * rng.uniform(-1, 1, system.nv)
    v = rng.standard_normal(system.nv)
    return q, v / np.linalg.norm(v)


def twist_fd(robot, q, v, which, step=STEP):
    """World-aligned (linear; angular) velocity of frame `which` (0 hand a, 1 hand b, 2 object)
    along q(t) = integrate(q, t v), by central differences of the forward kinematics."""
    plus = robot.placements(robot.integrate(q, v, step))[which]
    minus = robot.placements(robot.integrate(q, v, -step))[which]
    lin = (plus.translation - minus.translation) / (2 * step)
    ang = rotation_rate(plus.rotation, minus.rotation, step)
    return np.concatenate([lin, ang])


def closure_error(robot, q):
    """Eq. (4) as a world-frame error: where hand a is minus where the object (placed from hand
    b) says it should be, and the rotation between the two, as a 6-vector."""
    oMa, _, oMo = robot.placements(q)
    oMa_from_b = oMo * robot.a_M_o.inverse()
    return np.concatenate(
        [oMa.translation - oMa_from_b.translation, pin.log3(oMa.rotation @ oMa_from_b.rotation.T)]
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_hand_jacobians_match_fd_of_forward_kinematics(system, seed):
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)
    rows = task_rows(system)
    tol = fd_tolerance(STEP, scale=10.0)
    assert_close(t["J_a"] @ v, twist_fd(robot, q, v, 0)[rows], tol, "J_a v vs FD of fk_a")
    assert_close(t["J_b"] @ v, twist_fd(robot, q, v, 1)[rows], tol, "J_b v vs FD of fk_b")
    assert_close(t["J"], np.vstack([t["J_a"], t["J_b"]]), 0.0, "J = [J_a; J_b]")
    assert_close(t["v_a"], t["J_a"] @ v, 1e-12, "v_a = J_a v")
    assert_close(t["v_b"], t["J_b"] @ v, 1e-12, "v_b = J_b v")


@pytest.mark.parametrize("seed", [0, 1])
def test_hand_placements_match_pinocchio(system, seed):
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)
    oMa, oMb, oMo = robot.placements(q)
    assert_close(t["p_a"], oMa.translation, 1e-12, "p_a")
    assert_close(t["R_a"], oMa.rotation, 1e-12, "R_a")
    assert_close(t["p_b"], oMb.translation, 1e-12, "p_b")
    assert_close(t["R_b"], oMb.rotation, 1e-12, "R_b")
    assert_close(t["p_o"], oMo.translation, 1e-12, "p_o from fk_b, eq. (4)")
    assert_close(t["R_o"], oMo.rotation, 1e-12, "R_o from fk_b, eq. (4)")
    T_a, T_b = system.hand_poses(q)
    assert_close(T_a, oMa.homogeneous, 1e-12, "hand_poses a")
    assert_close(T_b, oMb.homogeneous, 1e-12, "hand_poses b")


@pytest.mark.parametrize("seed", [0, 1])
def test_object_jacobian_matches_fd_of_object_pose(system, seed):
    """J_ob v = G_ob^-1 J_b v is the object's CoM twist, eq. (5)."""
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)
    rows = task_rows(system)
    tol = fd_tolerance(STEP, scale=10.0)
    assert_close(t["J_ob"] @ v, twist_fd(robot, q, v, 2)[rows], tol, "J_ob v vs FD of the object")
    assert_close(t["v_o"], t["J_ob"] @ v, 1e-12, "v_o = J_ob v")
    assert_close(t["J_ob"], t["G_ob_inv"] @ t["J_b"], 1e-12, "J_ob = G_ob^-1 J_b")


@pytest.mark.parametrize("seed", [0, 1])
def test_grasp_map_formula_eq3(system, seed):
    """G_oi = [[I, p_{o/i} x], [0, I]] (planar [[1, 0, p_y], [0, 1, -p_x], [0, 0, 1]]) with
    p_{o/i} = p_o - p_i from the forward kinematics; G_o = [G_oa; G_ob]; G_ab = G_oa G_ob^-1."""
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)
    oMa, oMb, oMo = robot.placements(q)
    p_oa = oMo.translation - oMa.translation
    p_ob = oMo.translation - oMb.translation
    assert_close(t["p_oa"], p_oa, 1e-12, "p_{o/a}")
    assert_close(t["p_ob"], p_ob, 1e-12, "p_{o/b}")
    assert_close(t["G_oa"], lever_map(system, p_oa), 1e-12, "G_oa, eq. (3)")
    assert_close(t["G_ob"], lever_map(system, p_ob), 1e-12, "G_ob, eq. (3)")
    assert_close(t["G_ob_inv"], np.linalg.inv(lever_map(system, p_ob)), 1e-12, "G_ob^-1")
    assert_close(t["G_o"], np.vstack([t["G_oa"], t["G_ob"]]), 0.0, "G_o = [G_oa; G_ob]")
    assert_close(t["G_ab"], t["G_oa"] @ t["G_ob_inv"], 1e-12, "G_ab = G_oa G_ob^-1")
    # Section III-C: G_oa G_ob^-1 depends only on p_{o/a} - p_{o/b} = p_b - p_a, not on the CoM.
    assert_close(t["G_ab"], lever_map(system, oMb.translation - oMa.translation), 1e-12,
                 "G_ab is independent of the object's CoM")


@pytest.mark.parametrize("seed", [0, 1])
def test_grasp_map_rates_match_fd(system, seed):
    """Gdot_oa, Gdot_ob against central differences of G_oi(q(t)) built from the forward
    kinematics with eq. (3)."""
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)

    def grasp_maps(qq):
        oMa, oMb, oMo = robot.placements(qq)
        return (lever_map(system, oMo.translation - oMa.translation),
                lever_map(system, oMo.translation - oMb.translation))

    plus = grasp_maps(robot.integrate(q, v, STEP))
    minus = grasp_maps(robot.integrate(q, v, -STEP))
    tol = fd_tolerance(STEP, scale=10.0)
    assert_close(t["Gdot_oa"], (plus[0] - minus[0]) / (2 * STEP), tol, "Gdot_oa vs FD")
    assert_close(t["Gdot_ob"], (plus[1] - minus[1]) / (2 * STEP), tol, "Gdot_ob vs FD")


@pytest.mark.parametrize("seed", [0, 1])
def test_drift_terms_match_fd(system, seed):
    """Jdot_a v, Jdot_b v (Pinocchio's classical acceleration) and Jdot_g v, Jdot_ob v (the
    library's own chain rule) against central differences of J(q(t)) v at constant v."""
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)
    t_plus = terms_at(system, robot.integrate(q, v, STEP), v)
    t_minus = terms_at(system, robot.integrate(q, v, -STEP), v)
    tol = fd_tolerance(STEP, scale=10.0)
    for name, J, drift in [
        ("a", "J_a", "Jdot_a_v"),
        ("b", "J_b", "Jdot_b_v"),
        ("g", "J_g", "Jdot_g_v"),
        ("ob", "J_ob", "Jdot_ob_v"),
    ]:
        fd = (t_plus[J] @ v - t_minus[J] @ v) / (2 * STEP)
        assert_close(t[drift], fd, tol, f"Jdot_{name} v vs FD of J_{name}(q(t)) v")
    # The hands' drifts against Pinocchio directly (classical acceleration at a = 0).
    acc_a, acc_b = robot.drifts(q, v)
    rows = task_rows(system)
    assert_close(t["Jdot_a_v"], acc_a[rows], 1e-10, "Jdot_a v vs Pinocchio")
    assert_close(t["Jdot_b_v"], acc_b[rows], 1e-10, "Jdot_b v vs Pinocchio")
    # The hand Jacobians themselves against Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobians.
    J_a, J_b = robot.jacobians(q)
    assert_close(t["J_a"], J_a[rows], 1e-12, "J_a vs Pinocchio")
    assert_close(t["J_b"], J_b[rows], 1e-12, "J_b vs Pinocchio")


OUTER_STEP = 1e-3


@pytest.mark.parametrize("seed", [0, 1])
def test_drifts_are_second_derivatives_of_forward_kinematics(system, seed):
    """Along q(t) = integrate(q, t v) (a = 0), Jdot_i v and Jdot_ob v are the classical
    accelerations of the hands and of the object: the second central difference of the FK
    positions, and the central difference of the FK angular velocities (nested differences; the
    bound adds the inner step's error divided by the outer step)."""
    robot = PinocchioRobot(system)
    q, v = random_state(system, seed)
    t = terms_at(system, q, v)
    rows = task_rows(system)
    H = OUTER_STEP
    tol = fd_tolerance(H, scale=10.0) + 10.0 * np.finfo(float).eps / H**2 \
        + fd_tolerance(STEP, scale=10.0) / H
    for which, key in ((0, "Jdot_a_v"), (1, "Jdot_b_v"), (2, "Jdot_ob_v")):
        p = [robot.placements(robot.integrate(q, v, s))[which].translation for s in (-H, 0.0, H)]
        lin = (p[2] - 2 * p[1] + p[0]) / H**2
        w_plus = twist_fd(robot, robot.integrate(q, v, H), v, which)[3:]
        w_minus = twist_fd(robot, robot.integrate(q, v, -H), v, which)[3:]
        acc = np.concatenate([lin, (w_plus - w_minus) / (2 * H)])
        assert_close(t[key], acc[rows], tol, f"{key} vs second differences of the FK")


@pytest.mark.parametrize("seed", [0, 1])
def test_grasp_jacobian_is_the_rate_of_the_closure_error(system, seed):
    """At a configuration where the chain closes, J_g v = d/dt of the closure error of eq. (4)
    (world frame) along any v, eq. (7)."""
    robot = PinocchioRobot(system)
    _, v = random_state(system, seed)
    q = system.reference_configuration
    t = terms_at(system, q, v)
    fd = (closure_error(robot, robot.integrate(q, v, STEP))
          - closure_error(robot, robot.integrate(q, v, -STEP))) / (2 * STEP)
    rows = task_rows(system)
    assert_close(t["J_g"] @ v, fd[rows], fd_tolerance(STEP, scale=10.0), "J_g v vs FD of eq. (4)")
    assert_close(t["J_g"], t["J_a"] - t["G_ab"] @ t["J_b"], 1e-12, "J_g = J_a - G_oa G_ob^-1 J_b")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_consistent_velocity_moves_the_chain_rigidly(system, seed):
    """On v = N z (N a basis of null(J_g)): J_g v = 0 (eq. 6), the chain stays closed to second
    order along q(t), both hands see the same object twist (eq. 5), and v_i = G_oi v_o (eq. 3)."""
    rng = np.random.default_rng(seed)
    robot = PinocchioRobot(system)
    q = system.reference_configuration
    v = consistent_velocity(system, q, rng, speed=1.0)
    t = terms_at(system, q, v)
    rows = task_rows(system)
    assert_close(t["J_g"] @ v, np.zeros(system.k), 1e-12, "J_g v, eq. (6)")
    assert t["closure_position_error"] < 1e-12
    assert t["closure_orientation_error"] < 1e-12
    fd = (closure_error(robot, robot.integrate(q, v, STEP))
          - closure_error(robot, robot.integrate(q, v, -STEP))) / (2 * STEP)
    assert_close(fd[rows], np.zeros(system.k), fd_tolerance(STEP, scale=10.0),
                 "closure error rate along v")
    v_o = twist_fd(robot, q, v, 2)[rows]
    tol = fd_tolerance(STEP, scale=10.0)
    assert_close(t["v_o"], v_o, tol, "v_o vs FD of the object pose")
    assert_close(np.linalg.solve(t["G_oa"], t["J_a"] @ v), t["v_o"], 1e-12,
                 "G_oa^-1 J_a v = G_ob^-1 J_b v, eq. (5)")
    assert_close(t["v_a"], t["G_oa"] @ t["v_o"], 1e-12, "v_a = G_oa v_o, eq. (3)")
    assert_close(t["v_b"], t["G_ob"] @ t["v_o"], 1e-12, "v_b = G_ob v_o, eq. (3)")


def test_velocity_violating_the_grasp_is_seen_by_j_g(system):
    """A velocity outside null(J_g) opens the chain: J_g detects what the FK sees."""
    robot = PinocchioRobot(system)
    q = system.reference_configuration
    t = terms_at(system, q, np.zeros(system.nv))
    v = t["J_g"].T @ np.ones(system.k)  # in range(J_g^T), orthogonal to null(J_g)
    v /= np.linalg.norm(v)
    fd = (closure_error(robot, robot.integrate(q, v, STEP))
          - closure_error(robot, robot.integrate(q, v, -STEP))) / (2 * STEP)
    rows = task_rows(system)
    assert np.linalg.norm(fd[rows]) > 1e-2
    assert_close(t["J_g"] @ v, fd[rows], fd_tolerance(STEP, scale=10.0), "J_g v")


def test_object_pose_at_the_reference(system):
    """The chain closes at the reference configuration (eq. 4); the planar paper system holds
    the object at z_o,0 = (0, 0.9, 0)."""
    t = terms_at(system, system.reference_configuration, np.zeros(system.nv))
    assert t["closure_position_error"] < 1e-12
    assert t["closure_orientation_error"] < 1e-12
    if system.task_space == bimanual.TaskSpace.PLANAR:
        assert_close(t["z_o"], [0.0, 0.9, 0.0], 1e-12, "z_o,0 of section IV")
        assert_close(t["p_o"][2], 0.0, 0.0, "planar object stays in z = 0")
    else:
        assert_close(t["z_o"][:3], t["p_o"], 0.0, "z_o position")
        assert_close(pin.exp3(t["z_o"][3:]), t["R_o"], 1e-12, "z_o rotation vector")
