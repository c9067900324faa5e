"""Stages of the core bound as functions and split points: the grasp matrix of [Shahbazi] eq. (3)
(``_core.grasp_matrix``), the force split of eq. (16) (``_core.force_split``), the controller's
split after the Pinocchio terms (``compute_robot_terms`` + ``step_from_robot_terms``), and the
model-free controller's first estimate (``initial_estimate``). Each is compared with what the
controller computes itself."""

import numpy as np
import pytest

import bimanual
from bimanual import _core
from conftest import (
    assert_close,
    lever_map,
    make_system,
    offset_reference,
    run_isolated,
    stepped_controller,
)

SYSTEMS = ["paper", "baxter"]


def pose_of(system, terms):
    """The object's current pose as step() takes it: z (3) in the plane, 4x4 in space."""
    if system.task_space == bimanual.TaskSpace.PLANAR:
        return terms["z_o"]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = terms["R_o"], terms["p_o"]
    return T


# --- grasp matrix, eq. (3) ------------------------------------------------------------------------


@pytest.mark.parametrize("name", SYSTEMS)
def test_grasp_matrix_is_the_controllers(name):
    """grasp_matrix(p_oa, p_ob) is the controller's G_o bit for bit (the same C++ code), at the
    closed-chain configuration and after a step with a nonzero velocity."""
    system = make_system(name)
    ctrl, _, _ = stepped_controller(system, seed=3)
    t = ctrl.terms()
    G_o = _core.grasp_matrix(system.task_space, t["p_oa"], t["p_ob"])
    assert G_o.shape == (2 * system.k, system.k)
    assert_close(G_o, t["G_o"], 0.0, "grasp_matrix vs terms()['G_o']")
    assert_close(G_o[: system.k], t["G_oa"], 0.0, "G_oa block")
    assert_close(G_o[system.k :], t["G_ob"], 0.0, "G_ob block")


@pytest.mark.parametrize("space", [bimanual.TaskSpace.PLANAR, bimanual.TaskSpace.SPATIAL])
def test_grasp_matrix_definition(space):
    """G_oi = [[I, [p]x], [0, I]] (planar [[1, 0, p_y], [0, 1, -p_x], [0, 0, 1]]): the hand's
    velocity v_i = v_o + p_oi x w, for arbitrary lever arms; array-likes of any dtype."""
    system = make_system("paper" if space == bimanual.TaskSpace.PLANAR else "baxter")
    rng = np.random.default_rng(5)
    p_oa, p_ob = rng.standard_normal(3), rng.standard_normal(3)
    G_o = _core.grasp_matrix(space, p_oa, p_ob)
    assert_close(G_o, np.vstack([lever_map(system, p_oa), lever_map(system, p_ob)]), 1e-15, "G_o")
    # Lists, integers and non-contiguous views are accepted.
    assert_close(_core.grasp_matrix(space, [1, 2, 3], (4, 5, 6)),
                 _core.grasp_matrix(space, np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0])),
                 0.0, "list and tuple inputs")
    wide = np.arange(12.0).reshape(3, 4)
    assert_close(_core.grasp_matrix(space, wide[:, 1], wide[:, 2]),
                 _core.grasp_matrix(space, wide[:, 1].copy(), wide[:, 2].copy()), 0.0, "views")


def test_grasp_matrix_bad_inputs():
    planar = bimanual.TaskSpace.PLANAR
    cases = [
        ((np.zeros(2), np.zeros(3)),
         r"^p_oa: expected a vector of size 3 \(3-D lever arm p_o - p_i\), got size 2$"),
        ((np.zeros(3), np.zeros((3, 1))),
         r"^p_ob: expected a 3-vector p_o - p_i \[m\] of shape \(3,\), got dtype float64, "
         r"shape \(3, 1\)$"),
        ((np.array([0.0, np.nan, 0.0]), np.zeros(3)),
         r"^p_oa: expected finite values, got nan at index 1$"),
        ((np.zeros(3), [0.0, np.inf, 1.0]), r"^p_ob: expected finite values, got inf at index 1$"),
        ((np.zeros(3), "abc"), r"^p_ob: expected a 3-vector .* got 'abc' \(dtype <U3, shape \(\)\)$"),
    ]
    for args, pattern in cases:
        with pytest.raises(bimanual.InvalidArgumentError, match=pattern):
            _core.grasp_matrix(planar, *args)
    with pytest.raises(TypeError):
        _core.grasp_matrix("planar", np.zeros(3), np.zeros(3))


# --- force split, eq. (16) ------------------------------------------------------------------------


@pytest.mark.parametrize("name", SYSTEMS)
@pytest.mark.parametrize("cost", [bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE],
                         ids=["torque", "contact_force"])
def test_force_split_is_the_controllers(name, cost):
    """force_split(G_o, lambda_c) is the controller's (lambda_m, lambda_s) bit for bit; the squeeze
    part has no net wrench, G_o^T lambda_s = 0, and lambda_m + lambda_s = lambda_c."""
    system = make_system(name)
    ctrl, _, _ = stepped_controller(system, cost=cost, seed=4)
    G_o = ctrl.terms()["G_o"]
    lambda_m, lambda_s = _core.force_split(G_o, ctrl.lambda_c)
    assert_close(lambda_m, ctrl.lambda_m, 0.0, "lambda_m vs the controller's")
    assert_close(lambda_s, ctrl.lambda_s, 0.0, "lambda_s vs the controller's")
    scale = max(1.0, np.linalg.norm(ctrl.lambda_c))
    assert_close(G_o.T @ lambda_s, np.zeros(system.k), 1e-12 * scale, "G_o^T lambda_s = 0")
    assert_close(lambda_m + lambda_s, ctrl.lambda_c, 1e-12 * scale, "lambda_m + lambda_s")
    assert_close(lambda_m, np.linalg.pinv(G_o.T) @ G_o.T @ ctrl.lambda_c, 1e-10 * scale,
                 "lambda_m = (G_o^T)^+ G_o^T lambda_c")
    # From the bound grasp matrix and a list.
    t = ctrl.terms()
    G = _core.grasp_matrix(system.task_space, t["p_oa"], t["p_ob"])
    again = _core.force_split(G, list(ctrl.lambda_c))
    assert_close(again[0], lambda_m, 0.0, "lambda_m from grasp_matrix and a list")


def test_force_split_bad_inputs():
    G = _core.grasp_matrix(bimanual.TaskSpace.PLANAR, [0.1, 0.0, 0.0], [-0.1, 0.0, 0.0])
    lam = np.arange(6.0)
    G_nan = G.copy()
    G_nan[4, 2] = np.nan
    cases = [
        ((G[:5], lam), r"^G_o: expected a grasp matrix \[G_oa; G_ob\] of shape \(2k, k\), k >= 1, "
                       r"got shape \(5, 3\)$"),
        ((G[:, 0], lam), r"^G_o: expected a grasp matrix .* got dtype float64, shape \(6,\)$"),
        ((G_nan, lam), r"^G_o: expected finite values, got nan at index \(4, 2\)$"),
        ((G, lam[:5]), r"^lambda_c: expected a vector of size 6 \(2k = rows of G_o\), got size 5$"),
        ((G, np.array([0, 0, np.inf, 0, 0, 0])),
         r"^lambda_c: expected finite values, got inf at index 2$"),
        ((G, lam.reshape(6, 1)), r"^lambda_c: expected a vector of shape \(2k,\), got dtype float64, shape"),
        ((np.zeros((6, 3)), lam), r"^G_o: expected full column rank k = 3 \(a grasp matrix\), got "
                                  r"rank 0: smallest singular value 0 <= "),
        ((np.hstack([G[:, :2], G[:, :1]]), lam), r"^G_o: expected full column rank k = 3 .* got "
                                                 r"rank 2: smallest singular value "),
    ]
    for args, pattern in cases:
        with pytest.raises(bimanual.InvalidArgumentError, match=pattern):
            _core.force_split(*args)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^rank_tolerance: expected a number"):
        _core.force_split(G, lam, rank_tolerance=0.0)


# --- the controller's split point after the Pinocchio terms ---------------------------------------


@pytest.mark.parametrize("name", ["paper", "authors", "baxter"])
@pytest.mark.parametrize("cost", [bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE],
                         ids=["torque", "contact_force"])
def test_split_route_is_step(name, cost):
    """compute_robot_terms(q, v) then step_from_robot_terms(pose, v_des, vdot_des) gives the tau
    and forces of step(q, v, pose, v_des, vdot_des) bit for bit."""
    system = make_system(name)
    ref_ctrl, q, v = stepped_controller(system, cost=cost, seed=6)
    rng = np.random.default_rng(6)
    whole = bimanual.Controller(system, cost=cost)
    split = bimanual.Controller(system, cost=cost)
    for _ in range(3):
        reference = offset_reference(system, ref_ctrl.terms(), rng)
        tau = whole.step(q, v, *reference)
        split.compute_robot_terms(q, v)
        assert_close(split.terms()["M"], whole.terms()["M"], 0.0, "M after compute_robot_terms")
        tau_split = split.step_from_robot_terms(*reference)
        assert_close(tau_split, tau, 0.0, "tau")
        for attr in ("a_des", "lambda_c", "lambda_m", "lambda_s"):
            assert_close(getattr(split, attr), getattr(whole, attr), 0.0, attr)


def test_step_from_robot_terms_needs_robot_terms():
    system = make_system("paper")
    ctrl = bimanual.Controller(system)
    q = system.reference_configuration
    with pytest.raises(bimanual.CallOrderError,
                       match=r"^stepFromRobotTerms: call computeRobotTerms\(q, v\) "
                             r"\(Python: compute_robot_terms\) first$"):
        ctrl.step_from_robot_terms(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^q: expected a vector of size 6"):
        ctrl.compute_robot_terms(q[:5], np.zeros(6))
    ctrl.compute_robot_terms(q, np.zeros(6))
    with pytest.raises(bimanual.CallOrderError, match=r"^torque: call computeTerms"):
        ctrl.torque(np.zeros(6))  # the robot terms alone do not make the rest of section II
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^pose_des: expected a planar z"):
        ctrl.step_from_robot_terms(np.eye(4), np.zeros(3), np.zeros(3))


# --- the model-free controller's first estimate ---------------------------------------------------


def weighted_inverse(A):
    """A^# = A^T (A A^T)^-1 (W = I) for full row rank A."""
    return A.T @ np.linalg.inv(A @ A.T)


@pytest.mark.parametrize("name", SYSTEMS)
def test_static_hold_start_is_the_full_model_torque(name):
    """initial_estimate='static_hold' with the rough object equal to the true one, at rest:
    H_0 = (P S^T)^# P (h_hat - h) at v = 0, and the first tau is the full-model controller's tau
    at the same a_des (torque cost), to rounding."""
    system = make_system(name)
    q = system.reference_configuration
    v0 = np.zeros(system.nv)
    mf = bimanual.ModelFreeController(system, initial_estimate="static_hold")
    assert mf.initial_estimate == "static_hold"
    full = bimanual.Controller(system)
    full.compute_terms(q, v0)
    t = full.terms()
    rng = np.random.default_rng(2)
    pose, v_des, vdot_des = offset_reference(system, t, rng)
    tau = mf.step(q, v0, pose, v_des, vdot_des, np.zeros(system.nv))
    assert not mf.estimate_ready
    P, S = t["P_qr"], system.actuation
    H_0 = weighted_inverse(P @ S.T) @ P @ (t["h_hat"] - t["h"])
    assert np.linalg.norm(H_0) > 1e-2, "gravity on the object needs torque"
    tau_full = full.torque(mf.a_des)
    scale = max(1.0, np.linalg.norm(tau_full))
    assert_close(mf.estimate, H_0, 1e-10 * scale, "H_0 = (P S^T)^# P (h_hat - h) at v = 0")
    assert_close(tau, tau_full, 1e-10 * scale, "first tau vs full-model tau at a_des")


@pytest.mark.parametrize("delay", [1, 2])
def test_initial_estimate_choices(delay):
    """'zero' (the default) keeps H = 0 until the estimate is ready; 'static_hold' only changes H
    in those steps (same tau_nom, same a_des); the enum works as well as the name."""
    system = make_system("paper")
    rough = make_system("paper")
    q = system.reference_configuration
    rough.object = bimanual.rough_object_midway(rough, q, 1.0, np.array([1.0, 1.0, 0.1]))
    default = bimanual.ModelFreeController(rough, delay_steps=delay)
    zero = bimanual.ModelFreeController(rough, delay_steps=delay, initial_estimate="zero")
    hold = bimanual.ModelFreeController(rough, delay_steps=delay,
                                        initial_estimate=_core.InitialEstimate.STATIC_HOLD)
    assert default.initial_estimate == zero.initial_estimate == "zero"
    assert hold.initial_estimate == "static_hold"
    probe = bimanual.Controller(rough)
    probe.compute_terms(q, np.zeros(6))
    pose = pose_of(rough, probe.terms())
    rng = np.random.default_rng(1)
    for i in range(delay + 2):
        a_m = rng.standard_normal(6)
        args = (q, np.zeros(6), pose, np.zeros(3), np.zeros(3), a_m)
        tau_default, tau_zero, tau_hold = default.step(*args), zero.step(*args), hold.step(*args)
        assert_close(tau_default, tau_zero, 0.0, "default = 'zero'")
        if i < delay:
            assert_close(zero.estimate, np.zeros(6), 0.0, "H = 0 before the estimate is ready")
            assert np.linalg.norm(hold.estimate) > 1e-2
            assert_close(tau_hold - hold.estimate, tau_zero, 1e-12, "same nominal torque")
            assert_close(hold.a_des, zero.a_des, 0.0, "same a_des")
        assert hold.estimate_ready == zero.estimate_ready == (i >= delay)


def test_initial_estimate_bad_values():
    system = make_system("paper")
    for value in ("Zero", "static", 1, None):
        with pytest.raises(bimanual.InvalidArgumentError,
                           match=r"^initial_estimate: expected one of 'zero', 'static_hold' "
                                 r"\(or a bimanual InitialEstimate\), got "):
            bimanual.ModelFreeController(system, initial_estimate=value)
    mf = bimanual.ModelFreeController(system)
    with pytest.raises(AttributeError):
        mf.initial_estimate = "static_hold"


def test_bad_inputs_do_not_crash():
    """Odd array-likes reach the checks as errors, never as a crash of the interpreter."""
    results = run_isolated([
        "bimanual._core.grasp_matrix(bimanual.TaskSpace.SPATIAL, np.zeros((0,)), np.zeros(3))",
        "bimanual._core.force_split(np.zeros((0, 0)), np.zeros(0))",
        "bimanual._core.force_split([[1, 2], [3, 4]], [1, 2])",
        "bimanual._core.force_split(np.eye(6)[:, :3], object())",
    ])
    for r in results:
        assert not r.get("crashed"), r["message"]
        # ArgumentTypeError (an object() is not an array) is an InvalidArgumentError too
        assert "InvalidArgumentError" in r["mro"], r
