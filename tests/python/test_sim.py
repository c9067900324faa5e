"""The simulation layer: both plants implement one protocol with the same shapes, report forces in
the controller's frame and sign, and the one closed loop drives them (bimanual.sim)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from bimanual.sim import (
    ControllerSettings,
    ModelFreeSettings,
    PeriodRecord,
    Plant,
    PlantSettings,
    PlantState,
    Setup,
    make_plant,
    run,
    substeps,
)
from bimanual.sim import metrics
from bimanual.sim.kinematics import ClosedChainIk
from bimanual.sim.spatial import box_inertia, orientation_error, planar_pose, pose, pose_error
from bimanual.sim.trajectory import PiecewiseQuintic, SE3Quintic, rigid_offset
from bimanual.systems import BAXTER_LOCKED_JOINTS, example_robot_data_dir
from conftest import assert_close

TRIANGLE = ((0.0, 0.9, 0.0), (-0.5, 0.5, math.pi / 3), (0.5, 0.5, -math.pi / 3))
PLANTS = ("pinocchio", "mujoco")


def planar_setup(plant="pinocchio", **controller) -> Setup:
    system = bimanual.paper_planar_system("paper")
    return Setup(name="planar", system=system, q0=np.asarray(system.reference_configuration),
                 reference=PiecewiseQuintic.closed_loop(TRIANGLE, 4.5), T_o0=planar_pose([0.0, 0.9, 0.0]),
                 controller=ControllerSettings(**controller), plant=PlantSettings(type=plant, step_s=5e-4),
                 horizon_s=0.1)


def baxter_setup(plant="pinocchio", **controller) -> Setup:
    system = bimanual.baxter_box_system(size=(0.2, 0.45, 0.2))
    q0 = np.asarray(system.reference_configuration)
    T_o0 = np.asarray(system.hand_poses(q0)[0]) @ np.linalg.inv(np.asarray(system.object.grasp_a))
    lift = pose(pin.exp3(np.array([0.0, 0.0, 0.3])), T_o0[:3, 3] + [0.0, 0.0, 0.05])
    return Setup(name="baxter", system=system, q0=q0, reference=SE3Quintic(np.array([T_o0, lift]), [1.0]),
                 T_o0=T_o0, controller=ControllerSettings(**controller),
                 plant=PlantSettings(type=plant, step_s=5e-4), horizon_s=0.1,
                 urdf=example_robot_data_dir() / "baxter_description" / "urdf" / "baxter.urdf",
                 q_locked={j: 0.0 for j in BAXTER_LOCKED_JOINTS}, object_size=(0.2, 0.45, 0.2))


SETUPS = {"planar": planar_setup, "baxter": baxter_setup}


# --- the protocol --------------------------------------------------------------------------------
@pytest.mark.parametrize("plant_type", PLANTS)
@pytest.mark.parametrize("which", SETUPS)
def test_both_plants_implement_the_protocol_with_the_same_shapes(which, plant_type):
    setup = SETUPS[which](plant_type)
    plant = make_plant(setup)
    assert isinstance(plant, Plant) and plant.name == plant_type
    system, k = setup.system, setup.k
    s = plant.state()
    assert isinstance(s, PlantState) and s.t == 0.0
    assert s.q.shape == (system.nq,) and s.v.shape == (system.nv,) and s.T_o.shape == (4, 4)
    assert_close(s.q, setup.q0, 0.0, "reset to q0")
    assert_close(s.T_o, setup.T_o0, 1e-9, "object where grasp a puts it")
    tau = np.zeros(system.nu)
    n = substeps(setup.controller.rate_hz, plant.step_s)
    rec = plant.hold(tau, n)
    assert isinstance(rec, PeriodRecord)
    for name in ("lambda_after", "lambda_end"):
        assert getattr(rec, name).shape == (len(plant.contact_names), k), name
    for name in ("a_after", "a_end", "a_mean"):
        assert getattr(rec, name).shape == (system.nv,), name
    assert math.isfinite(rec.closure_position) and math.isfinite(rec.closure_orientation)
    assert plant.state().t == pytest.approx(n * plant.step_s)
    # a_mean is what encoders would give over the period
    assert_close(rec.a_mean, (plant.state().v - s.v) / (n * plant.step_s), 1e-9, "a_mean")


@pytest.mark.parametrize("plant_type", PLANTS)
@pytest.mark.parametrize("which", SETUPS)
def test_a_static_hold_carries_the_weight_in_the_controllers_sign(which, plant_type):
    """With the controller's holding torque the object stays put, and the forces of the object ON
    the hands add up to its weight: the plant reports the controller's frame and sign."""
    setup = SETUPS[which](plant_type)
    plant = make_plant(setup)
    ctrl = bimanual.Controller(setup.system)
    s = plant.state()
    k = setup.k
    hold = s.T_o if k == 6 else np.array([0.0, 0.9, 0.0])
    tau = ctrl.step(s.q, s.v, hold, np.zeros(k), np.zeros(k))
    rec = plant.hold(tau, 10)
    weight = setup.system.object.mass * np.asarray(setup.system.gravity)  # (3) [N]
    f = rec.lambda_after[:, :2] if k == 3 else rec.lambda_after[:, :3]
    tol = 1e-8 if plant_type == "pinocchio" else 0.05 * np.linalg.norm(weight)  # soft welds load up
    assert_close(f.sum(axis=0), weight[: f.shape[1]], tol, "sum of the forces on the hands")
    if plant_type == "pinocchio":
        assert_close(rec.lambda_after.reshape(-1), ctrl.lambda_c, 1e-8, "plant vs controller")
        assert_close(rec.a_after, np.zeros(setup.system.nv), 1e-8, "acceleration of a static hold")


def test_divergence_is_reported_not_returned():
    with pytest.raises(bimanual.sim.SimulationDiverged, match="pinocchio plant diverged"):
        run(planar_setup(kp=1e12, kd=1e6), horizon_s=0.5)


def test_mujoco_divergence_is_reported_not_reset():
    """An underdamped weld at a coarse step blows up; MuJoCo would reset itself silently and the
    run would end with a normal-looking report."""
    from dataclasses import replace

    setup = baxter_setup("mujoco")
    setup.plant = replace(setup.plant, step_s=1e-3,
                          mujoco=replace(setup.plant.mujoco, weld_solref=(0.002, 0.1)))
    with pytest.raises(bimanual.sim.SimulationDiverged, match="mjWARN_BAD"):
        run(setup, horizon_s=1.0)


def test_progress_reports_every_plant_step_and_the_delay_must_fit():
    from bimanual.sim import plant_steps

    setup = planar_setup(rate_hz=125.0)
    steps = []
    run(setup, horizon_s=0.1, progress=steps.append)
    assert sum(steps) == plant_steps(setup, 0.1) == round(0.1 * 125) * 16
    mf = planar_setup(type="model_free", model_free=ModelFreeSettings(delay_steps=20))
    with pytest.raises(bimanual.InvalidArgumentError, match="delay_steps"):
        run(mf, horizon_s=0.1)


def test_a_step_that_does_not_divide_the_period_is_an_error():
    setup = planar_setup()
    from dataclasses import replace

    setup.plant = replace(setup.plant, step_s=3e-4)
    with pytest.raises(bimanual.InvalidArgumentError, match="step_s"):
        run(setup)
    with pytest.raises(bimanual.InvalidArgumentError, match="horizon_s"):
        run(planar_setup(), horizon_s=0.0)


# --- the loop ------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", SETUPS)
def test_full_model_force_is_the_pinocchio_plants(which):
    """Two routes to one force: eqs. (12), (2) against Pinocchio's constrained dynamics, and the
    split (16) of the plant's force against the controller's."""
    log = run(SETUPS[which]("pinocchio", rate_hz=200.0))
    r = metrics.run_summary(log)
    assert r["force_prediction_relative_error_force"] < 1e-6, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] < 1e-6
    assert_close(r["true_squeeze_force_rms"], r["squeeze_force_rms"], 1e-6, "squeeze RMS")
    assert log.lambda_hat.shape == (len(log.t), 2, log.k)
    assert np.all(np.isfinite(log.lambda_end)) and np.all(np.isfinite(log.G))
    # G_o^T lambda_s = 0: the squeeze part produces no net wrench
    G_o = log.G.reshape(len(log.t), -1, log.k)
    net = np.einsum("nij,ni->nj", G_o, log.lambda_s_hat.reshape(len(log.t), -1))
    assert np.max(np.abs(net)) < 1e-9


@pytest.mark.parametrize("which", SETUPS)
def test_model_free_controller_runs_in_the_same_loop(which):
    setup = SETUPS[which]("pinocchio", type="model_free", model_free=ModelFreeSettings(delay_steps=2))
    log = run(setup)
    assert np.count_nonzero(~log.valid) == 2, "the first L steps have no delayed estimate"
    assert np.max(np.abs(log.pose_error[:, :2])) < 1e-2
    assert np.all(np.isfinite(log.lambda_s_hat))


def test_mujoco_weld_forces_agree_once_loaded():
    log = run(baxter_setup("mujoco"), horizon_s=0.3)
    r = metrics.run_summary(log)
    assert r["settled"]["force_prediction_relative_error_force"] < 3e-4, r["settled"]
    assert r["closure_error_max"] < 1e-6


# --- references, poses, inverse kinematics -------------------------------------------------------
def _finite_differences(f, times, h=1e-6, tol_v=1e-6, tol_a=1e-5):
    for t in times:
        x, v, a = f(t)
        xp, vp, _ = f(t + h)
        xm, vm, _ = f(t - h)
        if np.shape(x) == (4, 4):  # spatial: the velocity of the pose on SE(3), world-aligned
            dp = (xp[:3, 3] - xm[:3, 3]) / (2 * h)
            dw = pin.log3(xp[:3, :3] @ xm[:3, :3].T) / (2 * h)
            assert_close(v, np.concatenate([dp, dw]), tol_v, f"v at {t}")
        else:
            assert_close(v, (xp - xm) / (2 * h), tol_v, f"v at {t}")
        assert_close(a, (vp - vm) / (2 * h), tol_a, f"vdot at {t}")


def test_planar_reference_rests_at_the_corners_and_differentiates():
    ref = PiecewiseQuintic.closed_loop(TRIANGLE, 4.5)
    for i, t in enumerate((0.0, 1.5, 3.0, 4.5)):
        z, v, a = ref.sample(t)
        assert_close(z, np.array(TRIANGLE[i % 3]), 1e-12, f"corner {i}")
        assert_close(v, np.zeros(3), 1e-12, f"velocity at corner {i}")
    _finite_differences(ref.sample, (0.3, 1.1, 2.2, 3.7))
    offset = planar_pose([0.1, -0.08, 0.2])
    _finite_differences(lambda t: rigid_offset(*ref.sample(t), offset), (0.4, 2.0, 3.3))


def test_se3_reference_and_its_rigid_offset_differentiate():
    T0 = pose(np.eye(3), [0.5, 0.0, 0.2])
    T1 = pose(pin.exp3(np.array([0.2, -0.4, 0.6])), [0.5, 0.1, 0.3])
    ref = SE3Quintic(np.array([T0, T1, T0]), [1.0, 1.5])
    assert_close(ref.sample(1.0)[0], T1, 1e-12, "passes the pose")
    _finite_differences(ref.sample, (0.3, 0.7, 1.6, 2.2))
    offset = pose(pin.exp3(np.array([0.1, 0.0, -0.3])), [0.05, -0.1, 0.02])
    _finite_differences(lambda t: rigid_offset(*ref.sample(t), offset), (0.3, 1.6))
    # the planar and the spatial formulas agree on a planar motion
    zref = PiecewiseQuintic.closed_loop(TRIANGLE, 4.5)
    z, v, a = zref.sample(0.8)
    off = planar_pose([0.1, -0.08, 0.2])
    z2, v2, a2 = rigid_offset(z, v, a, off)
    rows = [0, 1, 5]
    spatial = lambda x: np.array([x[0], x[1], 0.0, 0.0, 0.0, x[2]])  # noqa: E731
    T2, V2, A2 = rigid_offset(planar_pose(z), spatial(v), spatial(a), off)
    assert_close(planar_pose(z2), T2, 1e-12, "pose")
    assert_close(v2, V2[rows], 1e-12, "velocity")
    assert_close(a2, A2[rows], 1e-12, "acceleration")


def test_orientation_error_of_a_known_rotation():
    R = pin.exp3(np.random.default_rng(0).standard_normal(3))
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    R_des = pin.exp3(0.7 * axis) @ R  # 0.7 rad about a world axis
    assert_close(orientation_error(R_des, R), 0.7 * axis, 1e-12, "log3(R_des R^T)")
    e = pose_error(planar_pose([0.0, 0.0, 3.1]), planar_pose([0.0, 0.0, -3.1]), planar=True)
    assert_close(e, [0.0, 0.0, 6.2 - 2 * math.pi], 1e-12, "wrapped angle")


def test_box_inertia_is_pinocchios_and_the_textbook_formula():
    m, (x, y, z) = 2.0, (0.3, 0.2, 0.1)
    assert_close(box_inertia(m, (x, y, z)), m / 12 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y]),
                 1e-15, "box inertia")


@pytest.mark.parametrize("which", SETUPS)
def test_closed_chain_ik_reaches_and_closes(which):
    setup = SETUPS[which]()
    ik = ClosedChainIk(setup.system)
    rng = np.random.default_rng(1)
    q = setup.q0 + 0.02 * rng.standard_normal(setup.system.nq)
    closed = ik.solve(q)  # closure only
    assert max(closed.position_error, closed.orientation_error) < 1e-12
    target = setup.reference.sample(setup.reference.duration)[0]
    T = planar_pose(target) if setup.k == 3 else target
    r = ik.solve(setup.q0, T, tol=1e-10, max_iter=300, damping=1e-6, step_limit=0.2)
    assert r.position_error < 1e-9 and r.orientation_error < 1e-9, r
