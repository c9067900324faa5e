"""Online identification of the held object through the binding (object_identification.hpp):
the regressor against a Newton-Euler equation written here, the virtual force sensor of a
Controller step against Y pi, exact recovery from noise-free data, errors within the posterior
bounds under noise, a pure translation that does not reveal the CoM along gravity, the consistent
projection, Controller.set_object, and the errors for bad inputs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close, stepped_controller

import bimanual
from bimanual import systems

GRAVITY = np.array([0.0, 0.0, -9.81])


def skew(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def parameters_of(m, c, I_c):
    """(m, m c, entries of I_c + m (|c|^2 1 - c c^T)) in Pinocchio's order."""
    I = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([m, *(m * c), I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def newton_euler(m, c, I_c, s, g=GRAVITY):
    """Wrench applied on the body besides gravity, at the reference origin, reference axes."""
    R = s["R"]
    r = R @ c
    Iw = R @ I_c @ R.T
    a_c = s["a_lin"] + np.cross(s["alpha"], r) + np.cross(s["omega"], np.cross(s["omega"], r))
    f = m * (a_c - g)
    n = Iw @ s["alpha"] + np.cross(s["omega"], Iw @ s["omega"]) + np.cross(r, f)
    return np.concatenate([R.T @ f, R.T @ n])


def true_body():
    m = 2.5
    Q = pin.exp3(np.array([0.3, -0.2, 0.5]))
    I_c = Q @ np.diag([0.03, 0.045, 0.055]) @ Q.T
    return m, np.array([0.05, -0.03, 0.08]), I_c


def prior_object():
    o = bimanual.ObjectModel()
    o.mass = 2.0
    o.inertia = 0.02 * np.eye(3)
    Ta, Tb = np.eye(4), np.eye(4)
    Ta[:3, 3] = [0, 0.2, 0]
    Tb[:3, 3] = [0, -0.2, 0]
    Tb[:3, :3] = pin.exp3(np.array([np.pi, 0, 0]))
    o.grasp_a, o.grasp_b = Ta, Tb
    return o


def exciting_motion(t):
    """Rotations about z then x (R = Rz Rx) and translations along x, y, z, derivatives exact."""
    t1, t1d, t1dd = 0.9 * np.sin(1.3 * t), 1.17 * np.cos(1.3 * t), -1.521 * np.sin(1.3 * t)
    t2, t2d, t2dd = (0.7 * np.sin(0.8 * t + 0.4), 0.56 * np.cos(0.8 * t + 0.4),
                     -0.448 * np.sin(0.8 * t + 0.4))
    u1, u2 = np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    R1 = pin.exp3(t1 * u1)
    axis2 = R1 @ u2
    w1 = t1d * u1
    A, f, ph = np.array([0.2, 0.15, 0.1]), np.array([0.9, 1.7, 2.1]), np.array([0.0, 1.0, 0.3])
    return {
        "R": R1 @ pin.exp3(t2 * u2),
        "p": A * np.sin(f * t + ph),
        "v_lin": A * f * np.cos(f * t + ph),
        "omega": w1 + t2d * axis2,
        "a_lin": -A * f**2 * np.sin(f * t + ph),
        "alpha": t1dd * u1 + t2dd * axis2 + np.cross(w1, t2d * axis2),
    }


def pure_translation(t):
    """No rotation; vertical oscillation and constant horizontal velocity: a - g along z."""
    z = np.zeros(3)
    return {"R": pin.exp3(np.array([0, 0, 0.3])), "p": np.array([0.3 * t, -0.1 * t, 0.1 * np.sin(2 * t)]),
            "v_lin": np.array([0.3, -0.1, 0.2 * np.cos(2 * t)]), "omega": z,
            "a_lin": np.array([0, 0, -0.4 * np.sin(2 * t)]), "alpha": z}


def regressor(s):
    return bimanual.object_regressor(s["R"], s["v_lin"], s["omega"], s["a_lin"], s["alpha"], GRAVITY)


def feed(ident, motion, n, dt, rng=None, sf=0.0, sm=0.0):
    m, c, I_c = true_body()
    for i in range(n):
        s = motion(i * dt)
        w = newton_euler(m, c, I_c, s)
        if rng is not None:
            w = w + np.concatenate([sf * rng.standard_normal(3), sm * rng.standard_normal(3)])
        ident.update(regressor(s), w)


WEAK = dict(prior_mass_std=1e6, prior_com_std=1e6, prior_inertia_std=1e6)


def test_regressor_is_newton_euler():
    rng = np.random.default_rng(5)
    for _ in range(30):
        m = rng.uniform(0.5, 3.0)
        c = 0.2 * rng.uniform(-1, 1, 3)
        Q = pin.exp3(rng.standard_normal(3))
        I_c = Q @ np.diag(rng.uniform(0.02, 0.04, 3)) @ Q.T
        s = {"R": pin.exp3(rng.standard_normal(3)), "v_lin": rng.standard_normal(3),
             "omega": rng.standard_normal(3), "a_lin": rng.standard_normal(3),
             "alpha": rng.standard_normal(3)}
        Y = regressor(s)  # (6, 10)
        w = newton_euler(m, c, I_c, s)
        assert_close(Y @ parameters_of(m, c, I_c), w, 1e-12 * (1 + np.abs(w).max()), "Y pi")


def test_parameters_from_object_is_pinocchio_order():
    m, c, I_c = true_body()
    obj = prior_object()
    obj.mass, obj.inertia = m, I_c
    T = np.eye(4)
    T[:3, 3] = -c  # the reference origin at -c in the CoM frame: the CoM at +c in it
    pi = bimanual.parameters_from_object(obj, T)
    assert_close(pi, pin.Inertia(m, c, I_c).toDynamicParameters(), 1e-15, "pi vs pinocchio")
    assert_close(pi, parameters_of(m, c, I_c), 1e-15, "pi vs definition")
    back = bimanual.object_from_parameters(pi, prior_object())
    assert back.mass == m
    assert_close(back.inertia, I_c, 1e-15, "inertia about the CoM")
    assert_close(back.grasp_a[:3, 3], prior_object().grasp_a[:3, 3] - c, 1e-15, "grasp_a moved")
    assert bimanual.inertial_parameter_names()[0] == "mass"


def test_controller_forces_equal_y_pi_of_its_object(baxter):
    """The virtual force sensor of a step (eqs. (12), (2)) against the regressor: the hands'
    wrench on the object equals Y pi of the controller's object moving with a_des."""
    ctrl, q, v = stepped_controller(baxter, seed=4)
    obj = baxter.object
    motion = bimanual.ObjectMotion(baxter, np.linalg.inv(obj.grasp_a)).compute(q, v, ctrl.a_des)
    Ta, Tb = baxter.hand_poses(q)
    w = bimanual.object_wrench_on_object(ctrl.lambda_a, ctrl.lambda_b, Ta[:3, 3], Tb[:3, 3],
                                         motion["R"], motion["p"])
    Y = bimanual.object_regressor(motion["R"], motion["v_lin"], motion["omega"], motion["a_lin"],
                                  motion["alpha"], baxter.gravity)
    Ypi = Y @ bimanual.parameters_from_object(obj)
    assert_close(w, Ypi, 1e-9 * (1 + np.abs(Ypi).max()), "hands' wrench vs Y pi")


def test_noise_free_exact_recovery():
    ident = bimanual.ObjectIdentifier(prior_object(), **WEAK)
    feed(ident, exciting_motion, 400, 0.05)
    truth = parameters_of(*true_body())
    assert_close(ident.estimate, truth, 0.0, "estimate", rtol=1e-9)
    assert all(ident.identified.values()), ident.identified
    assert ident.samples == 400
    model = ident.object_model()
    assert_close(model.inertia, true_body()[2], 1e-9, "inertia about the CoM")
    assert model.mass == pytest.approx(2.5, rel=1e-9)


def test_noise_within_three_posterior_std():
    """w = Y pi + N(0, sigma^2) with the identifier told sigma: e_i / std_i ~ N(0, 1). Bound over
    10 seeds x 10 parameters: every |e_i| < 4 std_i, at most 1 of the 100 beyond 3 std_i
    (expected 0.27)."""
    truth = parameters_of(*true_body())
    sf, sm = 0.5, 0.05
    beyond = 0
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        ident = bimanual.ObjectIdentifier(prior_object(), force_noise=sf, moment_noise=sm, **WEAK)
        feed(ident, exciting_motion, 300, 0.05, rng, sf, sm)
        z = np.abs(ident.estimate - truth) / ident.std
        assert np.all(z < 4.0), (seed, z)
        beyond += int(np.sum(z > 3.0))
        assert_close(ident.std, np.sqrt(np.diag(ident.covariance)), 0.0, "std")
    assert beyond <= 1


def test_pure_translation_does_not_reveal_com_along_gravity():
    ident = bimanual.ObjectIdentifier(prior_object())
    feed(ident, pure_translation, 400, 0.02)
    ok = ident.identified
    assert ok["mass"] and ok["com_x"] and ok["com_y"], ok
    assert not ok["com_z"], ok
    assert not any(ok[k] for k in ok if k.startswith("inertia")), ok
    eig = ident.information_eigenvalues
    assert np.sum(eig < 1e-12 * eig.max()) == 7  # m c_z and the six inertia entries
    model = ident.object_model()
    shift = prior_object().grasp_a[:3, 3] - model.grasp_a[:3, 3]  # the identified CoM c
    m, c, _ = true_body()
    # Noise-free data; what remains is the prior's pull, |m0 - m| Lambda0 / Lambda ~ 0.5 / 38400.
    assert model.mass == pytest.approx(m, abs=1e-4)
    assert_close(shift[:2], c[:2], 1e-5, "horizontal CoM")
    assert shift[2] == 0.0  # the prior's CoM height


def test_projection_consistent_and_identity_on_consistent():
    good = parameters_of(*true_body())
    assert bimanual.is_consistent(good)
    assert np.array_equal(bimanual.consistent_parameters(good), good)
    bad = parameters_of(2.0, np.zeros(3), np.diag([0.01, 0.01, 0.05]))  # I3 > I1 + I2
    assert not bimanual.is_consistent(bad)
    fixed = bimanual.consistent_parameters(bad)
    assert np.linalg.eigvalsh(bimanual.pseudo_inertia(fixed)).min() >= 1e-9 - 1e-14
    bimanual.object_from_parameters(fixed, prior_object())  # a physical body
    with pytest.raises(bimanual.InvalidArgumentError, match="parameters"):
        bimanual.object_from_parameters(bad, prior_object())


def test_set_object_equals_fresh_controller(baxter):
    B = baxter.object
    B.mass = 1.4 * B.mass
    B.inertia = np.diag([0.03, 0.05, 0.06])
    c = np.array([0.03, -0.02, 0.05])
    Ta, Tb = B.grasp_a, B.grasp_b
    Ta[:3, 3] -= c
    Tb[:3, 3] -= c
    B.grasp_a, B.grasp_b = Ta, Tb
    sB = systems.copy_system(baxter)
    sB.object = B
    changed, q, v = stepped_controller(baxter, seed=2)  # one step with the old object
    fresh = bimanual.Controller(sB)
    changed.set_object(B)
    rng = np.random.default_rng(9)
    changed.compute_terms(q, v)
    pose = changed.terms()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = pose["R_o"], pose["p_o"] + 0.01
    ref = (T, 0.1 * rng.standard_normal(6), 0.1 * rng.standard_normal(6))
    changed.step(q, v, *ref)
    fresh.step(q, v, *ref)
    assert_close(changed.tau, fresh.tau, 1e-12 * (1 + np.abs(fresh.tau).max()), "tau")
    assert_close(changed.lambda_c, fresh.lambda_c, 1e-12 * (1 + np.abs(fresh.lambda_c).max()),
                 "lambda")
    assert changed.system.object.mass == B.mass


def test_identified_model_into_controller(baxter):
    """The identifier's model goes into a running controller: prior = the controller's object."""
    ctrl, q, v = stepped_controller(baxter, seed=1)
    ident = bimanual.ObjectIdentifier(baxter.object)
    feed(ident, exciting_motion, 50, 0.05)
    ctrl.set_object(ident.object_model())
    ctrl.compute_terms(q, v)
    assert np.all(np.isfinite(ctrl.terms()["M_hat"]))


def test_bad_inputs_named(baxter):
    prior = prior_object()
    Err = bimanual.InvalidArgumentError
    with pytest.raises(Err, match=r"forgetting: expected a number in \(0, 1\], got 0"):
        bimanual.ObjectIdentifier(prior, forgetting=0.0)
    with pytest.raises(Err, match="forgetting"):
        bimanual.ObjectIdentifier(prior, forgetting=1.5)
    with pytest.raises(Err, match="force_noise"):
        bimanual.ObjectIdentifier(prior, force_noise=-1.0)
    with pytest.raises(Err, match="moment_noise"):
        bimanual.ObjectIdentifier(prior, moment_noise=float("nan"))
    with pytest.raises(Err, match="identified_ratio"):
        bimanual.ObjectIdentifier(prior, identified_ratio=2.0)
    with pytest.raises(bimanual.ArgumentTypeError, match="forgetting"):
        bimanual.ObjectIdentifier(prior, forgetting="one")
    with pytest.raises(Err, match="prior"):
        bimanual.ObjectIdentifier(None)
    ident = bimanual.ObjectIdentifier(prior)
    with pytest.raises(Err, match="Y: expected a 6x10"):
        ident.update(np.zeros((6, 9)), np.zeros(6))
    with pytest.raises(Err, match="w: expected"):
        ident.update(np.zeros((6, 10)), np.zeros(5))
    Y = np.ones((6, 10))
    Y[1, 2] = np.nan
    with pytest.raises(Err, match=r"Y: expected finite values, got nan at index \(1, 2\)"):
        ident.update(Y, np.zeros(6))
    assert not ident.try_update(Y, np.zeros(6))
    assert ident.last_report.what == "Y"
    assert ident.samples == 0
    with pytest.raises(Err, match="R: expected a rotation matrix"):
        bimanual.object_regressor(2 * np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3),
                                  np.zeros(3), GRAVITY)
    with pytest.raises(Err, match="alpha"):
        bimanual.object_regressor(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2),
                                  GRAVITY)
    with pytest.raises(Err, match="lambda_a: expected a vector of size 6"):
        bimanual.object_wrench_on_object(np.zeros(5), np.zeros(6), np.zeros(3), np.zeros(3),
                                         np.eye(3), np.zeros(3))
    with pytest.raises(Err, match="system: the object's identification needs a spatial"):
        bimanual.ObjectMotion(bimanual.paper_planar_system(), np.eye(4))
    with pytest.raises(Err, match="reference_in_grasp_a"):
        bimanual.ObjectMotion(baxter, np.zeros((4, 4)))
    motion = bimanual.ObjectMotion(baxter, np.eye(4))
    with pytest.raises(Err, match="q: expected a vector of size"):
        motion.compute(np.zeros(3), np.zeros(baxter.nv), np.zeros(baxter.nv))
    ctrl = bimanual.Controller(baxter)
    with pytest.raises(Err, match="object"):
        ctrl.set_object(None)
    bad = baxter.object
    bad.mass = -1.0
    with pytest.raises(Err, match="object.mass"):
        ctrl.set_object(bad)
    with pytest.raises(Err, match="parameters"):
        bimanual.consistent_parameters(np.zeros(9))
