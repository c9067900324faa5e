"""Where fusing the wrist sensors with the model helps (``bimanual simulate`` of a scenario with
the monitor and wrist sensors): the scenario, without its injected events, over a grid of sensor
noise levels and errors of the controller's object mass. Each row gives the force error RMS of
the model's prediction, of the sensors' readings and of the fused estimate against the plant's
contact force, and the fused estimate's consistency (mean NEES and the fraction of steps in the
chi-square 95 % interval)."""

from __future__ import annotations


from bimanual.sim import metrics, run
from bimanual.study import scenario

#: Sensor force noise [N] (the moment noise scales with it) and relative mass errors of the grid.
NOISE_N = (0.1, 0.3, 1.0)
MASS_ERRORS = (0.0, 0.25, 0.5)
HORIZON_S = 3.0
#: The events the sweep switches off: it measures estimation, not detection.
NO_EVENTS = ["sensors.fault_kind=none", "plant.push_time_s=inf", "plant.mass_change_time_s=inf",
             "identification.enabled=false"]


def grid(short: bool = False) -> list[tuple[float, float]]:
    if short:
        return [(NOISE_N[1], 0.0), (NOISE_N[1], MASS_ERRORS[-1])]
    return [(n, e) for n in NOISE_N for e in MASS_ERRORS]


def fusion_sweep(scenario_file, overrides: list, setup, short: bool = False, progress=None) -> dict:
    """The rows of the grid (see the module docstring); {} without wrist sensors or monitor."""
    sens = getattr(setup, "sensors", None)
    if not (setup.monitor.enabled and sens is not None and sens.wrists == "both"):
        return {}
    ratio = sens.noise_moment / sens.noise_force if sens.noise_force > 0 else 0.067
    horizon = min(HORIZON_S, setup.horizon_s)
    rows = []
    for noise, mass_error in grid(short):
        extra = NO_EVENTS + [f"sensors.noise_force={noise!r}",
                             f"sensors.noise_moment={noise * ratio!r}",
                             f"controller.object_mass_error={-mass_error!r}"]
        s = scenario.load_scenario(scenario_file, list(overrides) + extra)
        r = metrics.run_summary(run(scenario.build(s, short=short), horizon_s=horizon))
        e, c = r["fused_force_error_rms"], r.get("fusion_consistency", {})
        rows.append({"noise_force_n": noise, "mass_error": -mass_error,
                     "model_force_rms_n": e["model"][0], "sensor_force_rms_n": e["sensor"][0],
                     "fused_force_rms_n": e["fused"][0], "model_moment_rms_nm": e["model"][1],
                     "sensor_moment_rms_nm": e["sensor"][1], "fused_moment_rms_nm": e["fused"][1],
                     "nees_mean": c.get("nees_mean"), "nees_dof": c.get("dof"),
                     "fraction_within_95": c.get("fraction_within_95")})
        if progress is not None:
            progress(1)
    best = [min(("model", "sensor", "fused"), key=lambda k: row[f"{k}_force_rms_n"]) for row in rows]
    return {"horizon_s": horizon, "rows": rows, "best": best,
            "fused_best_everywhere": all(b == "fused" for b in best)}
