"""The paper's study and the scenario files go through one runner: the planar scenario on the
Pinocchio plant gives the numbers of `bimanual reproduce`'s matching run."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bimanual.sim import metrics, run
from bimanual.study import paper, scenario
from bimanual.study.paper_record import run_record

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
HORIZON_S = 0.5  # [s]


def _relative(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("kind, overrides", [
    ("case1", []),
    ("case2", ["controller.cost=contact_force"]),
    ("model_free", ["controller.type=model_free"]),
])
def test_planar_scenario_equals_the_reproduction_run(kind, overrides):
    s = scenario.load_scenario(SCENARIOS / "planar_paper.toml", overrides)
    from_file = scenario.build(s)
    settings = paper.variant_settings("paper")
    planned = paper.PlannedRun(kind, settings.control_rate_hz, settings.tde_acceleration,
                               settings.model_free_initial_estimate)
    from_study = paper.setup_of(settings, planned)
    assert from_file.controller == from_study.controller, "the same controller settings"
    assert from_file.plant == from_study.plant, "the same plant settings"
    a = run(from_file, horizon_s=HORIZON_S)
    b = run(from_study, horizon_s=HORIZON_S)
    for name in ("tau", "T_o", "q", "lambda_hat", "lambda_after", "lambda_end", "lambda_s_hat"):
        assert _relative(getattr(a, name), getattr(b, name)) <= 1e-12, name
    ra, rb = run_record(a, "after_update"), run_record(b, "after_update")
    for key in ("tracking_error_max", "torque_sq_mean", "squeeze_force_rms",
                "force_prediction_error_pct"):
        assert _relative(ra[key], rb[key]) <= 1e-12, key
    sa, sb = metrics.run_summary(a), metrics.run_summary(b)
    assert _relative(sa["force_prediction_error_pct"], sb["force_prediction_error_pct"]) <= 1e-12


def test_the_study_runs_its_variants_through_the_runner(monkeypatch):
    """run_variant calls bimanual.sim.run for every planned run, nothing else."""
    calls = []
    real = paper.sim_run

    def counting(setup, **kw):
        calls.append(setup.controller)
        return real(setup, horizon_s=0.02, **kw)

    monkeypatch.setattr(paper, "sim_run", counting)
    s = replace(paper.variant_settings("paper", fast=True), sweep_rates_hz=(200.0,))
    summary, logs = paper.run_variant(s)
    assert len(calls) == len(paper.planned_runs(s))
    assert {"case1", "case2", "model_free_200hz", "model_free_1000hz"} <= set(summary["runs"])
