"""`bimanual simulate SCENARIO.toml`: the shipped scenarios on both plants, and the command.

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
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from bimanual.cli import main
from bimanual.sim import make_plant, metrics, run
from bimanual.study import scenario
from bimanual.systems import to_pinocchio
from conftest import assert_close

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SPATIAL = ("baxter_box", "centauro_box")
SHORT_S = 0.5  # [s]

MUJOCO_FORCE_TOL = 0.06  # measured 0.0297 (baxter), 0.0207 (centauro), whole short run
MUJOCO_MOMENT_TOL = 0.025  # measured 0.0109, 0.0117
MUJOCO_SETTLED_TOL = 3e-4  # measured <= 7.3e-5 (forces), <= 2.8e-5 (moments), t >= 0.2 s
PINOCCHIO_TOL = 1e-6  # measured 2e-10 (baxter), 4e-10 (centauro)

mujoco = pytest.importorskip("mujoco")


def setup_of(name, *overrides, short=True):
    return scenario.build(scenario.load_scenario(SCENARIOS / f"{name}.toml", list(overrides)), short=short)


@pytest.fixture(scope="module", params=SPATIAL)
def spatial(request):
    return request.param


# --- the Pinocchio plant -------------------------------------------------------------------------
def test_pinocchio_plant_wrench_equals_the_prediction(spatial):
    r = metrics.run_summary(run(setup_of(spatial, "plant.type=pinocchio"), horizon_s=SHORT_S))
    assert r["force_prediction_relative_error_force"] <= PINOCCHIO_TOL, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] <= PINOCCHIO_TOL, r["force_prediction_relative_error_moment"]
    assert r["position_error_max_m"] < 1e-3 and r["orientation_error_max_rad"] < math.radians(0.5)
    assert r["closure_error_max"] < 1e-9
    assert_close(r["true_squeeze_force_rms"], r["squeeze_force_rms"], 1e-6, "squeeze RMS, eq. (16)")


def test_off_centre_object_on_both_plants():
    """An object whose CoM is not midway between the hands (com_offset): the same agreement."""
    setup = setup_of("baxter_box", "object.com_offset=[0.05, -0.06, 0.04]")
    mid = 0.5 * sum(np.asarray(T)[:3, 3] for T in setup.system.hand_poses(setup.q0))
    assert_close(setup.T_o0[:3, 3] - mid, [0.05, -0.06, 0.04], 1e-12, "CoM offset")
    r = metrics.run_summary(run(setup, horizon_s=SHORT_S))
    assert r["force_prediction_relative_error_force"] <= PINOCCHIO_TOL
    assert r["force_prediction_relative_error_moment"] <= PINOCCHIO_TOL
    mj = setup_of("baxter_box", "object.com_offset=[0.05, -0.06, 0.04]", "plant.type=mujoco")
    r = metrics.run_summary(run(mj, horizon_s=SHORT_S))
    assert r["settled"]["force_prediction_relative_error_force"] <= MUJOCO_SETTLED_TOL, r["settled"]
    assert r["settled"]["force_prediction_relative_error_moment"] <= MUJOCO_SETTLED_TOL, r["settled"]


def test_model_free_spatial_scenario_tracks_and_predicts(tmp_path):
    """Eqs. (17)-(20) on Baxter (measured over 0.5 s: 7.0 % forces, 0.47 % moments, max-based).
    The model-free controller has no posture task, so its file has no posture gains."""
    lines = [ln for ln in (SCENARIOS / "baxter_box.toml").read_text().splitlines()
             if not ln.startswith("posture_k")]
    path = tmp_path / "baxter_model_free.toml"
    path.write_text("\n".join(lines) + "\n")
    setup = scenario.build(scenario.load_scenario(path, ["controller.type=model_free"]), short=True)
    r = metrics.run_summary(run(setup, horizon_s=SHORT_S))
    assert r["prediction_steps_excluded"] == 1
    assert r["position_error_max_m"] < 1e-3 and r["orientation_error_max_rad"] < math.radians(0.5)
    assert r["force_prediction_relative_error_force"] < 0.15, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] < 0.02, r["force_prediction_relative_error_moment"]


# --- the MuJoCo plant ----------------------------------------------------------------------------
def test_mujoco_model_matches_pinocchio(spatial):
    setup = setup_of(spatial, "plant.type=mujoco")
    plant = make_plant(setup)
    M, h = plant.mass_matrix_and_bias()
    model = to_pinocchio(setup.system)
    data = model.createData()
    Mp = pin.crba(model, data, setup.q0)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    hp = pin.rnea(model, data, setup.q0, np.zeros(model.nv), np.zeros(model.nv))
    assert_close(M, Mp, 1e-12, "M (MuJoCo vs Pinocchio)")
    assert_close(h, hp, 1e-12, "h (MuJoCo vs Pinocchio)")
    assert plant.model.body_ipos[plant._obody].tolist() == [0.0, 0.0, 0.0]


def test_mujoco_wrench_agrees_within_the_measured_tolerance(spatial):
    r = metrics.run_summary(run(setup_of(spatial, "plant.type=mujoco"), horizon_s=SHORT_S))
    assert r["force_prediction_relative_error_force"] <= MUJOCO_FORCE_TOL, r
    assert r["force_prediction_relative_error_moment"] <= MUJOCO_MOMENT_TOL, r
    assert r["settled"]["force_prediction_relative_error_force"] <= MUJOCO_SETTLED_TOL, r["settled"]
    assert r["settled"]["force_prediction_relative_error_moment"] <= MUJOCO_SETTLED_TOL, r["settled"]
    assert r["closure_error_max"] < 1e-6  # [m]
    assert r["position_error_max_m"] < 1e-3


def test_soft_welds_are_rejected_below_two_steps():
    with pytest.raises(Exception, match=r"weld_solref: expected a time constant >= 2 step_s"):
        make_plant(setup_of("baxter_box", "plant.type=mujoco", "plant.step_s=1e-3",
                            "plant.mujoco.weld_solref=[0.0015, 1.0]"))


# --- the command ---------------------------------------------------------------------------------
FILES = ("summary.json", "report.md", "tracking.png", "torques.png", "wrenches.png",
         "prediction_error.png", "squeeze_closure.png", "motion.gif")


@pytest.mark.parametrize("name, plant", [("baxter_box", "pinocchio"), ("baxter_box", "mujoco"),
                                         ("centauro_box", "pinocchio"), ("centauro_box", "mujoco")])
def test_simulate_command_short(tmp_path, name, plant):
    out = tmp_path / name
    assert main(["simulate", str(SCENARIOS / f"{name}.toml"), "--out", str(out), "--short",
                 "--plant", plant]) == 0
    for f in FILES:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    s = json.loads((out / "summary.json").read_text())
    assert s["run"]["plant"] == plant and len(s["run"]["force_prediction_error_pct"]) == 12
    assert np.all(np.isfinite(s["run"]["tracking_error_max"]))
    text = (out / "report.md").read_text()
    assert "](wrenches.png)" in text and "](motion.gif)" in text


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_planar_scenario_runs_its_own_controller_on_both_plants(tmp_path, plant):
    """planar_paper.toml's [controller] is honoured on either plant (the whole study is
    `bimanual reproduce`); measured on MuJoCo over 0.5 s: 1.75e-3 (forces), 1.2e-3 (moments)."""
    out = tmp_path / plant
    assert main(["simulate", str(SCENARIOS / "planar_paper.toml"), "--out", str(out), "--short",
                 "--plant", plant, "--set", "controller.cost=contact_force"]) == 0
    s = json.loads((out / "summary.json").read_text())
    r = s["run"]
    assert r["plant"] == plant and r["cost"] == "contact_force" and r["controller"] == "full_model"
    assert s["overrides"][0] == "controller.cost=contact_force"
    assert len(r["force_prediction_error_pct"]) == 6, "(f_x, f_y, m_z) per hand"
    tol = 1e-6 if plant == "pinocchio" else 5e-3
    assert r["force_prediction_relative_error_force"] < tol, r["force_prediction_relative_error_force"]
    assert r["force_prediction_relative_error_moment"] < tol, r["force_prediction_relative_error_moment"]
    assert r["position_error_max_m"] < 1e-3 and r["closure_error_max"] < 1e-5


@pytest.mark.parametrize("argv, pattern", [
    (["--set", "controller.rate_hz=-3"], r"\[controller\] rate_hz"),
    (["--set", "controller.gain=3"], r"gain"),
    (["--horizon", "nan"], r"--horizon"),
    (["--horizon", "0.001"], r"--horizon"),
])
def test_simulate_bad_input_exits_2_with_the_key(tmp_path, capsys, argv, pattern):
    import re

    code = main(["simulate", str(SCENARIOS / "baxter_box.toml"), "--out", str(tmp_path / "x"),
                 "--short", "--no-video", *argv])
    assert code == 2
    assert re.search(pattern, capsys.readouterr().err)


def test_simulate_out_that_is_a_file_exits_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    assert main(["simulate", str(SCENARIOS / "baxter_box.toml"), "--out", str(f), "--short"]) == 2
    assert "--out" in capsys.readouterr().err


def test_model_free_switch_from_the_command_line(tmp_path):
    """The posture gains have no effect on the model-free controller: set to 0 they may stay."""
    out = tmp_path / "mf"
    assert main(["simulate", str(SCENARIOS / "baxter_box.toml"), "--out", str(out), "--short",
                 "--no-video", "--set", "controller.type=model_free", "--set", "controller.posture_kp=0",
                 "--set", "controller.posture_kd=0"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["run"]["controller"] == "model_free"
    assert s["unused_tables"] == ["[plant.mujoco]"], "the other plant's table is said, not hidden"
    assert "not used in this run" in (out / "report.md").read_text()


def test_settle_time_and_horizon_together_are_an_error():
    with pytest.raises(scenario.ScenarioError, match=r"\[trajectory\] settle_s: has no effect"):
        scenario.load_scenario(SCENARIOS / "baxter_box.toml", ["run.horizon_s=2.0"])


def test_weld_study_needs_a_horizon_beyond_the_loading(tmp_path):
    from bimanual.study import weld_study

    with pytest.raises(Exception, match="horizon_s"):
        weld_study.agreement_study(setup_of("baxter_box", "plant.type=mujoco"), 0.1)
    out = tmp_path / "short_study"
    assert main(["simulate", str(SCENARIOS / "planar_paper.toml"), "--out", str(out), "--plant",
                 "mujoco", "--horizon", "0.1", "--no-video"]) == 0
    assert "agreement_study" not in json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("argv, pattern", [
    (["--set", "plant.step_s=1e-9"], r"\[plant\] step_s: expected at most 10000 plant steps"),
    (["--horizon", "1e9"], r"--horizon: expected at most"),
    (["--set", 'name="../outside"'], r"name: expected a plain name"),
])
def test_resource_bombs_and_paths_outside_the_output_are_rejected(tmp_path, capsys, argv, pattern):
    import re

    assert main(["simulate", str(SCENARIOS / "baxter_box.toml"), "--short", "--no-video",
                 "--out", str(tmp_path / "x"), *argv]) == 2
    assert re.search(pattern, capsys.readouterr().err)


def test_a_diverging_run_exits_1_with_the_likely_cause(tmp_path, capsys):
    assert main(["simulate", str(SCENARIOS / "planar_paper.toml"), "--short", "--no-video",
                 "--out", str(tmp_path / "x"), "--set", "controller.kp=1e12"]) == 1
    err = capsys.readouterr().err
    assert "diverged at t = " in err and "gains are too high for the control rate" in err
