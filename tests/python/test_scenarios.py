"""`bimanual simulate SCENARIO.toml`: scenario files, SE(3) references, both plants, outputs.

Tolerances of the MuJoCo tests come from the agreement study of the report (solimp d = 0.9999,
solref 2 ms, step 0.5 ms). max|f_hat - f| / max|f| over the 0.5 s short horizon, which starts
with unloaded welds: baxter_box 0.0297 (forces) / 0.0109 (moments), centauro_box 0.0207 / 0.0117;
from t = 0.2 s, once the welds have loaded: 5.4e-5 / 2.0e-5 and 3.0e-5 / 1.6e-5 (the 2 s study
gives 7.3e-5 / 2.8e-5). The tests allow about twice the whole-run and five times the settled
measurements. With solimp d = 0.99 (MuJoCo's default impedance) the whole-run error is ~100 %:
the squeeze force loads only as the welds are violated.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from bimanual import experiments, scenario, simulate
from bimanual.se3_trajectory import SE3Quintic, orientation_error, pose
from conftest import assert_close

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SPATIAL = ("baxter_box", "centauro_box")
SHORT_S = 0.5  # [s]

MUJOCO_FORCE_TOL = 0.06  # measured 0.0297 (baxter), 0.0207 (centauro), whole short run
MUJOCO_MOMENT_TOL = 0.025  # measured 0.0109, 0.0117
MUJOCO_SETTLED_TOL = 3e-4  # measured <= 7.3e-5 (forces), <= 2.8e-5 (moments), t >= 0.2 s
PINOCCHIO_TOL = 1e-6  # the bound; measured 2e-10 (baxter), 4e-10 (centauro)

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module", params=SPATIAL)
def built(request):
    return scenario.build(scenario.load(SCENARIOS / f"{request.param}.toml"))


# --- SO(3), SE(3) references -------------------------------------------------------------------
def test_orientation_error_of_a_known_rotation():
    rng = np.random.default_rng(0)
    R = pin.exp3(rng.standard_normal(3))
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    angle = 0.7  # [rad]
    R_des = pin.exp3(angle * axis) @ R  # a rotation of 0.7 rad about a world axis
    assert_close(orientation_error(R_des, R), angle * axis, 1e-12, "log3(R_des R^T)")
    assert abs(np.linalg.norm(orientation_error(R_des, R)) - angle) < 1e-12
    # a naive difference of Euler angles is not this error: it would not be 0.7 rad here
    assert_close(orientation_error(R, R), np.zeros(3), 1e-15, "no error")


def test_se3_quintic_passes_the_poses_and_its_derivatives_are_consistent():
    P = np.array([pose(np.eye(3), [0.5, 0.0, 0.2]),
                  pose(pin.exp3(np.array([0.0, 0.0, 0.6])), [0.5, 0.1, 0.3]),
                  pose(pin.exp3(np.array([0.4, 0.0, 0.6])), [0.4, 0.1, 0.3])])
    ref = SE3Quintic(P, [1.0, 1.5])
    for t, T in ((0.0, P[0]), (1.0, P[1]), (2.5, P[2])):
        assert_close(ref.sample(t)[0], T, 1e-12, f"pose at t = {t}")
    for t in (0.0, 1.0, 2.5):
        assert_close(ref.sample(t)[1], np.zeros(6), 1e-12, f"rest at t = {t}")
    h = 1e-6
    for t in (0.3, 1.2, 2.0):
        Tp, Tm = ref.sample(t + h)[0], ref.sample(t - h)[0]
        T, v, a = ref.sample(t)
        lin = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        ang = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)  # world angular velocity
        assert_close(v, np.concatenate([lin, ang]), 1e-6, f"velocity at t = {t}")
        vp, vm = ref.sample(t + h)[1], ref.sample(t - h)[1]
        assert_close(a, (vp - vm) / (2 * h), 1e-5, f"acceleration at t = {t}")


# --- scenario files and their errors -----------------------------------------------------------
def _write(tmp_path, text, name="bad.toml"):
    base = (SCENARIOS / "baxter_box.toml").read_text()
    path = tmp_path / name
    path.write_text(text(base) if callable(text) else text)
    return path


def test_unknown_frame_lists_the_frames(tmp_path):
    path = _write(tmp_path, lambda b: b.replace('frame_a = "right_gripper"', 'frame_a = "right_hand_x"'))
    with pytest.raises(scenario.ScenarioError,
                       match=re.escape(str(path)) + r": \[robot\] frame_a: unknown frame 'right_hand_x'; "
                             r"the model's frames are: .*left_gripper"):
        scenario.build(scenario.load(path))


def test_inertia_not_positive_definite(tmp_path):
    path = _write(tmp_path, lambda b: b.replace(
        "size = [0.2, 0.45, 0.2]", "inertia = [[0.1, 0, 0], [0, -0.01, 0], [0, 0, 0.1]]"))
    with pytest.raises(scenario.ScenarioError,
                       match=r"bad\.toml: \[object\] inertia: expected a positive definite matrix, "
                             r"smallest eigenvalue -0\.01"):
        scenario.load(path)


def test_waypoint_out_of_reach_is_named(tmp_path):
    path = _write(tmp_path, lambda b: b.replace("position = [-0.10, 0.08, 0.15]\n",
                                                "position = [1.5, 0.08, 0.15]\n", 1))
    with pytest.raises(scenario.ScenarioError,
                       match=r"bad\.toml: \[trajectory\] waypoints\[1\]: outside the robot's reach"):
        scenario.build(scenario.load(path))


@pytest.mark.parametrize("edit, pattern", [
    (lambda b: b.replace('cost = "torque"', 'cost = "energy"'),
     r"\[controller\] cost: expected one of \['torque', 'contact_force'\], got 'energy'"),
    (lambda b: b.replace("mass = 2.0", "mass = -1.0"),
     r"\[object\] mass: expected a positive number, got -1\.0"),
    (lambda b: b.replace("rate_hz = 200.0", "rate_hz = 200.0\ngain = 3"),
     r"\[controller\] gain: unknown key; expected one of"),
    (lambda b: b.replace('type = "pinocchio"', 'type = "bullet"'),
     r"\[plant\] type: expected one of \['pinocchio', 'mujoco'\], got 'bullet'"),
    (lambda b: b.replace("right_s0 = 0.55\n", ""),
     r"\[robot\.initial_configuration\]: expected one angle for each free joint .* missing \['right_s0'\]"),
    (lambda b: b.replace("weld_solref = [0.002, 1.0]", "weld_solref = [0.002]"),
     r"\[plant\] weld_solref: expected a list of 2 positive numbers, got \[0\.002\]"),
    (lambda b: b.replace("step_s = 5e-4", "step_s = 3e-3"),
     r"\[plant\] step_s: expected a step that divides the control period"),
    (lambda b: b.replace('urdf = "example-robot-data:baxter_description/urdf/baxter.urdf"',
                         'urdf = "nowhere/robot.urdf"'),
     r"\[robot\] urdf: expected a URDF file, .*nowhere/robot\.urdf does not exist"),
    (lambda b: b + "\n[extra]\nx = 1\n", r"bad\.toml: extra: unknown key"),
    (lambda b: b.replace("[run]", "[run"), r"bad\.toml: not valid TOML"),
])
def test_config_errors_name_file_key_and_expectation(tmp_path, edit, pattern):
    path = _write(tmp_path, edit)
    with pytest.raises(scenario.ScenarioError, match=pattern):
        scenario.build(scenario.load(path))


def test_planar_paper_scenario_equals_what_reproduce_runs():
    s = scenario.load(SCENARIOS / "planar_paper.toml")
    assert simulate.planar_variant_settings(s) == experiments.paper_settings()
    assert simulate.planar_variant_settings(s, short=True) == experiments.variant_settings("paper", fast=True)


# --- the Pinocchio plant -----------------------------------------------------------------------
def test_pinocchio_plant_wrench_equals_the_prediction(built):
    log = simulate.run_spatial(built, SHORT_S, simulate.make_plant(built, "pinocchio"))
    r = simulate.run_summary(log)
    assert r["force_prediction_relative_error_force"] <= PINOCCHIO_TOL, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] <= PINOCCHIO_TOL, r["force_prediction_relative_error_moment"]
    assert r["position_error_max_m"] < 1e-3 and r["orientation_error_max_rad"] < math.radians(0.5)
    assert r["closure_error_max"] < 1e-9
    # squeeze of the plant's force, eq. (16), equals the predicted squeeze
    assert_close(r["true_squeeze_force_rms"], r["squeeze_force_rms"], 1e-6, "squeeze RMS")


def test_off_centre_object_on_both_plants(tmp_path):
    """An object whose CoM is not midway between the hands (com_offset): the same agreement."""
    path = tmp_path / "off_centre.toml"
    path.write_text((SCENARIOS / "baxter_box.toml").read_text().replace(
        'grasp = "midway"', 'grasp = "midway"\ncom_offset = [0.05, -0.06, 0.04]'))
    built = scenario.build(scenario.load(path))
    assert_close(built.T_o0[:3, 3] - 0.5 * sum(np.asarray(T)[:3, 3] for T in built.system.hand_poses(built.q0)),
                 [0.05, -0.06, 0.04], 1e-12, "CoM offset")
    r = simulate.run_summary(simulate.run_spatial(built, SHORT_S, simulate.make_plant(built, "pinocchio")))
    assert r["force_prediction_relative_error_force"] <= PINOCCHIO_TOL
    assert r["force_prediction_relative_error_moment"] <= PINOCCHIO_TOL
    r = simulate.run_summary(simulate.run_spatial(built, SHORT_S, simulate.make_plant(built, "mujoco")))
    assert r["settled"]["force_prediction_relative_error_force"] <= MUJOCO_SETTLED_TOL, r["settled"]
    assert r["settled"]["force_prediction_relative_error_moment"] <= MUJOCO_SETTLED_TOL, r["settled"]


# --- the MuJoCo plant --------------------------------------------------------------------------
def test_mujoco_model_matches_pinocchio(built):
    from bimanual.mujoco_plant import MujocoPlant
    from bimanual.systems import to_pinocchio

    plant = MujocoPlant(built)
    M, h = plant.mass_matrix_and_bias()
    model = to_pinocchio(built.system)
    data = model.createData()
    Mp = pin.crba(model, data, built.q0)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    hp = pin.rnea(model, data, built.q0, np.zeros(model.nv), np.zeros(model.nv))
    assert_close(M, Mp, 1e-12, "M (MuJoCo vs Pinocchio)")
    assert_close(h, hp, 1e-12, "h (MuJoCo vs Pinocchio)")
    assert plant.model.body_ipos[plant._obody].tolist() == [0.0, 0.0, 0.0]


def test_mujoco_weld_wrench_carries_the_object_weight(built):
    """A still hold: the two hands' forces add up to the object's weight, pointing down."""
    plant = simulate.make_plant(built, "mujoco")
    ctrl = simulate.make_controller(built)
    T0, z = built.T_o0, np.zeros(6)
    n_sub = scenario.plant_substeps(built.scenario.controller.rate_hz, plant.step_s)
    for _ in range(60):  # 0.3 s
        tau = np.array(ctrl.step(plant.q_arms, plant.v_arms, T0, z, z))
        plant.step(tau)
        plant.hold(tau, n_sub - 1)
    plant.forward(tau)
    lam = plant.contact_force
    weight = built.system.object.mass * np.asarray(built.scenario.robot.gravity)
    assert_close(lam[:3] + lam[6:9], weight, 1e-3 * np.linalg.norm(weight), "sum of hand forces")


def test_mujoco_wrench_agrees_within_the_measured_tolerance(built):
    log = simulate.run_spatial(built, SHORT_S, simulate.make_plant(built, "mujoco"))
    r = simulate.run_summary(log)
    assert r["force_prediction_relative_error_force"] <= MUJOCO_FORCE_TOL, r
    assert r["force_prediction_relative_error_moment"] <= MUJOCO_MOMENT_TOL, r
    assert r["settled"]["force_prediction_relative_error_force"] <= MUJOCO_SETTLED_TOL, r["settled"]
    assert r["settled"]["force_prediction_relative_error_moment"] <= MUJOCO_SETTLED_TOL, r["settled"]
    assert r["closure_error_max"] < 1e-6  # [m]
    assert r["position_error_max_m"] < 1e-3


def test_soft_welds_are_rejected_below_two_steps(built):
    with pytest.raises(Exception, match=r"solref: expected a time constant >= 2 step_s"):
        simulate.make_plant(built, "mujoco", step_s=1e-3, solref=(0.0015, 1.0))


# --- the command -------------------------------------------------------------------------------
@pytest.mark.parametrize("name, plant", [("baxter_box", "pinocchio"), ("baxter_box", "mujoco"),
                                         ("centauro_box", "pinocchio"), ("centauro_box", "mujoco")])
def test_simulate_command_short(tmp_path, name, plant):
    out = tmp_path / name
    assert simulate.main([str(SCENARIOS / f"{name}.toml"), "--out", str(out), "--short",
                          "--plant", plant]) == 0
    for f in ("summary.json", "report.md", "tracking.png", "torques.png", "wrenches.png",
              "prediction_error.png", "squeeze_closure.png", "motion.gif"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    s = json.loads((out / "summary.json").read_text())
    assert s["run"]["plant"] == plant and len(s["run"]["force_prediction_error_pct"]) == 12
    assert np.all(np.isfinite(s["run"]["tracking_error_max"]))
    text = (out / "report.md").read_text()
    assert "](wrenches.png)" in text and "](motion.gif)" in text


def test_planar_scenario_on_mujoco(tmp_path):
    """planar_paper.toml on MuJoCo (the model built from the system's Pinocchio model): case 1's
    controller; measured over 0.5 s: max relative error 1.75e-3 (forces), 1.2e-3 (moments)."""
    out = tmp_path / "planar_mujoco"
    assert simulate.main([str(SCENARIOS / "planar_paper.toml"), "--out", str(out), "--short",
                          "--plant", "mujoco"]) == 0
    r = json.loads((out / "summary.json").read_text())["run"]
    assert r["plant"] == "mujoco"
    assert r["force_prediction_relative_error_force"] < 5e-3, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] < 5e-3, r["force_prediction_relative_error_moment"]
    assert r["position_error_max_m"] < 1e-3 and r["closure_error_max"] < 1e-5


def test_planar_scenario_runs_the_reproduction(tmp_path):
    from bimanual import report

    assert simulate.main([str(SCENARIOS / "planar_paper.toml"), "--out", str(tmp_path), "--short"]) == 0
    for name in report.OUTPUTS:
        assert (tmp_path / name).is_file(), name
    s = json.loads((tmp_path / "summary.json").read_text())
    expected = json.loads(json.dumps(experiments.settings_dict(experiments.variant_settings("paper", fast=True))))
    assert s["settings"] == expected
    assert s["runs"]["case1"]["force_prediction_error_max_pct_after_update"][1] < 1e-4


def test_model_free_spatial_scenario_runs(tmp_path):
    """The object-model-free controller (eqs. (17)-(20)) on Baxter: it tracks and predicts the
    wrench to several percent (measured over 0.5 s: 7.0 % forces, 0.47 % moments, max-based)."""
    path = tmp_path / "baxter_model_free.toml"
    path.write_text((SCENARIOS / "baxter_box.toml").read_text()
                    .replace('type = "full_model"                # or "model_free"', 'type = "model_free"')
                    )
    built = scenario.build(scenario.load(path))
    r = simulate.run_summary(simulate.run_spatial(built, SHORT_S))
    assert r["prediction_steps_excluded"] == 1
    assert r["position_error_max_m"] < 1e-3 and r["orientation_error_max_rad"] < math.radians(0.5)
    assert r["force_prediction_relative_error_force"] < 0.15, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] < 0.02, r["force_prediction_relative_error_moment"]


def test_stick_figure_fallback_draws_frames():
    """The animation's fallback when MuJoCo cannot render (no OpenGL): a matplotlib 3-D figure."""
    built = scenario.build(scenario.load(SCENARIOS / "baxter_box.toml"))
    log = simulate.run_spatial(built, 0.05, simulate.make_plant(built, "pinocchio"))
    images = simulate._stick_frames(log, built, np.array([0, len(log.t) - 1]), (160, 120))
    assert len(images) == 2 and images[0].size == (160, 120)
