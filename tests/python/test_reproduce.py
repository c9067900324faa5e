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
from bimanual.cli import main
from bimanual.report import paper as report
from bimanual.sim.metrics import FORCE_SAMPLING
from bimanual.sim.pinocchio_plant import check_settings
from bimanual.sim.settings import PinocchioPlantSettings, PlantSettings
from bimanual.study import paper
from conftest import assert_close

RUN_KEYS = {
    "control_rate_hz": 1, "duration_s": 1, "plant_step_s": 1, "tracking_error_max": 3,
    "tracking_error_rms": 3, "torque_sq_mean": 1, "motion_force_rms": 6, "squeeze_force_rms": 6,
    "force_prediction_error_pct": 3, "force_prediction_error_max_pct": 3, "closure_error_max": 1,
    "wall_time_s": 1,
}
RUNS = ("case1", "case2", "model_free_200hz", "model_free_1000hz")


@pytest.fixture(scope="module", params=paper.VARIANTS)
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
    assert s["schema"] == 2 and s["variant"] == variant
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
    for sampling in FORCE_SAMPLING:
        errors = np.array([e[f"force_prediction_error_pct_{sampling}"] for e in sweep])  # (rates, 3)
        assert np.all(np.diff(errors, axis=0) < 0), f"{sampling}: {errors}"
    lo, hi = s["runs"]["model_free_200hz"], s["runs"]["model_free_1000hz"]
    assert max(hi["force_prediction_error_pct"]) < max(lo["force_prediction_error_pct"])


# --- the pieces --------------------------------------------------------------------------------
def test_every_force_metric_carries_the_variants_sampling(study):
    """The key without a suffix is the variant's own sampling; both suffixes exist."""
    _, _, s = study
    for key, run in s["runs"].items():
        sampling = run["force_sampling"]
        assert sampling == s["settings"]["force_sampling"]
        for name in ("motion_force_rms", "squeeze_force_rms", "force_prediction_error_pct",
                     "force_prediction_error_max_pct", "force_rms_arm_a"):
            assert run[name] == run[f"{name}_{sampling}"], f"{key}.{name}"
            assert f"{name}_after_update" in run and f"{name}_end_of_hold" in run


def test_first_estimate_choices_are_compared(study):
    _, _, s = study
    rows = s["initial_estimate_comparison"]
    assert {r["initial_estimate"] for r in rows} == {"zero", "static_hold"}
    assert s["settings"]["model_free_initial_estimate"] == "zero", "the default is named"
    for r in rows:
        assert np.all(np.isfinite(r["startup_force_error_max"]))


def test_plant_needs_a_positive_proximal_mu():
    with pytest.raises(bimanual.InvalidArgumentError, match="proximal_mu"):
        check_settings(PlantSettings(pinocchio=PinocchioPlantSettings(proximal_mu=0.0)))
    with pytest.raises(bimanual.InvalidArgumentError, match="step_s"):
        check_settings(PlantSettings(step_s=0.01))


def test_authors_settings_build_the_authors_system():
    mine = paper.variant_settings("authors").system()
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
        paper.variant_settings("printed")
