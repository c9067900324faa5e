"""The monitor's decisions (``Event``), the faults and events a scenario injects ([sensors] fault_*, dropout_*; [plant] push_*,
mass_change_*), and the pairing of the monitor's detections with them for the run's summary
(``detections``, ``false_alarms``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SENSOR_NAMES = ("a", "b")


@dataclass
class Event:
    """One decision of the monitor."""

    kind: str  #: "sensor_fault", "external_wrench", "object_change"
    source: str  #: "sensor_a", "sensor_b", "object"
    detected_s: float  #: the control instant that decided [s]
    onset_s: float  #: the first sample of the residual that decided [s]
    detail: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "source": self.source, "detected_s": self.detected_s,
                "onset_s": self.onset_s, **self.detail}


#: A detection counts for an injected event when it comes at most this late [s]; later ones are
#: false alarms (the issue's bar is 50 ms; the window only pairs detections with events).
MATCH_WINDOW_S = 1.0


def injected_events(setup) -> list[dict]:
    """The faults and events the scenario injects: kind, source, time [s] (and until [s])."""
    sens, plant = getattr(setup, "sensors", None), setup.plant
    out = []
    if sens is not None and sens.wrists != "none":
        if sens.fault_kind != "none" and np.isfinite(sens.fault_time_s):
            fitted = sens.wrists in (sens.fault_sensor, "both")
            if fitted:
                out.append({"kind": "sensor_fault", "source": f"sensor_{sens.fault_sensor}",
                            "fault": sens.fault_kind, "time_s": float(sens.fault_time_s)})
        if np.isfinite(sens.dropout_start_s):
            for i in SENSOR_NAMES:
                if sens.wrists in (i, "both"):
                    out.append({"kind": "sensor_fault", "source": f"sensor_{i}", "fault": "dropout",
                                "time_s": float(sens.dropout_start_s)})
    if np.isfinite(plant.push_time_s) and np.any(np.asarray(plant.push_force) != 0):
        out.append({"kind": "external_wrench", "source": "object", "time_s": float(plant.push_time_s),
                    "until_s": float(plant.push_time_s + plant.push_duration_s),
                    "force_n": np.asarray(plant.push_force, dtype=float).tolist()})
    if np.isfinite(plant.mass_change_time_s) and plant.mass_change_kg != 0:
        out.append({"kind": "object_change", "source": "object",
                    "time_s": float(plant.mass_change_time_s),
                    "mass_change_kg": float(plant.mass_change_kg)})
    return sorted(out, key=lambda e: e["time_s"])


def match_detections(injected: list[dict], events: list[dict], horizon_s: float) -> dict:
    """``detections``: per injected event (within the run), the first detection of the same
    kind from its time on (within ``MATCH_WINDOW_S``): its time, latency and isolated source, and
    whether the kind and source are right; ``false_alarms``: the detections no injected event
    explains (the wrong kind or source, or no event before them)."""
    used = set()
    detections = []
    for e in injected:
        if e["time_s"] > horizon_s:
            continue
        cands = [(j, d) for j, d in enumerate(events) if j not in used
                 and e["time_s"] - 1e-9 <= d["detected_s"] <= e["time_s"] + MATCH_WINDOW_S]
        same = [(j, d) for j, d in cands if d["kind"] == e["kind"]]
        pick = same[0] if same else (cands[0] if cands else None)
        row = {**e, "injected_s": e["time_s"], "detected_s": None, "latency_s": None,
               "isolated_source": None, "detected_kind": None, "attributed": False}
        row.pop("time_s")
        if pick is not None:
            j, d = pick
            used.add(j)
            row.update(detected_s=d["detected_s"], latency_s=d["detected_s"] - e["time_s"],
                       isolated_source=d["source"], detected_kind=d["kind"],
                       attributed=bool(d["kind"] == e["kind"] and d["source"] == e["source"]),
                       detail={k: v for k, v in d.items()
                               if k not in ("kind", "source", "detected_s")})
        detections.append(row)
    false = [d for j, d in enumerate(events) if j not in used]
    return {"detections": detections, "false_alarms": len(false), "false_alarm_events": false}


