"""MuJoCo's soft welds against the controller's force prediction: a grid over weld impedance,
weld time constant and time step (the scenario's own run on the MuJoCo plant at each point)."""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

from bimanual._core import BimanualError, InvalidArgumentError
from bimanual.sim import metrics
from bimanual.sim.plant import SimulationDiverged, substeps
from bimanual.sim.run import make_plant, run
from bimanual.sim.setup import Setup

TIME_CONSTANTS_S = (0.001, 0.002, 0.005, 0.01, 0.02)
STEPS_S = (2.5e-4, 5e-4, 1e-3)
DMAX = (0.99, 0.9999)
#: Row keys copied from the run summary.
ROW_KEYS = ("force_prediction_relative_error_force", "force_prediction_relative_error_moment",
            "closure_error_max", "closure_orientation_error_max", "position_error_max_m",
            "orientation_error_max_rad", "wall_time_s")


def grid(rate_hz: float) -> list[tuple[float, float, float]]:
    """(solimp dmax, plant step, weld time constant) with time constant >= 2 steps (MuJoCo's
    stability limit) and a step that divides the control period."""
    return [(dm, h, tc) for dm in DMAX for h in STEPS_S for tc in TIME_CONSTANTS_S
            if tc >= 2 * h - 1e-15 and substeps(rate_hz, h)]


def agreement_study(setup: Setup, horizon_s: float,
                    progress: Callable[[int], None] | None = None) -> list[dict]:
    """One row per grid point: the run's relative force errors (whole run and from
    ``metrics.SETTLE_S``), closure and tracking; ``diverged`` when MuJoCo blew up."""
    if not horizon_s > metrics.SETTLE_S + 1.0 / setup.controller.rate_hz:
        raise InvalidArgumentError(f"horizon_s: the weld study needs a horizon beyond the welds' "
                                   f"loading ({metrics.SETTLE_S} s), got {horizon_s!r}")
    rows = []
    base = setup.plant
    for dm, h, tc in grid(setup.controller.rate_hz):
        mj = replace(base.mujoco, weld_solref=(tc, base.mujoco.weld_solref[1]),
                     weld_solimp=(dm, dm, base.mujoco.weld_solimp[2]))
        settings = replace(base, type="mujoco", step_s=h, mujoco=mj)
        row = {"solimp_dmax": dm, "time_constant_s": tc, "step_s": h}
        try:
            s = metrics.run_summary(run(setup, make_plant(setup, settings), horizon_s=horizon_s))
        except SimulationDiverged:
            row["diverged"] = True
        except BimanualError as e:  # the controller met a singular state at this grid point
            row.update({"diverged": True, "error": str(e)})
        else:
            row.update({"diverged": False, **{k: s[k] for k in ROW_KEYS},
                        "settled_relative_error_force": s["settled"]["force_prediction_relative_error_force"],
                        "settled_relative_error_moment": s["settled"]["force_prediction_relative_error_moment"]})
        rows.append(row)
        if progress is not None:
            progress(1)
    return rows
