"""The run summary's pairing of detections with injected events (bimanual.sim.events)."""

from bimanual.sim.events import MATCH_WINDOW_S, match_detections

INJECTED = [
    {"kind": "sensor_fault", "source": "sensor_b", "fault": "bias_jump", "time_s": 1.0},
    {"kind": "external_wrench", "source": "object", "time_s": 2.0, "until_s": 2.1},
    {"kind": "object_change", "source": "object", "time_s": 3.0},
]


def ev(kind, source, t):
    return {"kind": kind, "source": source, "detected_s": t, "onset_s": t}


def test_each_event_detected_once_and_attributed():
    events = [ev("sensor_fault", "sensor_b", 1.012), ev("external_wrench", "object", 2.008),
              ev("object_change", "object", 3.02)]
    r = match_detections(INJECTED, events, horizon_s=4.0)
    assert r["false_alarms"] == 0
    assert [d["attributed"] for d in r["detections"]] == [True, True, True]
    assert [round(d["latency_s"], 3) for d in r["detections"]] == [0.012, 0.008, 0.02]


def test_wrong_source_is_not_attributed_and_extra_detections_are_false_alarms():
    events = [ev("sensor_fault", "sensor_a", 1.01), ev("external_wrench", "object", 0.5),
              ev("external_wrench", "object", 2.01), ev("object_change", "object", 2.05)]
    r = match_detections(INJECTED, events, horizon_s=4.0)
    d = r["detections"]
    assert d[0]["isolated_source"] == "sensor_a" and not d[0]["attributed"]
    assert d[1]["attributed"]
    # the object change detected before its injection does not count for it
    assert d[2]["detected_s"] is None and not d[2]["attributed"]
    assert r["false_alarms"] == 2  # the one at 0.5 s and the early object change


def test_late_detection_and_events_after_the_horizon():
    late = ev("object_change", "object", 3.0 + MATCH_WINDOW_S + 0.1)
    r = match_detections(INJECTED, [late], horizon_s=2.5)
    assert len(r["detections"]) == 2  # the object change lies after the horizon
    assert all(d["detected_s"] is None for d in r["detections"])
    assert r["false_alarms"] == 1
