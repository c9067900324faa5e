"""Object-model-free control by time-delayed estimation, [Shahbazi] section III-C, eqs. (17)-(20),
and the force prediction of eq. (14)."""

import numpy as np
import pytest

import bimanual
from conftest import (
    WeldedObjectPlant,
    assert_close,
    consistent_velocity,
    make_system,
    offset_reference,
)

#: The paper's rough object: M_bar_o = diag(1 kg, 1 kg, 0.1 kg m^2), CoM midway between the hands.
ROUGH_MASS = 1.0
ROUGH_INERTIA = {
    "planar": np.array([1.0, 1.0, 0.1]),  # diagonal [kg m^2]; planar motion uses the third
    # Baxter's wrists are light: a rough inertia far above the true box's (~0.013 kg m^2) makes
    # the time-delayed estimation unstable (it needs M_bar_hat below about twice M_hat), so the
    # spatial rough object underestimates it instead.
    "baxter": np.array([0.005, 0.005, 0.005]),
}


def rough_copy(name):
    """A second instance of the system whose object is the rough one."""
    system = make_system(name)
    rough = make_system(name)
    q0 = system.reference_configuration
    inertia = ROUGH_INERTIA["baxter" if name == "baxter" else "planar"]
    rough.object = bimanual.rough_object_midway(rough, q0, ROUGH_MASS, inertia)
    return system, rough


def weighted_inverse(A, W):
    """W^-1 A^T (A W^-1 A^T)^-1 for full row rank A."""
    WiAt = np.linalg.solve(W, A.T)
    return WiAt @ np.linalg.inv(A @ WiAt)


def rest_pose(system, terms):
    if system.task_space == bimanual.TaskSpace.PLANAR:
        return terms["z_o"]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = terms["R_o"], terms["p_o"]
    return T


@pytest.mark.parametrize("name", ["paper", "baxter"])
def test_rough_object_midway(name):
    system, rough = rough_copy(name)
    q0 = system.reference_configuration
    c = bimanual.Controller(rough)
    c.compute_terms(q0, np.zeros(system.nv))
    t = c.terms()
    assert_close(t["p_o"], 0.5 * (t["p_a"] + t["p_b"]), 1e-12, "CoM midway between the hands")
    assert_close(t["R_o"], np.eye(3), 1e-12, "rough object aligned with the world")
    assert t["closure_position_error"] < 1e-12 and t["closure_orientation_error"] < 1e-12
    assert_close(rough.object.mass, ROUGH_MASS, 0.0, "rough mass")
    inertia = ROUGH_INERTIA["baxter" if name == "baxter" else "planar"]
    assert_close(np.asarray(rough.object.inertia), np.diag(inertia), 0.0, "rough inertia")
    # The grasp Jacobian does not depend on the object's CoM (section III-C).
    c_true = bimanual.Controller(system)
    c_true.compute_terms(q0, np.zeros(system.nv))
    assert_close(t["J_g"], c_true.terms()["J_g"], 1e-12, "J_g independent of the object model")


@pytest.mark.parametrize("delay", [1, 3])
def test_estimate_ready_after_delay_steps(delay):
    """H = 0 until delay_steps measurements have arrived (the first call's a_measured is
    ignored): estimate_ready is False for the first delay_steps calls, True afterwards; reset()
    starts over."""
    system, rough = rough_copy("paper")
    mf = bimanual.ModelFreeController(rough, delay_steps=delay)
    assert mf.delay_steps == delay
    q0 = system.reference_configuration
    c = bimanual.Controller(rough)
    c.compute_terms(q0, np.zeros(6))
    z = rest_pose(rough, c.terms())
    rng = np.random.default_rng(0)
    for _ in range(2):
        for i in range(delay + 3):
            mf.step(q0, np.zeros(6), z, np.zeros(3), np.zeros(3), rng.standard_normal(6))
            assert mf.estimate_ready == (i >= delay), f"call {i + 1}"
            if i < delay:
                assert_close(mf.estimate, np.zeros(6), 0.0, "H before the estimate is ready")
        mf.reset()
        assert not mf.estimate_ready


@pytest.mark.parametrize("name", ["paper", "authors", "baxter"])
@pytest.mark.parametrize("delay", [1, 2])
def test_eqs_17_to_20_literal(name, delay):
    """Over a sequence of varying states, references and measured accelerations:
    tau(t) = A^# P (M_bar_hat a_des + h) + H(t - L)                         eq. (20)
    H(t)   = tau(t) - A^# P (M_bar_hat a_measured(t + 1) + h)               eq. (19)
    with A = P S^T, M_bar_hat = M + J_ob^T M_bar_o J_ob from the rough object."""
    system, rough = rough_copy(name)
    rng = np.random.default_rng(42)
    W = np.diag(rng.uniform(0.5, 2.0, rough.nu))
    mf = bimanual.ModelFreeController(rough, delay_steps=delay, W_tau=W)
    q0 = rough.reference_configuration
    S = rough.actuation
    K_hist, c_hist, H_hist = [], [], []
    for step in range(6):
        v = consistent_velocity(rough, q0, rng, speed=0.3)
        a_meas = rng.standard_normal(rough.nv)
        probe = bimanual.Controller(rough)
        probe.compute_terms(q0, v)
        pose, v_des, vdot_des = offset_reference(rough, probe.terms(), rng)
        tau = mf.step(q0, v, pose, v_des, vdot_des, a_meas)
        if step > 0:  # the measurement closes the estimate of the previous step
            H_hist.append(c_hist[-1] - K_hist[-1] @ a_meas)
        t = mf.terms()
        P = t["P_qr"]
        A_sharp = weighted_inverse(P @ S.T, W)
        tau_nom = A_sharp @ P @ (t["M_hat"] @ mf.a_des + t["h"])
        H_expected = H_hist[step - delay] if step >= delay else np.zeros(rough.nu)
        assert_close(mf.estimate, H_expected, 1e-9, f"H(t - L) at step {step}", rtol=1e-10)
        assert_close(tau, tau_nom + H_expected, 1e-9, f"eq. (20) at step {step}", rtol=1e-10)
        assert_close(mf.tau, tau, 0.0, "tau property")
        K_hist.append(A_sharp @ P @ t["M_hat"])
        c_hist.append(tau - A_sharp @ P @ t["h"])


@pytest.mark.parametrize("name", ["paper", "baxter"])
def test_lambda_predicted_is_eq14(name):
    """lambda_hat = R^-1 S_c Q^T (M a_des + h - S^T tau), J^T = Q [R; 0], from the arms' terms
    only (no object model)."""
    system, rough = rough_copy(name)
    rng = np.random.default_rng(1)
    mf = bimanual.ModelFreeController(rough)
    q0 = rough.reference_configuration
    for _ in range(3):
        v = consistent_velocity(rough, q0, rng, speed=0.3)
        probe = bimanual.Controller(rough)
        probe.compute_terms(q0, v)
        pose, v_des, vdot_des = offset_reference(rough, probe.terms(), rng)
        mf.step(q0, v, pose, v_des, vdot_des, rng.standard_normal(rough.nv))
        t = mf.terms()
        k2 = 2 * rough.k
        Q, R = np.linalg.qr(t["J"].T, mode="complete")
        residual = t["M"] @ mf.a_des + t["h"] - rough.actuation.T @ mf.tau
        lam = np.linalg.solve(R[:k2], (Q.T @ residual)[:k2])
        assert_close(mf.lambda_predicted, lam, 1e-9, "eq. (14)", rtol=1e-10)


@pytest.mark.parametrize("name", ["paper", "baxter"])
@pytest.mark.parametrize("delay", [1, 2])
def test_static_hold_converges_to_the_full_model(name, delay):
    """Holding the object still: the arms stay at q0 with v = 0, and a_measured is what the true
    closed chain (Pinocchio's constrained dynamics with the true object) does under the previous
    torque. The model-free torque and force prediction converge to the full-model ones."""
    system, rough = rough_copy(name)
    q0 = system.reference_configuration
    nv, k = system.nv, system.k
    zero_k = np.zeros(k)
    full = bimanual.Controller(system)
    full.compute_terms(q0, np.zeros(nv))
    t_true = full.terms()
    tau_full = full.step(q0, np.zeros(nv), rest_pose(system, t_true), zero_k, zero_k)
    plant = WeldedObjectPlant(system)
    mf = bimanual.ModelFreeController(rough, delay_steps=delay)
    probe = bimanual.Controller(rough)
    probe.compute_terms(q0, np.zeros(nv))
    pose = rest_pose(rough, probe.terms())  # the rough controller's own idea of the object pose
    a_meas = np.zeros(nv)
    errors = []
    for _ in range(30 * delay):
        tau = mf.step(q0, np.zeros(nv), pose, zero_k, zero_k, a_meas)
        assert_close(mf.a_des, np.zeros(nv), 1e-12, "a_des of a static hold")
        a_meas, _, _ = plant.forward(q0, np.zeros(nv), tau, t_true["p_o"], t_true["R_o"], zero_k)
        errors.append(np.abs(tau - tau_full).max())
    assert errors[0] > 0.1, "the rough model alone is not the full model"
    assert_close(mf.tau, tau_full, 1e-8, "model-free tau after convergence")
    assert_close(a_meas, np.zeros(nv), 1e-7, "the plant holds still")
    assert_close(mf.lambda_predicted, full.lambda_c, 1e-7, "predicted force vs full model")


def test_static_hold_with_zero_measured_acceleration_keeps_the_torque():
    """With a_measured = 0 and a_des = 0, eq. (19) gives H(t - L) = tau(t - L) - A^# P h, so
    eq. (20) repeats the previous torque: the estimate learns only from measured motion. The
    torque stays the rough nominal one, A^# P h (arms without the object)."""
    system, rough = rough_copy("paper")
    q0 = system.reference_configuration
    mf = bimanual.ModelFreeController(rough)
    probe = bimanual.Controller(rough)
    probe.compute_terms(q0, np.zeros(6))
    pose = rest_pose(rough, probe.terms())
    taus = [mf.step(q0, np.zeros(6), pose, np.zeros(3), np.zeros(3), np.zeros(6)) for _ in range(5)]
    t = mf.terms()
    P = t["P_qr"]
    nominal = weighted_inverse(P, np.eye(6)) @ P @ t["h"]
    for tau in taus:
        assert_close(tau, nominal, 1e-10, "tau with a_measured = 0")
    assert_close(mf.estimate, np.zeros(6), 1e-10, "H")


def test_rough_model_equal_to_true_model_needs_no_correction_of_inertia():
    """If the 'rough' object is the true one, the nominal torque at a_des plus H from a plant
    that realises a_des exactly reproduces the full-model tau from the second step on."""
    system = make_system("paper")
    same = make_system("paper")
    q0 = system.reference_configuration
    rng = np.random.default_rng(5)
    v = consistent_velocity(system, q0, rng, speed=0.3)
    full = bimanual.Controller(system)
    full.compute_terms(q0, v)
    pose, v_des, vdot_des = offset_reference(system, full.terms(), rng)
    tau_full = full.step(q0, v, pose, v_des, vdot_des)
    mf = bimanual.ModelFreeController(same)
    plant = WeldedObjectPlant(system)
    t = full.terms()
    a_meas = np.zeros(6)
    for i in range(3):
        tau = mf.step(q0, v, pose, v_des, vdot_des, a_meas)
        a_meas, _, _ = plant.forward(q0, v, tau, t["p_o"], t["R_o"], t["v_o"])
        if i >= 1:
            assert_close(tau, tau_full, 1e-9, f"tau at step {i + 1}")
