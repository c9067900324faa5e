"""How far MuJoCo's soft friction lets a squeezed box creep in a static hold (MuJoCo alone).

MuJoCo's friction is a soft constraint: below the friction limit a contact still slides. In a
steady creep the friction rows' reference acceleration -b v balances R f, so the speed is about

    v = R f / b,   R = (1 - d) / d * diag(A) / impratio,   b = 2 / (dmax * solref[0])

per contact point (f its friction force, d solimp's impedance at the penetration, diag(A) MuJoCo's
estimate of the inverse mass the contact sees: 1/m_pad + 1/m_box here); the pyramidal cone mixes
normal and friction rows and creeps faster. Halving solref[0] halves the creep; solimp d = 0.99
instead of about 0.9 divides it by about 10. A controller's slip in a surface grasp is only
meaningful next to that floor, so this module measures it on a rig of its own:

- a box of mass ``mass`` and sides ``size`` (squeezed along y) between two pads, boxes of the
  grasp's pad size and thickness, each on a slide joint along y with a ``motor`` pushing it
  against the box with a constant force ``squeeze_n`` (pad a along +y, pad b along -y); each pad
  has mass ``pad_mass`` along its slide (the mobility along the squeeze axis that enters R);
- gravity along -z, parallel to the pads' surfaces: friction alone holds the box (2 mu squeeze
  against m g; 24 N against 19.6 N for 2 kg, mu 0.6, 20 N);
- the same contact model as the plant (``bimanual.sim.mujoco_model.contact_pair``: two explicit
  pad-box pairs with the settings' cone, impratio, condim, solref, solimp, noslip iterations);
- the box starts welded to the world while the squeeze builds (``settle_s``); the slip is the
  displacement, in each pad's frame, of the box's point at the centre of that pad's surface,
  from the weld's release to ``hold_s`` later (``bimanual.sim.mujoco_plant`` measures a grasp's
  slip the same way).

``creep_table()`` runs the rig for several contact settings (by default the four of
``COMBINATIONS``: pyramidal cone with impratio 1, elliptic with 1, 10, 100) and
``creep_markdown(rows)`` renders the table. ``scenario_creep(setup, squeeze_n)`` runs it with a
scenario's own contact settings, mu, pads, box, gravity and plant step, each pad as mobile as in
the plant (``pad_masses``), so that a controller's slip can be set against the creep of a static
hold with the same parameters. On ``baxter_box`` with surface pads, a static hold of the MuJoCo
plant (the contact-force controller plus a 20 N squeeze) slid 54.3, 21.1, 2.11 and 0.25 mm over
7.5 s for the four default combinations; its rig slides 54.3, 21.0, 2.10 and 0.21 mm.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from typing import Iterable, Sequence

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError
from bimanual.sim.mujoco_model import SOLIMP_TAIL, cone_flag, contact_pair, mujoco
from bimanual.sim.pads import pad_frames
from bimanual.sim.settings import MujocoPlantSettings

#: The contact settings of the default table: (cone, impratio).
COMBINATIONS = (
    {"contact_cone": "pyramidal", "contact_impratio": 1.0},
    {"contact_cone": "elliptic", "contact_impratio": 1.0},
    {"contact_cone": "elliptic", "contact_impratio": 10.0},
    {"contact_cone": "elliptic", "contact_impratio": 100.0},
)


@dataclass(frozen=True)
class CreepRig:
    """The static hold: a box squeezed between two pads on slides, gravity along the pads."""

    mass: float = 2.0  #: [kg] the box
    size: tuple = (0.2, 0.45, 0.2)  #: [m] the box's sides; y is the squeeze axis
    squeeze_n: float = 20.0  #: [N] each pad's constant force on the box
    mu: float = 0.6  #: friction coefficient
    pad_half_size: tuple = (0.03, 0.03)  #: [m] pad half sizes (along x, z)
    pad_thickness: float = 0.01  #: [m] along y
    pad_mass: tuple = (1.0, 1.0)  #: [kg] each pad's mass along its slide (a and b)
    gravity: float = 9.81  #: [m/s^2] along -z
    settle_s: float = 0.5  #: [s] on a weld to the world while the squeeze builds
    hold_s: float = 7.5  #: [s] the static hold after the release
    step_s: float = 2.5e-4  #: [s] MuJoCo's time step


def rig_spec(rig: CreepRig, contact: MujocoPlantSettings) -> "mujoco.MjSpec":
    """The rig's MuJoCo model (see the module docstring)."""
    spec = mujoco.MjSpec()
    spec.modelname = "creep_rig"
    opt = spec.option
    opt.timestep, opt.gravity = float(rig.step_s), [0.0, 0.0, -float(rig.gravity)]
    opt.cone, opt.impratio = cone_flag(contact.contact_cone), float(contact.contact_impratio)
    opt.noslip_iterations = int(contact.contact_noslip_iterations)
    opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)  # as the plant
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    hy, half = 0.5 * rig.size[1], 0.5 * rig.pad_thickness
    box = spec.worldbody.add_body()
    box.name = "box"
    box.add_freejoint().name = "box_free"
    g = box.add_geom()
    g.name, g.type, g.size = "box", int(mujoco.mjtGeom.mjGEOM_BOX), 0.5 * np.asarray(rig.size)
    g.mass, g.contype, g.conaffinity = float(rig.mass), 0, 0
    # the pads overlap the faces by pad_penetration at the start, as the plant's do
    depth = contact.pad_penetration
    for tag, side, m_pad in (("a", -1.0, rig.pad_mass[0]), ("b", 1.0, rig.pad_mass[1])):
        pad = spec.worldbody.add_body()
        pad.name, pad.pos = f"pad_{tag}", [0.0, side * (hy + half - depth), 0.0]
        slide = pad.add_joint()
        slide.name, slide.type = f"slide_{tag}", int(mujoco.mjtJoint.mjJNT_SLIDE)
        slide.axis = [0.0, 1.0, 0.0]
        pg = pad.add_geom()
        pg.name, pg.type = f"pad_{tag}", int(mujoco.mjtGeom.mjGEOM_BOX)
        pg.size = [rig.pad_half_size[0], half, rig.pad_half_size[1]]
        pg.mass, pg.contype, pg.conaffinity = float(m_pad), 0, 0
        motor = spec.add_actuator()
        motor.name, motor.target = f"press_{tag}", slide.name
        motor.trntype, motor.gear[0] = int(mujoco.mjtTrn.mjTRN_JOINT), 1.0
        contact_pair(spec, pg.name, "box", rig.mu, contact)
    weld = spec.add_equality()
    weld.name, weld.type = "fixture", int(mujoco.mjtEq.mjEQ_WELD)
    weld.objtype, weld.name1, weld.name2 = int(mujoco.mjtObj.mjOBJ_BODY), "box", "world"
    weld.solref = list(contact.weld_solref)
    weld.solimp = list(contact.weld_solimp) + list(SOLIMP_TAIL)
    return spec


def _check(rig: CreepRig, contact: MujocoPlantSettings) -> None:
    if not contact.contact_solref[0] >= 2 * rig.step_s - 1e-15:
        raise InvalidArgumentError(f"contact_solref: expected a time constant >= 2 step_s = "
                                   f"{2 * rig.step_s:g} s, got {contact.contact_solref[0]:g} s")
    if not (rig.hold_s > 0 and rig.settle_s >= 0 and rig.squeeze_n > 0 and rig.mass > 0):
        raise InvalidArgumentError(f"CreepRig: expected hold_s > 0, settle_s >= 0, squeeze_n > 0 "
                                   f"and mass > 0, got {rig}")


def static_hold(rig: CreepRig = CreepRig(),
                contact: MujocoPlantSettings = MujocoPlantSettings()) -> dict:
    """One static hold on the rig: its settings and what it measured.

    ``slip_m``: the largest over both pads of the slip after ``hold_s`` [m];
    ``slip_rate_m_per_s``: its growth over the second half of the hold (a creep speed, to scale to
    other durations); ``slip_rad``: the box's rotation since the release; ``normal_force_n``: the
    pads' mean normal force at the end [N]; ``dropped``: a pad lost contact."""
    _check(rig, contact)
    wall0 = time.perf_counter()
    model = rig_spec(rig, contact).compile()
    data = mujoco.MjData(model)
    data.ctrl[:] = [rig.squeeze_n, -rig.squeeze_n]  # pad a along +y, pad b along -y
    box, pads = model.body("box").id, [model.body(f"pad_{t}").id for t in "ab"]
    pad_geoms = [model.geom(f"pad_{t}").id for t in "ab"]
    n_settle, n_hold = round(rig.settle_s / rig.step_s), round(rig.hold_s / rig.step_s)
    for _ in range(n_settle):
        mujoco.mj_step(model, data)
    data.eq_active[:] = 0
    mujoco.mj_forward(model, data)
    # the box's points at the centres of the pads' surfaces, box frame (the pads do not rotate)
    R0, p0 = data.xmat[box].reshape(3, 3).copy(), data.xpos[box].copy()
    faces = [data.xpos[p] + np.array([0.0, s * 0.5 * rig.pad_thickness, 0.0])
             for p, s in zip(pads, (1.0, -1.0))]
    local = [R0.T @ (c - p0) for c in faces]
    pad0 = [data.xpos[p].copy() for p in pads]

    def slip() -> float:
        R, p = data.xmat[box].reshape(3, 3), data.xpos[box]
        return max(float(np.linalg.norm((p + R @ c_o) - (data.xpos[pb] - q0 + c)))
                   for c_o, c, pb, q0 in zip(local, faces, pads, pad0))

    dropped, half = False, n_hold // 2
    for i in range(n_hold):
        mujoco.mj_step(model, data)
        if i == half:
            slip_half = slip()
        if not dropped:
            g = data.contact.geom
            dropped = any(not np.any(g == pg) for pg in pad_geoms)
    mujoco.mj_forward(model, data)
    slip_end = slip()
    force = np.zeros(6)
    normal = 0.0
    for c in range(data.ncon):  # the contact frame's first axis is the normal
        mujoco.mj_contactForce(model, data, c, force)
        normal += force[0]
    return {
        "cone": contact.contact_cone, "impratio": float(contact.contact_impratio),
        "condim": int(contact.contact_condim), "solref": list(contact.contact_solref),
        "solimp": list(contact.contact_solimp),
        "noslip_iterations": int(contact.contact_noslip_iterations),
        "mu": rig.mu, "squeeze_n": rig.squeeze_n, "mass_kg": rig.mass,
        "pad_mass_kg": list(rig.pad_mass), "hold_s": rig.hold_s, "step_s": rig.step_s,
        "slip_m": slip_end,
        "slip_rate_m_per_s": (slip_end - slip_half) / ((n_hold - half - 1) * rig.step_s),
        "slip_rad": float(np.linalg.norm(pin.log3(R0.T @ data.xmat[box].reshape(3, 3)))),
        "normal_force_n": 0.5 * float(normal),  # per pad
        "dropped": bool(dropped),
        "wall_time_s": time.perf_counter() - wall0,
    }


def creep_table(rig: CreepRig = CreepRig(), contact: MujocoPlantSettings = MujocoPlantSettings(),
                combinations: Iterable[dict] = COMBINATIONS) -> list[dict]:
    """One ``static_hold`` row per combination: ``contact`` with the combination's
    ``MujocoPlantSettings`` fields replaced (by default cone and impratio; condim, solref, solimp
    and the rest stay ``contact``'s)."""
    rows = []
    for combination in combinations:
        unknown = set(combination) - set(asdict(contact))
        if unknown:
            raise InvalidArgumentError(f"combinations: expected fields of MujocoPlantSettings, got "
                                       f"{sorted(unknown)}")
        rows.append(static_hold(rig, replace(contact, **combination)))
    return rows


def creep_markdown(rows: Sequence[dict]) -> str:
    """The table as markdown: one line per row."""
    head = ("| cone | impratio | condim | solref | solimp | noslip iterations | slip after the hold "
            "[mm] | creep [mm/s] | rotation [mrad] | normal force [N] | dropped |")
    lines = [head, "|" + " --- |" * 11]
    for r in rows:
        solref, solimp = (", ".join(f"{x:g}" for x in r[k]) for k in ("solref", "solimp"))
        lines.append(
            f"| {r['cone']} | {r['impratio']:g} | {r['condim']} | {solref} | {solimp} | "
            f"{r['noslip_iterations']} | "
            f"{1e3 * r['slip_m']:.3g} | {1e3 * r['slip_rate_m_per_s']:.3g} | "
            f"{1e3 * r['slip_rad']:.3g} | {r['normal_force_n']:.3g} | "
            f"{'yes' if r['dropped'] else 'no'} |")
    if rows:
        r = rows[0]
        lines.append("")
        pads = " and ".join(f"{m:.3g}" for m in r["pad_mass_kg"])
        lines.append(f"A {r['mass_kg']:g} kg box between two pads pressing with {r['squeeze_n']:g} "
                     f"N each, mu {r['mu']:g}, pads of {pads} kg along the squeeze axis; "
                     f"{r['hold_s']:g} s static hold, MuJoCo step {r['step_s']:g} s.")
    return "\n".join(lines) + "\n"


# --- a scenario's static hold --------------------------------------------------------------------
def pad_masses(setup) -> tuple[float, float]:
    """The mass MuJoCo's contact regulariser sees for each pad of ``setup``'s surface grasp [kg]:
    1 / body_invweight0 (translational) of the plant's pad bodies (``MujocoPlant``).

    MuJoCo approximates diag(A) of a contact from constant per-body mobilities computed when the
    model compiles, so the creep speed follows them and not the arms' configuration-dependent
    mass along e (Baxter's hands: 1.52 kg against 0.71 kg along e at q0). A rig pad on a slide
    has the mobility 1 / pad_mass."""
    from bimanual.sim.mujoco_plant import MujocoPlant

    surface = replace(setup, grasp=replace(setup.grasp, contact="surface"))
    plant = MujocoPlant(surface, setup.plant, sticks=False)
    w = plant.model.body_invweight0[plant._pad_bodies, 0]  # (2) [1/kg]
    return float(1.0 / w[0]), float(1.0 / w[1])


def scenario_rig(setup, squeeze_n: float, hold_s: float = 7.5) -> CreepRig:
    """The rig of a surface-grasp setup: its box (the side across the pads on the squeeze axis),
    mass, mu, pads, gravity and plant step, and pads as mobile as the plant's (``pad_masses``)."""
    g = setup.grasp
    if setup.object_size is None:
        raise InvalidArgumentError("setup: expected a box object (object_size) for the creep rig")
    pad_a, _ = pad_frames(setup, g.pad_half_size)
    size = list(setup.object_size)
    across = size.pop(pad_a.face_axis)
    return CreepRig(mass=float(setup.system.object.mass), size=(size[0], across, size[1]),
                    squeeze_n=float(squeeze_n), mu=g.mu, pad_half_size=tuple(g.pad_half_size),
                    pad_thickness=g.pad_thickness, pad_mass=pad_masses(setup),
                    gravity=float(np.linalg.norm(setup.system.gravity)),
                    settle_s=max(g.weld_release_s, 0.5), hold_s=float(hold_s),
                    step_s=float(setup.plant.step_s))


def scenario_creep(setup, squeeze_n: float, hold_s: float = 7.5) -> dict:
    """The static-hold creep with the contact settings of ``setup`` (its [plant.mujoco] and
    [grasp]) and a squeeze of ``squeeze_n`` per pad, over ``hold_s``: one ``static_hold`` row.
    Set a controller's ``slip_max_m`` against ``slip_m`` (or ``slip_rate_m_per_s`` times the time
    after the release)."""
    return static_hold(scenario_rig(setup, squeeze_n, hold_s), setup.plant.mujoco)
