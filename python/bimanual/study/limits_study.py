"""The studies beside a run with limits or a friction grasp (``bimanual simulate``):

- a torque-limited run: the same scenario without the limits (``controller.torque_limits=none``)
  shows what the unconstrained controller would have asked of the joints, and the static
  analysis of the hold at the initial posture gives the masses from which the minimum-torque
  hold exceeds a limit and from which no internal force meets them
  (``bimanual.study.limits_analysis``);
- a friction grasp on MuJoCo: the same scenario with the friction cones off and no squeeze
  (``grasp.friction_cones=false``, ``controller.squeeze_des=0``), the creep of a static hold with
  the run's contact settings and squeeze (``bimanual.study.creep_study``), and the creep's
  sensitivity to MuJoCo's friction cone and impratio.
"""

from __future__ import annotations

import numpy as np

from bimanual.sim import metrics, run
from bimanual.study import creep_study, limits_analysis, scenario
from bimanual.systems import effort_limits

#: The run summary's numbers each variant reports.
VARIANT_KEYS = ("duration_s", "stopped", "object_held", "slip_max_m", "slip_max_rad",
                "normal_force_min_n", "dropped_at_s", "status_counts", "torque_limit_ratio_max",
                "squeeze_min_n", "squeeze_max_n", "position_error_max_m")


def variant(scenario_file, overrides: list, extra: list, short: bool) -> dict:
    """The run summary of the scenario with ``extra`` overrides after the user's."""
    setup = scenario.build(scenario.load_scenario(scenario_file, list(overrides) + list(extra)),
                           short=short)
    summary = metrics.run_summary(run(setup))
    return {"overrides": list(extra), **{k: summary.get(k) for k in VARIANT_KEYS}}


def limits_studies(scenario_file, overrides: list, setup, summary: dict, short: bool) -> dict:
    """The studies above that apply to this setup, keyed by name ({} when none does)."""
    out = {}
    c, g = setup.controller, setup.grasp
    if c.type != "full_model":
        return out
    if c.torque_limits != "none":
        out["without_torque_limits"] = variant(scenario_file, overrides,
                                               ["controller.torque_limits=none"], short)
        two_grasps = setup.system.grasp_count == 2 and not setup.system.world_contacts
        if setup.system.task_space.name == "SPATIAL" and two_grasps:  # the two-grasp hold's
            result = limits_analysis.mass_thresholds(setup.system, np.asarray(setup.q0),
                                                     effort_limits(setup.system))
            out["static_mass_analysis"] = {
                "mass_kg": float(setup.system.object.mass),
                "over_limits_from_kg": result["over_limits_from_kg"],
                "infeasible_from_kg": result["infeasible_from_kg"],
                "markdown": limits_analysis.thresholds_markdown(result)}
    if g.contact == "surface" and setup.plant.type == "mujoco":
        if g.friction_cones or c.squeeze_des:
            out["without_cones_and_squeeze"] = variant(
                scenario_file, overrides,
                ["grasp.friction_cones=false", "controller.squeeze_des=0"], short)
        squeeze = summary["run"].get("squeeze_min_n")
        if squeeze is not None and squeeze > 0:
            hold = float(summary["run"]["duration_s"])
            row = creep_study.scenario_creep(setup, squeeze, hold_s=hold)
            out["static_hold_creep"] = {"squeeze_n": squeeze, "hold_s": hold,
                                        **{k: v for k, v in row.items()
                                           if isinstance(v, (int, float, str, bool))}}
        rows = creep_study.creep_table()
        out["creep_sensitivity"] = {"rows": rows, "markdown": creep_study.creep_markdown(rows)}
    return out
