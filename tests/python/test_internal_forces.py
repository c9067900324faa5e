"""Internal-force (virtual-linkage) coordinates, the affine family tau(z), lambda(z) and the
squeeze setpoint (include/bimanual/internal_forces.hpp), checked against their defining
equations: the object does not feel V z, Z V = I, every member of the family satisfies the arms'
dynamics with the same a_des, the cost's gradient vanishes at z*, the setpoint holds exactly and
the free coordinates stay optimal."""

import numpy as np
import pytest
from conftest import COSTS, make_system, random_spd, stepped_controller

import bimanual
from bimanual import CostKind, Route, TaskSpace


def arm_residual(ctrl, tau, lam, a):
    """M a + h - S^T tau - J^T lambda: eq. (1) with lambda the object's force on the hands."""
    t = ctrl.terms()
    S = ctrl.system.actuation
    return t["M"] @ a + t["h"] - S.T @ tau - t["J"].T @ lam


@pytest.mark.parametrize("route", [Route.STRUCTURED, Route.PAPER])
@pytest.mark.parametrize("cost", COSTS, ids=["torque", "contact_force"])
@pytest.mark.parametrize("name", ["paper", "baxter"])
def test_family_defining_equations(name, cost, route):
    system = make_system(name)
    ctrl, q, v = stepped_controller(system, cost=cost, route=route, seed=4)
    f = ctrl.force_family()
    k = system.k
    G_o = ctrl.terms()["G_o"]
    scale = max(1.0, np.abs(ctrl.lambda_c).max())
    # the object does not feel the internal forces, and z are coordinates on them
    np.testing.assert_allclose(G_o.T @ f["V"], 0, atol=1e-12 * np.abs(f["V"]).max())
    np.testing.assert_allclose(f["Z"] @ f["V"], np.eye(k), atol=1e-12)
    np.testing.assert_allclose(f["z"], f["Z"] @ ctrl.lambda_c, atol=1e-12 * scale)
    np.testing.assert_allclose(ctrl.internal_forces, f["z"], atol=0)
    np.testing.assert_allclose(f["lambda_0"] + f["V"] @ f["z"], ctrl.lambda_c, atol=1e-12 * scale)
    tscale = max(1.0, np.abs(ctrl.tau).max())
    np.testing.assert_allclose(f["tau_0"] + f["T"] @ f["z"], ctrl.tau, atol=1e-12 * tscale)
    # every member realises the same a_des with the arms' own dynamics (eq. 1)
    assert np.abs(arm_residual(ctrl, ctrl.tau, ctrl.lambda_c, ctrl.a_des)).max() < 1e-9 * tscale
    rng = np.random.default_rng(1)
    for _ in range(3):
        z = f["z"] + 10.0 * rng.standard_normal(k)
        tau, lam = f["tau_0"] + f["T"] @ z, f["lambda_0"] + f["V"] @ z
        res = arm_residual(ctrl, tau, lam, ctrl.a_des)
        assert np.abs(res).max() < 1e-9 * max(tscale, np.abs(tau).max()), res
    # z* is the optimum over the family: the cost's gradient in z vanishes there
    if cost == CostKind.TORQUE:
        grad = f["T"].T @ ctrl.tau  # W_tau = I, b_tau = 0
    else:
        grad = f["V"].T @ ctrl.lambda_c  # W_lambda = I
    assert np.abs(grad).max() < 1e-9 * max(tscale, scale), grad
    np.testing.assert_allclose(f["H"], f["H"].T, atol=1e-12 * np.abs(f["H"]).max())
    assert np.linalg.eigvalsh(f["H"]).min() > 0


def test_pure_squeeze_reads_as_squeeze():
    """Hands pressing the box along the line between the grasp points with s newtons each:
    z = (s, 0, 0, 0, 0, 0); the same wrench in the plane: (s, 0, 0)."""
    for system in (make_system("baxter"), make_system("paper")):
        ctrl, q, v = stepped_controller(system)
        f = ctrl.force_family()
        t = ctrl.terms()
        frame = ctrl.internal_force_frame
        e = t["R_o"] @ frame["e"]
        k, s = system.k, 7.5
        lam = np.zeros(2 * k)
        if k == 6:
            lam[0:3], lam[6:9] = -s * e, s * e  # object on hand a pushes it back along -e
        else:
            lam[0:2], lam[3:5] = -s * e[:2], s * e[:2]
        z = f["Z"] @ lam
        np.testing.assert_allclose(z, np.eye(k)[0] * s, atol=1e-12)
        np.testing.assert_allclose(t["G_o"].T @ lam, 0, atol=1e-12)  # indeed internal


def test_coordinates_do_not_depend_on_the_com():
    """Same hands and grasp points, the CoM moved inside the object: the same Z and V."""
    system = make_system("baxter")
    ctrl, q, v = stepped_controller(system)
    obj = system.object
    shifted = bimanual.ObjectModel()
    shifted.mass, shifted.inertia = obj.mass, obj.inertia
    offset = np.array([0.03, -0.02, 0.05])  # the CoM moves by -offset in the grasp frames' terms
    ga, gb = obj.grasp_a.copy(), obj.grasp_b.copy()
    ga[:3, 3] += offset
    gb[:3, 3] += offset
    shifted.grasp_a, shifted.grasp_b = ga, gb
    other_system = bimanual.baxter_box_system()
    other_system.object = shifted
    other = bimanual.Controller(other_system)
    other.step(q, v, *reference_at_rest(other, q))
    a, b = ctrl.force_family(), other.force_family()
    np.testing.assert_allclose(a["Z"], b["Z"], atol=1e-12)
    np.testing.assert_allclose(a["V"], b["V"], atol=1e-12)


def reference_at_rest(ctrl, q):
    ctrl.compute_terms(q, np.zeros(ctrl.system.nv))
    t = ctrl.terms()
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
    k = ctrl.system.k
    return pose, np.zeros(k), np.zeros(k)


@pytest.mark.parametrize("cost", COSTS, ids=["torque", "contact_force"])
@pytest.mark.parametrize("name", ["paper", "baxter"])
def test_squeeze_setpoint(name, cost):
    system = make_system(name)
    k = system.k
    free, q, v = stepped_controller(system, cost=cost, seed=2)
    f0 = free.force_family()
    for setpoint in ([20.0], [20.0, -0.5], list(np.linspace(5.0, 1.0, k))):
        held, _, _ = stepped_controller(system, cost=cost, seed=2, squeeze_des=setpoint)
        z = held.internal_forces
        m = len(setpoint)
        np.testing.assert_allclose(z[:m], setpoint, rtol=0, atol=1e-9 * 20)
        # the same a_des and the same family: only z moved
        np.testing.assert_allclose(held.a_des, free.a_des, atol=1e-12)
        tscale = max(1.0, np.abs(held.tau).max())
        np.testing.assert_allclose(f0["tau_0"] + f0["T"] @ z, held.tau, atol=1e-10 * tscale)
        np.testing.assert_allclose(f0["lambda_0"] + f0["V"] @ z, held.lambda_c,
                                   atol=1e-10 * max(1.0, np.abs(held.lambda_c).max()))
        # the free coordinates minimise the cost: H_F. (z - z*) = 0
        H = f0["H"]
        grad_free = (H @ (z - f0["z_opt"]))[m:]
        assert np.all(np.abs(grad_free) <= 1e-9 * np.abs(H).max() * max(1.0, np.abs(z).max()))
        if m == k:
            continue
        # and the cost is no lower anywhere else on the free coordinates
        rng = np.random.default_rng(0)
        for _ in range(5):
            dz = np.zeros(k)
            dz[m:] = rng.standard_normal(k - m)
            cost_of = lambda x: 0.5 * (x - f0["z_opt"]) @ H @ (x - f0["z_opt"])  # noqa: E731
            assert cost_of(z + 1e-3 * dz) >= cost_of(z)


def test_squeeze_setpoint_with_a_weight():
    """A non-identity torque weight: the setpoint still holds and the free coordinates are
    optimal for that weight (the family's H is T^T W T)."""
    system = make_system("baxter")
    W = random_spd(np.random.default_rng(5), system.nu)
    held, q, v = stepped_controller(system, seed=3, W_tau=W, squeeze_des=[15.0])
    f = held.force_family()
    assert abs(held.internal_forces[0] - 15.0) < 1e-9
    np.testing.assert_allclose(f["H"], f["T"].T @ W @ f["T"], rtol=1e-12, atol=1e-9)
    grad = f["T"].T @ W @ held.tau
    assert np.abs(grad[1:]).max() < 1e-8 * max(1.0, np.abs(held.tau).max())


def test_setpoint_errors_name_the_argument():
    system = make_system("paper")
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^squeeze_des: expected at most k = 3"):
        bimanual.Controller(system, squeeze_des=[1.0, 2.0, 3.0, 4.0])
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^squeeze_des"):
        bimanual.Controller(system, squeeze_des=[np.nan])
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^squeeze_des"):
        bimanual.Controller(system, squeeze_des=[])
    with pytest.raises(bimanual.ArgumentTypeError, match=r"^squeeze_des"):
        bimanual.Controller(system, squeeze_des="20")
    ctrl = bimanual.Controller(system)
    with pytest.raises(bimanual.CallOrderError, match="force_family|forceFamily"):
        ctrl.force_family()


def test_names_and_units():
    assert [n for n, _ in bimanual.internal_force_names(TaskSpace.PLANAR)] == [
        "squeeze", "moment_a", "moment_b"]
    names = bimanual.internal_force_names(TaskSpace.SPATIAL)
    assert names[0] == ("squeeze", "N") and all(u == "N m" for _, u in names[1:])
