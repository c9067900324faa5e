"""MuJoCo's model of a setup: the robot from its own URDF, the object a free body welded to both
hands, or held between two pads by friction.

The model is built from the scenario's URDF (robot and controller share only the file):

- the URDF is rewritten for MuJoCo's importer: ``package://`` paths point into the
  example-robot-data share folder, ``.dae`` meshes (no decoder) are dropped, locked joints become
  fixed joints with their locked value baked into the joint origin, and
  ``<mujoco><compiler fusestatic="false" discardvisual="false" strippath="false"/></mujoco>`` keeps
  the fixed-joint frames (the hands) as bodies of their own; a built-in system without a URDF is
  copied body by body from its Pinocchio model;
- joint damping, armature, friction loss and limits are removed (the controller's model has none;
  the system's viscous damping is set back explicitly); no geom of the robot collides with
  anything (contype = conaffinity = 0): no self-collisions;
- the object is a free body at its CoM with the object's mass and inertia; a site on each hand at
  the grasp frame and a site on the object at each grasp placement;
- one ``motor`` actuator (gear 1, unlimited) per free joint: the controller's torque;
- a six-axis force/torque sensor at each wrist: a site ``ft_a`` / ``ft_b`` at the frame of the
  body beyond the sensor (``[sensors] ft_link_a/b``; by default the first body on the path from
  the hand's body towards the root whose parent has a joint: Baxter's ``*_hand_link``, which
  carries the gripper base, the fingers and the grasp frame; the planar system's last link), and
  a ``force`` and a ``torque`` sensor on it (``ft_a_force``, ``ft_a_torque``). Welds and pads
  attach beyond it (to the hand's body or a body fixed to it). ``bimanual.sim.mujoco_plant``
  turns the reading into lambda_i;
- the plant's imperfections ([plant]): joint Coulomb friction (``frictionloss``) and viscous
  friction added to the joints' damping; the controller's model knows neither.

How the hands hold the object ([grasp] contact):

- ``rigid``: contacts are disabled; two ``weld`` equalities (site to site, torquescale 1) with
  ``weld_solref`` / ``weld_solimp``;
- ``surface``: a massless pad body fixed to each hand at the grasp frame (``bimanual.sim.pads``),
  its box geom between the hand and the object's face, overlapping the face by
  ``pad_penetration``; the object a box geom of its size. Exactly two contact pairs exist, pad a -
  object and pad b - object (explicit ``<pair>`` elements with mu, condim, solref, solimp; every
  geom has contype = conaffinity = 0, so MuJoCo generates no other contact). The scene has no floor
  or table: a dropped object falls. Temporary welds (``temporary_weld``: both hands to the object,
  site to site, or the object to the world) hold the object until the plant releases them at
  ``weld_release_s`` (``data.eq_active``); no other weld exists.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError, TaskSpace
from bimanual.sim.pads import pad_frames
from bimanual.sim.settings import GraspSettings, MujocoPlantSettings, PlantSettings, SensorSettings
from bimanual.sim.spatial import quaternion_wxyz
from bimanual.systems import example_robot_data_dir, to_pinocchio

os.environ.setdefault("MUJOCO_GL", "osmesa")  # offscreen rendering without a display
try:
    import mujoco
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("the MuJoCo plant needs MuJoCo: pip install mujoco==4.0.1") from e

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
         "JointModelRZ": (0.0, 0.0, 1.0)}
_OFF = int(mujoco.mjtLimited.mjLIMITED_FALSE)


def _bake_locked_joint(joint: ET.Element, value: float) -> None:
    """Turn a URDF joint into a fixed joint at ``value`` (rotation or shift baked into its origin)."""
    kind = joint.get("type")
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
    R = pin.rpy.rpyToMatrix(*[float(x) for x in origin.get("rpy", "0 0 0").split()])
    axis_el = joint.find("axis")
    axis = np.array([float(x) for x in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()])
    axis = axis / np.linalg.norm(axis)
    if kind in ("revolute", "continuous"):
        R = R @ pin.exp3(value * axis)
    elif kind == "prismatic":
        xyz = xyz + R @ (value * axis)
    joint.set("type", "fixed")
    origin.set("xyz", " ".join(f"{x:.17g}" for x in xyz))
    origin.set("rpy", " ".join(f"{float(x):.17g}" for x in pin.rpy.matrixToRpy(R)))
    for tag in ("limit", "axis", "dynamics", "mimic", "safety_controller"):
        for el in joint.findall(tag):
            joint.remove(el)


def mujoco_urdf(urdf_path: Path, locked: dict[str, float]) -> str:
    """The URDF's text rewritten for MuJoCo's importer (see the module docstring)."""
    share = example_robot_data_dir().parent.parent  # .../share
    root = ET.parse(urdf_path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in list(link.findall(tag)):
                mesh = el.find("geometry/mesh")
                if mesh is not None and mesh.get("filename", "").lower().endswith(".dae"):
                    link.remove(el)
                elif mesh is not None:
                    fn = mesh.get("filename")
                    if fn.startswith("package://"):
                        mesh.set("filename", str(share / fn[len("package://"):]))
                    elif not Path(fn).is_absolute():
                        mesh.set("filename", str((urdf_path.parent / fn).resolve()))
    for joint in root.iter("joint"):
        if joint.get("name") in locked:
            _bake_locked_joint(joint, locked[joint.get("name")])
    for el in root.findall("mujoco"):
        root.remove(el)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="false", strippath="false",
                  balanceinertia="false")
    return ET.tostring(root, encoding="unicode")


def body_name(joint_name: str) -> str:
    return f"{joint_name}_body"


def _set_inertia(body, mass: float, I: np.ndarray, com=np.zeros(3)) -> None:
    body.mass = float(mass)
    body.ipos = np.asarray(com, dtype=float)
    body.iquat = np.array([1.0, 0.0, 0.0, 0.0])
    body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    body.explicitinertial = True


def spec_from_pinocchio(model) -> "mujoco.MjSpec":
    """A MuJoCo model of a Pinocchio model of revolute joints: one body per joint, its placement,
    inertia and hinge axis copied (for built-in systems that have no URDF)."""
    spec = mujoco.MjSpec()
    bodies = {0: spec.worldbody}
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind in _AXES:
            axis = np.array(_AXES[kind])
        elif kind == "JointModelRevoluteUnaligned":
            axis = np.asarray(model.joints[j].extract().axis)
        else:
            raise InvalidArgumentError(f"joint {model.names[j]!r}: expected a revolute joint, got {kind}")
        M = model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body()
        body.name = body_name(model.names[j])
        body.pos, body.quat = M.translation, quaternion_wxyz(M.rotation)
        inertia = model.inertias[j]
        _set_inertia(body, inertia.mass, np.asarray(inertia.inertia), inertia.lever)
        hinge = body.add_joint()
        hinge.name, hinge.type, hinge.axis = model.names[j], int(mujoco.mjtJoint.mjJNT_HINGE), axis
        bodies[j] = body
    return spec


def _site(body, name: str, placement=None, rgba=None):
    site = body.add_site()
    site.name = name
    if placement is not None:
        site.pos, site.quat = np.asarray(placement)[:3, 3], quaternion_wxyz(np.asarray(placement)[:3, :3])
    site.size = [0.01, 0.01, 0.01]
    if rgba is not None:
        site.rgba = rgba
    return site


def _no_collision(geom) -> None:
    geom.contype, geom.conaffinity = 0, 0
    geom.mass, geom.density = 0.0, 0.0


def add_sticks(spec) -> None:
    """Visual capsules from each body to its children and sites (the .dae meshes were dropped)."""
    for body in spec.bodies:
        if body.name in ("world", "object") or body.name.startswith("pad_"):
            continue
        for p in [np.asarray(c.pos, dtype=float) for c in body.bodies] + [
                np.asarray(st.pos, dtype=float) for st in body.sites]:
            if np.linalg.norm(p) < 1e-3:
                continue
            g = body.add_geom()
            g.type = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
            g.fromto = np.concatenate([np.zeros(3), p])
            g.size, g.rgba, g.group = [0.02, 0, 0], [0.35, 0.45, 0.6, 1.0], 1
            _no_collision(g)


#: Geom colours: pads, the object.
PAD_RGBA = (0.15, 0.15, 0.15, 1.0)
OBJECT_RGBA = (0.85, 0.6, 0.25, 0.8)
#: solimp's last two entries (midpoint, power): MuJoCo's defaults.
SOLIMP_TAIL = (0.5, 2.0)


def cone_flag(cone: str) -> int:
    return int(getattr(mujoco.mjtCone, f"mjCONE_{cone.upper()}"))


def contact_pair(spec, geom1: str, geom2: str, mu: float, m: MujocoPlantSettings):
    """An explicit contact pair with the settings' friction, condim, solref and solimp."""
    pair = spec.add_pair()
    pair.name, pair.geomname1, pair.geomname2 = f"{geom1}_{geom2}", geom1, geom2
    pair.condim = int(m.contact_condim)
    torsion, rolling = m.contact_torsional_friction, m.contact_rolling_friction
    pair.friction = [mu, mu, torsion, rolling, rolling]
    pair.solref = list(m.contact_solref)
    pair.solimp = list(m.contact_solimp) + list(SOLIMP_TAIL)
    return pair


def add_weld(spec, name: str, objtype, name1: str, name2: str, solref, solimp):
    eq = spec.add_equality()
    eq.name, eq.type, eq.objtype = name, int(mujoco.mjtEq.mjEQ_WELD), int(objtype)
    eq.name1, eq.name2 = name1, name2
    eq.solref = list(solref)
    eq.solimp = list(solimp) + list(SOLIMP_TAIL)  # eq.data keeps its default: torquescale 1
    return eq


def per_joint(values, n: int, name: str) -> np.ndarray:
    """(n) a setting given as nothing (0), one number for every joint, or one number per joint."""
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size not in (0, 1, n):
        raise InvalidArgumentError(f"{name}: expected one number or {n} (one per joint), got "
                                   f"{values.size}")
    values = np.zeros(n) if values.size == 0 else np.broadcast_to(values, (n,)).copy()
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise InvalidArgumentError(f"{name}: expected finite numbers >= 0, got {values.tolist()}")
    return values


def ft_body(spec, hand_body, link: str, tag: str):
    """The body beyond wrist sensor ``tag``: the link named ``link``, which must be the hand's
    body or one of its ancestors; empty: the first body from the hand's towards the root whose
    parent has a joint (see the module docstring)."""
    chain, b = [], hand_body
    while b is not None and b.name != "world":
        chain.append(b)
        b = b.parent
    if link:
        for b in chain:
            if b.name == link:
                return b
        raise InvalidArgumentError(f"[sensors] ft_link_{tag}: expected a body on the path from "
                                   f"hand {tag}'s body to the root {[c.name for c in chain]}, got "
                                   f"{link!r}")
    b = hand_body
    while b.parent is not None and b.parent.name != "world" and not b.parent.joints:
        b = b.parent
    return b


def _add_ft_sensor(spec, body, tag: str) -> None:
    _site(body, f"ft_{tag}", rgba=[0.2, 0.7, 0.2, 1.0])  # the body's frame: the joint to its parent
    for kind in ("force", "torque"):
        sensor = spec.add_sensor()
        sensor.name = f"ft_{tag}_{kind}"
        sensor.type = int(getattr(mujoco.mjtSensor, f"mjSENS_{kind.upper()}"))
        sensor.objtype, sensor.objname = int(mujoco.mjtObj.mjOBJ_SITE), f"ft_{tag}"


def build_spec(setup, step_s: float, m: MujocoPlantSettings | None = None,
               sticks: bool = True, plant: PlantSettings | None = None) -> "mujoco.MjSpec":
    """The MuJoCo model of ``setup`` (a ``bimanual.sim.setup.Setup``; its ``grasp`` chooses welds or
    pads, its ``sensors`` the wrist sensors' bodies) with the plant settings ``m`` and the joint
    friction of ``plant`` (default: the setup's), see the module docstring."""
    m = m if m is not None else MujocoPlantSettings()
    plant = plant if plant is not None else (getattr(setup, "plant", None) or PlantSettings())
    sensors = getattr(setup, "sensors", None) or SensorSettings()
    grasp = getattr(setup, "grasp", None) or GraspSettings()
    surface = grasp.contact == "surface"
    system = setup.system
    if setup.urdf is not None:
        locked = {j: float(v) for j, v in setup.q_locked.items()}
        spec = mujoco.MjSpec.from_string(mujoco_urdf(Path(setup.urdf), locked))
    else:
        spec = spec_from_pinocchio(to_pinocchio(system))
    spec.modelname = setup.name
    opt = spec.option
    opt.timestep = float(step_s)
    opt.gravity = np.asarray(system.gravity, dtype=float)
    # No silent reset to the initial state when the accelerations blow up (the plant reports that
    # as a divergence instead); no contacts at all with welded hands.
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    floating = bool(system.has_floating_base)
    if not surface and not floating:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    if surface or floating:
        opt.cone, opt.impratio = cone_flag(m.contact_cone), float(m.contact_impratio)
        opt.noslip_iterations = int(m.contact_noslip_iterations)
    opt.jacobian = int(mujoco.mjtJacobian.mjJAC_DENSE)
    opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
    for j in spec.joints:
        j.damping = np.zeros(3)  # (3) in MuJoCo 4: damping, then nonlinear terms
        j.armature, j.frictionloss, j.limited, j.actfrclimited = 0.0, 0.0, _OFF, _OFF
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    joints = list(system.joint_names)[1 if floating else 0:]  # 1-DoF joints (not the free flyer)
    n = len(joints)
    damping = np.asarray(system.damping, dtype=float)[6 if floating else 0:]  # (n)
    viscous = per_joint(plant.joint_friction_viscous, n, "joint_friction_viscous")  # [N m s/rad]
    coulomb = per_joint(plant.joint_friction_coulomb, n, "joint_friction_coulomb")  # (nv) [N m]
    for i, jn in enumerate(joints):
        if spec.joint(jn) is None:
            raise InvalidArgumentError(f"joint {jn!r}: not in the MuJoCo model of {setup.urdf}")
        spec.joint(jn).damping = np.array([damping[i] + viscous[i], 0.0, 0.0])
        spec.joint(jn).frictionloss = float(coulomb[i])
        act = spec.add_actuator()
        act.name, act.target, act.trntype = f"motor_{jn}", jn, int(mujoco.mjtTrn.mjTRN_JOINT)
        act.gear[0] = 1.0
        act.ctrllimited, act.forcelimited = _OFF, _OFF
    # Hand sites: the Pinocchio frame's placement in its parent body. With fusestatic off a URDF
    # link is a MuJoCo body whose frame is the link frame.
    robot = to_pinocchio(system)
    hands = {}
    for frame_name, tag in ((system.frame_a, "a"), (system.frame_b, "b")):
        body, placement = spec.body(frame_name), None
        if body is None or setup.urdf is None:  # a frame on a joint's body
            frame = robot.frames[robot.getFrameId(frame_name)]
            body = spec.body(body_name(robot.names[frame.parentJoint]))
            placement = frame.placement.homogeneous
        if body is None:
            raise InvalidArgumentError(f"frame {frame_name!r}: expected a URDF link (a MuJoCo body) "
                                       "of that name")
        _site(body, f"hand_{tag}", placement, rgba=[0.9, 0.2, 0.2, 1.0])
        hands[tag] = (body, np.eye(4) if placement is None else np.asarray(placement))
        _add_ft_sensor(spec, ft_body(spec, body, getattr(sensors, f"ft_link_{tag}"), tag), tag)
    obj = system.object
    ga, gb = np.asarray(obj.grasp_a), np.asarray(obj.grasp_b)
    ob = spec.worldbody.add_body()
    ob.name = "object"
    ob.pos, ob.quat = setup.T_o0[:3, 3], quaternion_wxyz(setup.T_o0[:3, :3])
    I = np.asarray(obj.inertia, dtype=float)
    if system.task_space == TaskSpace.PLANAR:
        # A planar object has only I_zz; out-of-plane moments never act (the welds keep the
        # motion planar), so give MuJoCo a valid body: I_xx = I_yy = I_zz.
        I = np.eye(3) * I[2, 2]
    _set_inertia(ob, obj.mass, I)  # the body frame is the CoM frame
    ob.add_freejoint().name = "object_free"
    for G, tag in ((ga, "a"), (gb, "b")):
        _site(ob, f"object_{tag}", G)
    size = setup.object_size
    if size is None:  # draw a slab between the grasp points
        size = (max(abs(ga[0, 3] - gb[0, 3]), 0.05), max(abs(ga[1, 3] - gb[1, 3]), 0.05), 0.05)
    g = ob.add_geom()
    g.name, g.type = "object_box", int(mujoco.mjtGeom.mjGEOM_BOX)
    g.size, g.rgba = 0.5 * np.array(size), list(OBJECT_RGBA)
    _no_collision(g)  # surface grasps: it touches the pads through its pairs only
    site = int(mujoco.mjtObj.mjOBJ_SITE)
    if not surface:
        for tag in ("a", "b"):
            add_weld(spec, f"weld_{tag}", site, f"hand_{tag}", f"object_{tag}", m.weld_solref,
                     m.weld_solimp)
    else:
        g.friction = [grasp.mu, m.contact_torsional_friction, m.contact_rolling_friction]
        _add_pads(spec, setup, grasp, m, hands)
        if m.temporary_weld == "hands":
            for tag in ("a", "b"):
                add_weld(spec, f"weld_{tag}", site, f"hand_{tag}", f"object_{tag}", m.weld_solref,
                         m.weld_solimp)
        else:  # the object on a fixture: welded to the world where it starts
            add_weld(spec, "weld_world", mujoco.mjtObj.mjOBJ_BODY, "object", "world",
                     m.weld_solref, m.weld_solimp)
    if floating:  # a free joint, the floor and the contacts' geoms (bimanual.sim.mujoco_floor)
        from bimanual.sim.mujoco_floor import add_floor

        add_floor(spec, setup, m, contact_pair)
    if sticks:
        add_sticks(spec)
    return spec


def _add_pads(spec, setup, grasp: GraspSettings, m: MujocoPlantSettings, hands: dict) -> None:
    """A pad body on each hand at the grasp frame, its box geom pressing the object's face."""
    if not m.pad_penetration < grasp.pad_thickness:
        raise InvalidArgumentError(f"[plant.mujoco] pad_penetration: expected less than [grasp] "
                                   f"pad_thickness = {grasp.pad_thickness:g} m, got "
                                   f"{m.pad_penetration:g} m")
    q0 = np.asarray(setup.q0)
    T_hands = [np.asarray(T) for T in setup.system.hand_poses(q0)]
    for pad, T_hand in zip(pad_frames(setup, grasp.pad_half_size), T_hands):
        body, placement = hands[pad.name]  # the hand frame in the MuJoCo body
        X = placement @ np.linalg.inv(T_hand) @ pad.T  # the pad frame in the MuJoCo body
        pb = body.add_body()
        pb.name = f"pad_{pad.name}"
        pb.pos, pb.quat = X[:3, 3], quaternion_wxyz(X[:3, :3])
        geom = pb.add_geom()
        geom.name, geom.type = f"pad_{pad.name}", int(mujoco.mjtGeom.mjGEOM_BOX)
        half = 0.5 * grasp.pad_thickness
        geom.size = [grasp.pad_half_size[0], grasp.pad_half_size[1], half]
        geom.pos = [0.0, 0.0, pad.face_distance + m.pad_penetration - half]
        geom.rgba = list(PAD_RGBA)
        geom.friction = [grasp.mu, m.contact_torsional_friction, m.contact_rolling_friction]
        _no_collision(geom)
        contact_pair(spec, geom.name, "object_box", grasp.mu, m)
