"""`bimanual reproduce`: the plant, the reference, and the paper's claims on the fast study.

The fixture runs `bimanual reproduce --fast` once per variant (a third of the triangle, four
sweep rates) into a temporary folder; the tests read its summary.json.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bimanual
from bimanual import experiments, report
from bimanual.cli import main
from bimanual.plant import ClosedChainPlant, PlantSettings
from bimanual.trajectory import PiecewiseQuintic, rigid_offset_reference
from conftest import assert_close

RUN_KEYS = {
    "control_rate_hz": 1, "duration_s": 1, "plant_step_s": 1, "tracking_error_max": 3,
    "tracking_error_rms": 3, "torque_sq_mean": 1, "motion_force_rms": 6, "squeeze_force_rms": 6,
    "force_prediction_error_pct": 3, "force_prediction_error_max_pct": 3, "closure_error_max": 1,
    "wall_time_s": 1,
}
RUNS = ("case1", "case2", "model_free_200hz", "model_free_1000hz")


@pytest.fixture(scope="module", params=experiments.VARIANTS)
def study(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"reproduce_{request.param}")
    assert main(["reproduce", "--variant", request.param, "--out", str(out), "--fast"]) == 0
    return request.param, out, json.loads((out / "summary.json").read_text())


# --- the study ---------------------------------------------------------------------------------
def test_all_outputs_written(study):
    _, out, _ = study
    for name in report.OUTPUTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    from PIL import Image

    assert Image.open(out / "motion.gif").n_frames >= 2
    text = (out / "report.md").read_text()
    for name in report.FIGURES + ("motion.gif",):
        assert f"]({name})" in text, f"report.md does not embed {name}"


def test_summary_has_every_key_finite(study):
    variant, _, s = study
    assert s["schema"] == 1 and s["variant"] == variant
    assert set(RUNS) <= set(s["runs"])
    for key in RUNS:
        run = s["runs"][key]
        for name, size in RUN_KEYS.items():
            value = np.atleast_1d(np.asarray(run[name], dtype=float))
            assert value.shape == (size,), f"{key}.{name}: shape {value.shape}"
            assert np.all(np.isfinite(value)), f"{key}.{name} = {value}"
    assert len(s["rate_sweep"]) >= 3
    for entry in s["rate_sweep"]:
        pct = np.asarray(entry["force_prediction_error_pct"], dtype=float)
        assert pct.shape == (3,) and np.all(np.isfinite(pct)) and entry["control_rate_hz"] > 0


def test_object_tracks_the_reference(study):
    _, _, s = study
    for case in ("case1", "case2"):
        e = s["runs"][case]["tracking_error_max"]
        assert max(e[0], e[1]) < 1e-3, f"{case}: max position error {e[:2]} m"
        assert e[2] < math.radians(1.0), f"{case}: max angle error {e[2]} rad"
    for key in ("model_free_200hz", "model_free_1000hz"):
        e = s["runs"][key]["tracking_error_max"]
        assert max(e[0], e[1]) < 5e-3 and e[2] < math.radians(2.0), f"{key}: {e}"


def test_motion_inducing_force_is_the_same_in_both_cases(study):
    _, _, s = study
    m1 = np.asarray(s["runs"]["case1"]["motion_force_rms"])
    m2 = np.asarray(s["runs"]["case2"]["motion_force_rms"])
    assert_close(m1, m2, 0.01 * np.max(np.abs(m1)), "RMS lambda_m, case 1 vs case 2")


def test_case2_reduces_the_squeeze_force(study):
    _, _, s = study
    s1 = np.asarray(s["runs"]["case1"]["squeeze_force_rms"])
    s2 = np.asarray(s["runs"]["case2"]["squeeze_force_rms"])
    assert np.linalg.norm(s2) < np.linalg.norm(s1), f"{s2} vs {s1}"
    assert np.all(s2 <= s1 + 1e-12)


def test_case1_has_the_smaller_torque(study):
    _, _, s = study
    assert s["runs"]["case1"]["torque_sq_mean"] < s["runs"]["case2"]["torque_sq_mean"]


def test_plant_closure_error_is_small(study):
    _, _, s = study
    for key, run in s["runs"].items():
        assert run["closure_error_max"] < 1e-6, f"{key}: closure {run['closure_error_max']} m"


def test_full_model_force_matches_the_plant_right_after_the_update(study):
    # Two routes to one force: eqs. (12), (2) against Pinocchio's constrained dynamics.
    _, _, s = study
    for case in ("case1", "case2"):
        err = s["runs"][case]["force_prediction_error_max_pct_after_update"]
        assert max(err) < 1e-3, f"{case}: {err} %"


def test_model_free_prediction_error_falls_with_the_rate(study):
    _, _, s = study
    sweep = sorted(s["rate_sweep"], key=lambda e: e["control_rate_hz"])
    for sampling in experiments.FORCE_SAMPLING:
        errors = np.array([e[f"force_prediction_error_pct_{sampling}"] for e in sweep])  # (rates, 3)
        assert np.all(np.diff(errors, axis=0) < 0), f"{sampling}: {errors}"
    lo, hi = s["runs"]["model_free_200hz"], s["runs"]["model_free_1000hz"]
    assert max(hi["force_prediction_error_pct"]) < max(lo["force_prediction_error_pct"])


# --- the pieces --------------------------------------------------------------------------------
def test_plant_force_convention_on_a_static_hold():
    """The plant's lambda is the force of the object ON each hand, world-aligned, linear first:
    with the controller's holding torque the object stays put and the hands carry its weight."""
    system = bimanual.paper_planar_system("paper")
    plant = ClosedChainPlant(system, PlantSettings())
    ctrl = bimanual.Controller(system)
    q0 = system.reference_configuration
    tau = ctrl.step(q0, np.zeros(6), np.array([0.0, 0.9, 0.0]), np.zeros(3), np.zeros(3))
    a = plant.forward(tau)
    assert_close(a, np.zeros(plant.model.nv), 1e-9, "acceleration of a static hold")
    lam = plant.contact_force
    assert_close(lam, ctrl.lambda_c, 1e-8, "plant lambda vs controller lambda")
    weight = system.object.mass * 9.81
    assert_close(lam[1] + lam[4], -weight, 1e-8, "vertical force of the object on the hands")
    assert_close(plant.object_pose(), np.array([0.0, 0.9, 0.0]), 1e-12, "object pose at q0")
    assert plant.closure_position_error < 1e-12


def test_plant_needs_a_positive_proximal_mu():
    with pytest.raises(bimanual.InvalidArgumentError, match="proximal_mu"):
        PlantSettings(proximal_mu=0.0).validate()
    with pytest.raises(bimanual.InvalidArgumentError, match="step_s"):
        PlantSettings(step_s=0.01).validate()


def test_quintic_reference_rests_at_the_corners_and_differentiates():
    ref = PiecewiseQuintic.closed_loop(experiments.TRIANGLE, 4.5)
    for i, t in enumerate((0.0, 1.5, 3.0, 4.5)):
        z, v, a = ref.sample(t)
        assert_close(z, np.array(experiments.TRIANGLE[i % 3]), 1e-12, f"corner {i}")
        assert_close(v, np.zeros(3), 1e-12, f"velocity at corner {i}")
        assert_close(a, np.zeros(3), 1e-9, f"acceleration at corner {i}")
    h = 1e-6
    for t in (0.3, 1.1, 2.2, 3.7):
        z0, v0, a0 = ref.sample(t)
        zp, vp, _ = ref.sample(t + h)
        zm, vm, _ = ref.sample(t - h)
        assert_close(v0, (zp - zm) / (2 * h), 1e-6, f"v at {t}")
        assert_close(a0, (vp - vm) / (2 * h), 1e-5, f"vdot at {t}")


def test_rigid_offset_reference_differentiates():
    ref = PiecewiseQuintic.closed_loop(experiments.TRIANGLE, 4.5)
    offset = np.array([0.1, -0.08, 0.2])

    def point(t):
        return rigid_offset_reference(*ref.sample(t), offset)

    h = 1e-6
    for t in (0.4, 2.0, 3.3):
        z, v, a = point(t)
        zp, vp, _ = point(t + h)
        zm, vm, _ = point(t - h)
        assert_close(v, (zp - zm) / (2 * h), 1e-6, f"offset v at {t}")
        assert_close(a, (vp - vm) / (2 * h), 1e-5, f"offset vdot at {t}")


def test_authors_settings_build_the_authors_system():
    mine = experiments.authors_settings().system()
    core = bimanual.paper_planar_system("authors")
    assert_close(mine.reference_configuration, core.reference_configuration, 0, "q0")
    assert_close(mine.damping, core.damping, 0, "damping")
    assert_close(mine.gravity, core.gravity, 0, "gravity")
    q = core.reference_configuration
    c1, c2 = bimanual.Controller(mine), bimanual.Controller(core)
    c1.compute_terms(q, np.zeros(6))
    c2.compute_terms(q, np.zeros(6))
    assert_close(c1.terms()["M_hat"], c2.terms()["M_hat"], 1e-12, "M_hat at q0")


def test_unknown_variant_lists_the_choices():
    with pytest.raises(bimanual.InvalidArgumentError, match="paper"):
        experiments.variant_settings("printed")
