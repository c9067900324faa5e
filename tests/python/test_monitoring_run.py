"""The monitor in the closed loop (bimanual.sim.monitoring) on the MuJoCo plant: the events of
scenarios/baxter_sensors.toml, moved early so that a short run holds them all, are detected and
attributed within 50 ms, and the same run without them raises no alarm; the reactions; the
identification of scenarios/baxter_unknown_box.toml."""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from bimanual.sim import metrics, run  # noqa: E402
from bimanual.study import scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SENSORS = ROOT / "scenarios" / "baxter_sensors.toml"
UNKNOWN = ROOT / "scenarios" / "baxter_unknown_box.toml"
BAR_S = 0.05
#: The scenario's events, early: a bias jump of sensor b, a push, a mass put on the box.
EARLY = ["sensors.fault_time_s=0.5", "plant.push_time_s=0.8", "plant.mass_change_time_s=1.1"]
OFF = ["sensors.fault_kind=none", "plant.push_time_s=inf", "plant.mass_change_time_s=inf"]


def summary(path, overrides, horizon):
    setup = scenario.build(scenario.load_scenario(path, overrides))
    log = run(setup, horizon_s=horizon)
    return metrics.run_summary(log), log


@pytest.fixture(scope="module")
def with_events():
    return summary(SENSORS, EARLY, 1.5)


def test_every_event_is_detected_and_attributed_within_50_ms(with_events):
    r, _ = with_events
    kinds = [(d["kind"], d["source"]) for d in r["detections"]]
    assert kinds == [("sensor_fault", "sensor_b"), ("external_wrench", "object"),
                     ("object_change", "object")]
    for d in r["detections"]:
        assert d["attributed"], d
        assert 0.0 <= d["latency_s"] <= BAR_S, d
    assert r["false_alarms"] == 0, r["false_alarm_events"]


def test_the_detections_carry_the_events_sizes(with_events):
    r, _ = with_events
    push, mass = r["detections"][1]["detail"], r["detections"][2]["detail"]
    # the push is along +y (world), a half sine of 12 N peak
    assert push["direction"][1] > 0.8
    assert mass["mass_change_kg"] == pytest.approx(0.5, rel=0.3)


def test_the_faulty_sensor_leaves_the_fusion(with_events):
    r, log = with_events
    excluded = np.asarray(log.extras["sensor_excluded"])
    t = log.t + 1.0 / log.control_rate_hz
    detected = r["detections"][0]["detected_s"]
    assert not excluded[t < detected].any()
    assert excluded[t >= detected + 1e-9][:, 1].all() and not excluded[:, 0].any()


def test_no_false_alarm_without_events():
    r, _ = summary(SENSORS, OFF, 1.5)
    assert r["detections"] == []
    assert r["false_alarms"] == 0, r["false_alarm_events"]
    e = r["fused_force_error_rms"]
    assert e["fused"][0] < e["sensor"][0]  # fusion filters the sensors' noise


def test_model_free_reaction_takes_over_after_the_mass_change():
    s = scenario.build(scenario.load_scenario(
        SENSORS, EARLY + ["sensors.fault_kind=none", "plant.push_time_s=inf",
                          "monitor.reaction=model_free"]))
    log = run(s, horizon_s=1.4)
    t_switch = log.records["model_free_from_s"]
    assert t_switch is not None and 1.1 <= t_switch <= 1.1 + BAR_S
    assert np.max(np.linalg.norm(log.pose_error[:, :3], axis=1)) < 0.05  # still carries the box


def test_identification_of_the_unknown_box():
    r, log = summary(UNKNOWN, [], 3.2)
    i = r["identification"]
    assert i["mass_error_pct"] < 2.0
    assert i["com_error_excited_m"] < 0.01 and len(i["com_excited_axes"]) >= 2
    assert i["model_updated_at_s"] is not None and i["model_updated_at_s"] < 3.2


def test_simulate_command_short_reports_the_detections(tmp_path):
    """`bimanual simulate --short` with the events inside the short horizon: summary.json's
    run.detections, false_alarms and fused_force_error_rms, the figures and report.md."""
    from bimanual.cli import main

    out = tmp_path / "sensors"
    sets = [a for o in EARLY + ["run.short_horizon_s=1.5"] for a in ("--set", o)]
    assert main(["simulate", str(SENSORS), "--out", str(out), "--short", "--no-video", *sets]) == 0

    r = json.loads((out / "summary.json").read_text())["run"]
    assert [d["attributed"] for d in r["detections"]] == [True, True, True]
    assert max(d["latency_s"] for d in r["detections"]) <= BAR_S
    assert r["false_alarms"] == 0
    assert set(r["fused_force_error_rms"]) == {"fused", "model", "sensor"}
    for f in ("fusion_forces.png", "residual_tests.png", "report.md"):
        assert (out / f).stat().st_size > 0
    text = (out / "report.md").read_text()
    assert "## Detections" in text and "## Force estimates" in text


def test_the_monitor_runs_without_wrist_sensors():
    """[monitor] with no wrist sensor: the fusion is the model alone, the joint side still tests
    the object (the noiseless sensors' variance floor passes the fusion's positive-definite test)."""
    r, log = summary(SENSORS, OFF + ["sensors.wrists=none", "monitor.reaction=report"], 0.3)
    assert r["false_alarms"] == 0
    fused = np.asarray(log.extras["fused"])
    assert np.all(np.isfinite(fused))
    # the model alone: the fused estimate is the prediction, carried by its own changes
    assert np.allclose(fused[-1].ravel(), np.asarray(log.lambda_hat[-1]).ravel(), rtol=0, atol=1e-9)
