"""The study beside a run that identifies the held object (``bimanual simulate``): the same
scenario with the controller given the true object, and with the wrong object kept (no model
update). The tracking error after the identified model reached the controller is compared: the
identified model's run should track like the true model's, not like the wrong one's."""

from __future__ import annotations

import numpy as np

from bimanual.sim import run
from bimanual.study import scenario

#: The runs beside: the identification keeps running (the controller reads the same encoders'
#: estimate) but never hands its result over.
VARIANTS = {
    "true object": ["controller.object_mass_error=0.0", "controller.object_com_error=[0.0, 0.0, 0.0]",
                    "identification.update_model=false"],
    "wrong object kept": ["identification.update_model=false"],
}


def tracking_from(log, t0: float) -> dict:
    """RMS of the object CoM's position [m] and orientation [rad] error from ``t0`` on."""
    sel = log.t >= t0
    e = log.pose_error[sel]
    return {"position_error_rms_m": float(np.sqrt(np.mean(np.sum(e[:, :3] ** 2, axis=1)))),
            "orientation_error_rms_rad": float(np.sqrt(np.mean(np.sum(e[:, 3:] ** 2, axis=1))))}


def identification_study(scenario_file, overrides: list, setup, log, summary: dict,
                         short: bool, progress=None) -> dict:
    """{} unless the run identified the object with a wrong model and updated the controller;
    else the rows (this run, the true object, the wrong object kept) of tracking from the update
    on and whether this run's position error is closer to the true object's than to the wrong
    one's."""
    c, ident = setup.controller, setup.identification
    wrong = c.object_mass_error != 0.0 or any(x != 0.0 for x in c.object_com_error)
    rec = summary["run"].get("identification") or {}
    t0 = rec.get("model_updated_at_s")
    if not (ident.enabled and ident.update_model and wrong and t0 is not None):
        return {}
    rows = [{"variant": "identified (this run)", **tracking_from(log, t0)}]
    for name, extra in VARIANTS.items():
        s = scenario.load_scenario(scenario_file, list(overrides) + extra)
        variant_log = run(scenario.build(s, short=short), horizon_s=setup.horizon_s)
        rows.append({"variant": name, "overrides": extra, **tracking_from(variant_log, t0)})
        if progress is not None:
            progress(1)
    e = [r["position_error_rms_m"] for r in rows]
    return {"from_s": float(t0), "rows": rows,
            "closer_to_true": bool(abs(e[0] - e[1]) < abs(e[0] - e[2]))}
