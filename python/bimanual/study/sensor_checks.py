"""The checks of a scenario's [sensors] table and of the [plant] imperfections and events against
the rest of the file (``bimanual.study.scenario`` runs them while it reads a file): vectors of k
entries, a fault on a wrist that has a sensor, an interval that ends after it starts, and the
Pinocchio plant, which has none of the imperfections (MuJoCo's only)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from bimanual.study.reader import Source
    from bimanual.study.schema import Scenario

#: Faults whose fault_size is a vector; "saturation" needs it > 0 (the new range).
_SIZED_FAULTS = ("bias_jump", "drift", "saturation")


def check_against_system(s: Scenario, system) -> None:
    """The checks that need the robot and the object: one friction per joint, and a mass change
    that leaves a rigid body (raised as the scenario's errors)."""
    from bimanual._core import InvalidArgumentError
    from bimanual.sim.spatial import added_point_mass

    p, n = s.plant, int(system.nv)
    for name in ("joint_friction_coulomb", "joint_friction_viscous"):
        if len(getattr(p, name)) not in (0, 1, n):
            raise s.error(("plant", name), f"expected one number or {n} (one per joint "
                          f"{list(system.joint_names)}), got {len(getattr(p, name))}")
    if math.isfinite(p.mass_change_time_s) and p.mass_change_kg != 0.0:
        I = np.asarray(system.object.inertia, dtype=float)
        if s.planar:
            I = np.eye(3) * I[2, 2]  # the MuJoCo plant's planar object (bimanual.sim.mujoco_model)
        try:
            added_point_mass(float(system.object.mass), np.zeros(3), I, p.mass_change_kg,
                             p.mass_change_offset)
        except InvalidArgumentError as e:
            head, _, rest = str(e).partition(": ")
            raise s.error(("plant", head), rest) from None


def check_sensors(s: Scenario, src: Source) -> None:
    p, sn = s.plant, s.sensors
    k = 3 if s.planar else 6
    if p.type == "pinocchio":
        for name in p.imperfections():
            raise src.error(("plant", name), "has no effect with [plant] type = 'pinocchio' (the "
                            "MuJoCo plant's imperfections and events); set type = 'mujoco' or "
                            "remove it", also=(("plant", "type"),))
    for name in ("bias", "drift", "fault_size"):
        n = len(getattr(sn, name))
        if n not in (0, 1, k):
            raise src.error(("sensors", name), f"expected one number or k = {k} (force, then "
                            f"moment{' (f_x, f_y, m_z)' if k == 3 else ''}), got {n}")
    if not (math.isinf(sn.dropout_start_s) or sn.dropout_end_s >= sn.dropout_start_s):
        raise src.error(("sensors", "dropout_end_s"), f"expected at least dropout_start_s = "
                        f"{sn.dropout_start_s:g} s, got {sn.dropout_end_s:g} s",
                        also=(("sensors", "dropout_start_s"),))
    if sn.fault_kind != "none":
        if sn.wrists not in (sn.fault_sensor, "both"):
            raise src.error(("sensors", "fault_sensor"), f"expected a wrist with a sensor "
                            f"(wrists = {sn.wrists!r}), got {sn.fault_sensor!r}",
                            also=(("sensors", "wrists"), ("sensors", "fault_kind")))
        if sn.fault_kind in _SIZED_FAULTS and not sn.fault_size:
            raise src.error(("sensors", "fault_size"), f"missing; expected one number or k = {k} "
                            f"with fault_kind = {sn.fault_kind!r}",
                            also=(("sensors", "fault_kind"),))
        if sn.fault_kind == "saturation" and min(sn.fault_size) <= 0:
            raise src.error(("sensors", "fault_size"), f"expected the new range, numbers > 0, "
                            f"got {list(sn.fault_size)}", also=(("sensors", "fault_kind"),))
