"""Static analysis of a hold within torque limits: from which object mass the unconstrained
(minimum-torque) controller asks a joint for more than its limit, and from which mass no internal
force keeps every joint within its limit at all.

Both thresholds come from the controller itself (``bimanual.Controller``): at the posture, holding
the object still, a step without limits gives the minimum-torque solution; a step with the limits
and ``relax=False`` says whether some internal force meets them (Status CONSTRAINED or OK) or none
does (INFEASIBLE). Each threshold is bracketed on a grid of masses and refined by bisection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual._core import Controller, ObjectModel, Status, SurfaceContact
from bimanual.systems import effort_limits  # noqa: F401 (re-exported for the report)


def _with_mass(system, mass: float, reference_mass: float):
    """The system's object with another mass (inertia scaled with it, same grasps)."""
    o = system.object
    heavier = ObjectModel()
    heavier.mass = float(mass)
    heavier.inertia = np.asarray(o.inertia) * (float(mass) / reference_mass)
    heavier.grasp_a, heavier.grasp_b = o.grasp_a, o.grasp_b
    system.object = heavier
    return system


def _hold_still(ctrl, q):
    """Status of one step that holds the object still at its pose at q."""
    ctrl.compute_terms(q, np.zeros(ctrl.system.nv))
    t = ctrl.terms()
    k = ctrl.system.k
    if k == 6:
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
    else:
        pose = np.asarray(t["z_o"])
    return ctrl.try_step(q, np.zeros(ctrl.system.nv), pose, np.zeros(k), np.zeros(k))


@dataclass
class MassPoint:
    mass_kg: float
    free_ratio: float   # max |tau_i| / limit_i of the unconstrained minimum-torque hold
    feasible: bool      # some internal force meets every limit (no relaxation)
    limited_ratio: float  # the same ratio with the limits on (nan when infeasible)
    squeeze_n: float    # the squeeze of the limited hold (nan when infeasible)


def hold_at_mass(system, q, mass, limits, contact: SurfaceContact | None = None,
                 reference_mass: float | None = None) -> MassPoint:
    ref = float(system.object.mass) if reference_mass is None else reference_mass
    s = _with_mass(system, mass, ref)
    free = Controller(s)
    if _hold_still(free, q) != Status.OK:
        raise RuntimeError(f"the unconstrained hold failed at {mass} kg: {free.last_report}")
    free_ratio = float(np.max(np.abs(free.tau) / limits))
    limited = Controller(s, torque_limits=limits, contact_a=contact, contact_b=contact, relax=False)
    status = _hold_still(limited, q)
    feasible = status in (Status.OK, Status.CONSTRAINED)
    return MassPoint(float(mass), free_ratio, feasible,
                     float(np.max(np.abs(limited.tau) / limits)) if feasible else float("nan"),
                     float(limited.internal_forces[0]) if feasible else float("nan"))


def mass_thresholds(system, q, limits, contact=None, masses=None, tolerance_kg=0.01) -> dict:
    """The grid of holds and the two thresholds [kg]: ``over_limits_from`` (the unconstrained
    hold exceeds a limit) and ``infeasible_from`` (no internal force meets the limits), each by
    bisection between the grid points that bracket it (None when the grid does not)."""
    ref = float(system.object.mass)
    masses = np.arange(0.25, 6.01, 0.25) if masses is None else np.asarray(masses, dtype=float)
    points = [hold_at_mass(system, q, m, limits, contact, ref) for m in masses]

    def bisect(pred):
        for lo, hi in zip(points, points[1:]):
            if not pred(lo) and pred(hi):
                a, b = lo.mass_kg, hi.mass_kg
                while b - a > tolerance_kg:
                    mid = 0.5 * (a + b)
                    if pred(hold_at_mass(system, q, mid, limits, contact, ref)):
                        b = mid
                    else:
                        a = mid
                return 0.5 * (a + b)
        return None

    over = bisect(lambda p: p.free_ratio > 1.0)
    infeasible = bisect(lambda p: not p.feasible)
    _with_mass(system, ref, ref)  # the caller's object back
    return {"points": points, "over_limits_from_kg": over, "infeasible_from_kg": infeasible}


def thresholds_markdown(result: dict) -> str:
    """The analysis as a markdown table and two sentences."""
    lines = ["| mass [kg] | unconstrained max \\|tau_i\\|/limit_i | feasible within the limits | "
             "limited max \\|tau_i\\|/limit_i | squeeze [N] |", "|---:|---:|:---:|---:|---:|"]
    for p in result["points"]:
        lines.append(f"| {p.mass_kg:.2f} | {p.free_ratio:.3f} | {'yes' if p.feasible else 'no'} | "
                     + (f"{p.limited_ratio:.3f} | {p.squeeze_n:.1f} |" if p.feasible else "- | - |"))
    over, inf = result["over_limits_from_kg"], result["infeasible_from_kg"]
    lines.append("")
    lines.append("The unconstrained minimum-torque hold exceeds a torque limit from "
                 + (f"{over:.2f} kg" if over is not None else "no mass on this grid")
                 + "; no internal force keeps every joint within its limit from "
                 + (f"{inf:.2f} kg" if inf is not None else "no mass on this grid") + ".")
    return "\n".join(lines)
