"""The checks of a scenario's [grasp] table against the rest of the file (``bimanual.study.
scenario`` runs them while it reads a file): keys a weld has no use for, a surface grasp's needs
(a box with faces, a URDF robot) and MuJoCo's limits on its pad contacts."""

from __future__ import annotations

from typing import TYPE_CHECKING

from bimanual.sim.settings import GraspSettings, MujocoPlantSettings
from bimanual.study.reader import default_of

if TYPE_CHECKING:
    from bimanual.study.reader import Source
    from bimanual.study.schema import Scenario

MUJOCO_MAX_IMPEDANCE = 0.9999  #: MuJoCo clips solimp's d0 and dmax to this


def present(doc: dict, *names) -> bool:
    """Whether the document writes the key (a table path of names)."""
    node = doc
    for n in names:
        if not isinstance(node, dict) or n not in node:
            return False
        node = node[n]
    return True


#: [grasp] keys that only surface grasps use, and [plant.mujoco] keys of the pad contacts.
_SURFACE_GRASP_KEYS = ("friction_cones", "mu", "pad_half_size", "pad_thickness", "weld_release_s")
_SURFACE_MUJOCO_KEYS = ("temporary_weld", "contact_cone", "contact_impratio", "contact_condim",
                        "contact_solref", "contact_solimp", "contact_torsional_friction",
                        "contact_rolling_friction", "contact_noslip_iterations", "pad_penetration")


def _differs(value, cls, name: str) -> bool:
    """A value other than the field's default (a default written out has no effect either way)."""
    return value != default_of(cls.__dataclass_fields__[name])


def check_grasp(s: Scenario, doc: dict, src: Source) -> None:
    g, p = s.grasp, s.plant
    m = p.mujoco
    contact = ("grasp", "contact")
    if not g.f_min <= g.f_max:
        raise src.error(("grasp", "f_min"), f"expected at most f_max = {g.f_max:g} N, got "
                        f"{g.f_min:g} N", also=(("grasp", "f_max"),))
    if g.contact == "rigid":
        for name in _SURFACE_GRASP_KEYS:
            if present(doc, "grasp", name) and _differs(getattr(g, name), GraspSettings, name):
                raise src.error(("grasp", name), "has no effect with contact = 'rigid' (a weld "
                                "has no pad, friction or release); set contact = 'surface' or "
                                "remove it", also=(contact,))
        for name in () if s.robot.floating_base else _SURFACE_MUJOCO_KEYS:  # else: the floor's
            if present(doc, "plant", "mujoco", name) and _differs(getattr(m, name),
                                                                    MujocoPlantSettings, name):
                raise src.error(("plant", "mujoco", name), "has no effect with [grasp] contact = "
                                "'rigid' (it sets the pads' contacts); remove it", also=(contact,))
        return
    if s.robot.builtin is not None:
        raise src.error(contact, f"expected 'rigid' with builtin = {s.robot.builtin!r} (the "
                        f"planar object has no faces for pads), got 'surface'",
                        also=(("robot", "builtin"),))
    if s.object is not None and s.object.size is None:
        raise src.error(contact, "'surface' expects [object] size (a box whose faces the pads "
                        "press), got an inertia only", also=(("object", "inertia"),))
    if m.contact_condim < 4 and present(doc, "plant", "mujoco", "contact_torsional_friction"):
        raise src.error(("plant", "mujoco", "contact_torsional_friction"), f"has no effect with "
                        f"contact_condim = {m.contact_condim} (torsional friction needs 4 or 6)",
                        also=(("plant", "mujoco", "contact_condim"),))
    if m.contact_condim < 6 and present(doc, "plant", "mujoco", "contact_rolling_friction"):
        raise src.error(("plant", "mujoco", "contact_rolling_friction"), f"has no effect with "
                        f"contact_condim = {m.contact_condim} (rolling friction needs 6)",
                        also=(("plant", "mujoco", "contact_condim"),))
    if p.type == "mujoco" and m.contact_solref[0] < 2 * p.step_s:
        raise src.error(("plant", "mujoco", "contact_solref"), f"expected a time constant >= 2 "
                        f"step_s = {2 * p.step_s:g} s (MuJoCo's stability limit), got "
                        f"{m.contact_solref[0]:g} s", also=(("plant", "step_s"), ("plant", "type")))
    if max(m.contact_solimp[:2]) > MUJOCO_MAX_IMPEDANCE:
        raise src.error(("plant", "mujoco", "contact_solimp"), f"expected d0 and dmax <= "
                        f"{MUJOCO_MAX_IMPEDANCE} (MuJoCo clips larger values), got "
                        f"{list(m.contact_solimp)}")
    if not m.pad_penetration < g.pad_thickness:
        raise src.error(("plant", "mujoco", "pad_penetration"), f"expected less than [grasp] "
                        f"pad_thickness = {g.pad_thickness:g} m, got {m.pad_penetration:g} m",
                        also=(("grasp", "pad_thickness"),))
