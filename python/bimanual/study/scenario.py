"""Scenario files: read, override, check, and turn into the ``Setup`` of one run.

A scenario is a TOML file (the standard library's ``tomllib``, or ``tomli`` before Python 3.11;
nothing in it is executed). Its keys, defaults and units are in ``bimanual.study.schema``; the
commented examples are ``scenarios/*.toml``::

    s = load_scenario("scenarios/baxter_box.toml", ["plant.type=mujoco",
                                                      "plant.mujoco.weld_solref=[0.001, 1.0]"])
    setup = build(s)            # bimanual.sim.setup.Setup: system, q0, reference, settings

An override ``section.key=value`` (``bimanual simulate FILE --set section.key=value``) takes its
value in TOML syntax (a bare word such as ``mujoco`` is a string) and is applied to the document
before it is checked, so it is checked exactly like the file. Every mistake raises
``ScenarioError`` naming the file (and the override), the key, what was expected and what was
received. A key that has no effect in the chosen mode is an error that says so: the model-free
controller has no posture task; the built-in planar system has its own object, frames and gravity;
a welded grasp ([grasp] contact = "rigid") has no pads, friction or release, so the keys of surface
grasps are refused with it when they differ from their defaults (a written default is harmless,
so ``--set grasp.contact=rigid`` still compares a friction scenario with welds; f_min and f_max
bound the normal force of either kind of grasp). ``[plant.pinocchio]`` and ``[plant.mujoco]`` may
both appear: ``[plant] type`` picks the one used; the Pinocchio plant welds the hands to the
object whatever [grasp] contact says (the controller still applies its contact model).
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from typing import List, Sequence

import numpy as np
import pinocchio as pin

from bimanual._core import (
    BimanualError,
    ObjectModel,
    PlanarPaperParameters,
    SystemModel,
    TaskSpace,
)
from bimanual.study.overrides import apply_overrides, parse_override
from bimanual.sim.plant import MAX_SUBSTEPS, substeps
from bimanual.study.grasp_checks import MUJOCO_MAX_IMPEDANCE, check_grasp as _check_grasp
from bimanual.study.grasp_checks import present as _present
from bimanual.study.reader import ScenarioError, Source, read_table, show, tomllib
from bimanual.study.sensor_checks import check_against_system, check_sensors as _check_sensors
from bimanual.study.standing import check_contacts, floating_system, initial_configuration
from bimanual.study.schema import BUILTINS, ERD_PREFIX, MOVED_KEYS, SETTINGS_DOMAINS, Scenario
from bimanual.systems import example_robot_data_dir, paper_planar_system

__all__ = ["ScenarioError", "Scenario", "load_scenario", "read_scenario", "parse_override",
           "apply_overrides", "build", "check_waypoints_reach", "resolve_urdf", "facts"]

REACH_TOLERANCE_M = 1e-4  #: a waypoint whose hands IK cannot bring closer than this is out of reach
_BUILTIN_ROBOT_KEYS = ("builtin", "variant")
_BUILTIN_TRAJECTORY_KEYS = ("corners", "duration_s", "closed")


# --- reading --------------------------------------------------------------------------------------
def read_document(path, what: str = "a scenario file") -> dict:
    """The TOML document of a file; every reading failure is a ScenarioError naming the file
    (``what`` it should have been)."""
    path = Path(path)

    def fail(message: str) -> ScenarioError:
        return ScenarioError(f"{path}: {message}")

    try:
        kind = "folder" if path.is_dir() else "file" if path.is_file() else None
        data = path.read_bytes() if kind == "file" else b""
    except (OSError, ValueError) as e:  # no permission, a name too long, a NUL in the name
        raise fail(f"cannot be read: {getattr(e, 'strerror', None) or e}") from None
    if kind is None:
        raise fail(f"does not exist; expected {what} (TOML)")
    if kind == "folder":
        raise fail(f"is a folder; expected {what} (TOML)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise fail(f"not UTF-8 text: byte 0x{data[e.start]:02x} on line {line} (TOML files are "
                   f"UTF-8)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        # tomllib says where, not what: quote the line (a repeated key names itself there)
        line = re.search(r"at line (\d+)", str(e))
        lines = text.splitlines()
        quoted = (f": {lines[int(line.group(1)) - 1].strip()[:80]!r}"
                  if line and 0 < int(line.group(1)) <= len(lines) else "")
        raise fail(f"not valid TOML: {e}{quoted}") from None
    except RecursionError:
        raise fail("not valid TOML: arrays or tables nested too deeply") from None


def load_scenario(path, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and check a scenario file (the robot-dependent checks are in ``build``).

    overrides: ``section.key=value`` strings (see ``parse_override``), applied in order."""
    path = Path(path)
    return read_scenario(read_document(path), path, overrides)


def read_scenario(doc: dict, path, overrides: Sequence[str] = ()) -> Scenario:
    """The checked Scenario of a TOML document read from ``path`` (named in errors; relative URDF
    paths start there). ``doc`` is not modified."""
    path = Path(path)
    doc, applied = apply_overrides(doc, overrides, path)
    src = Source(path, applied, SETTINGS_DOMAINS, MOVED_KEYS)
    s = read_table(Scenario, doc, (), src)
    s = replace(s, name=s.name or path.stem, path=path, overrides=tuple(applied.items()))
    _check(s, doc, src)
    return s


# --- checks of several keys, and keys that have no effect -----------------------------------------
def resolve_urdf(s: Scenario) -> Path:
    """The URDF file of a scenario: example-robot-data's, or a path relative to the file."""
    text = s.robot.urdf
    if text.startswith(ERD_PREFIX):
        return example_robot_data_dir() / text[len(ERD_PREFIX):]
    candidate = Path(text)
    return candidate if candidate.is_absolute() else Path(s.path).parent / candidate


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def _check(s: Scenario, doc: dict, src: Source) -> None:
    if _present(doc, "name") and (not _NAME.fullmatch(s.name) or ".." in s.name):
        raise src.error(("name",), f"expected a plain name (letters, digits, '_', '-', '.'; it "
                        f"names the output folder results/<name>), got {s.name!r}")
    if s.robot.builtin is not None:
        _check_builtin(s, doc, src)
    else:
        _check_urdf_robot(s, doc, src)
        check_contacts(s, doc, src)
    r = s.robot
    for j in r.q_locked:
        if j not in r.locked_joints:
            raise src.error(("robot", "q_locked"), f"joint {j!r} is not in locked_joints "
                            f"{list(r.locked_joints)}", also=(("robot", "locked_joints"),))
    c, p = s.controller, s.plant
    if c.type == "model_free":
        for name in ("posture_kp", "posture_kd"):
            if _present(doc, "controller", name) and getattr(c, name) != 0:
                raise src.error(("controller", name), "has no effect with type = 'model_free' "
                                "(the model-free controller has no posture task); remove it or "
                                "set it to 0", also=(("controller", "type"),))
        for name, default in (("squeeze_des", ()), ("torque_limits", "none")):
            if _present(doc, "controller", name) and getattr(c, name) != default:
                raise src.error(("controller", name), "has no effect with type = 'model_free' "
                                "(the model-free controller has no squeeze setpoint or limits); "
                                "remove it", also=(("controller", "type"),))
        if c.cost != "torque":
            raise src.error(("controller", "cost"), f"expected 'torque' with type = 'model_free' "
                            f"(the model-free controller minimises the torque, eq. (13)), got "
                            f"{c.cost!r}", also=(("controller", "type"),))
    k = 3 if s.planar else 6  # the built-in system is planar, a URDF robot spatial
    if len(c.squeeze_des) > k:
        raise src.error(("controller", "squeeze_des"), f"expected at most k = {k} internal-force "
                        f"coordinates (squeeze first), got {len(c.squeeze_des)}")
    if c.type == "model_free":
        pass
    elif _present(doc, "controller", "model_free"):
        raise src.error(("controller", "model_free"), f"has no effect with [controller] type = "
                        f"{c.type!r}; it is used when type = 'model_free'", table=True,
                        also=(("controller", "type"),))
    if _present(doc, "run", "horizon_s") and _present(doc, "trajectory", "settle_s"):
        raise src.error(("trajectory", "settle_s"), "has no effect with [run] horizon_s (it only "
                        "lengthens the default horizon); remove one", also=(("run", "horizon_s"),))
    if substeps(c.rate_hz, p.step_s) < 1:
        raise src.error(("plant", "step_s"), f"expected a step that divides the control period "
                        f"1/{c.rate_hz:g} s, got {p.step_s:g} s", also=(("controller", "rate_hz"),))
    if substeps(c.rate_hz, p.step_s) > MAX_SUBSTEPS:
        raise src.error(("plant", "step_s"), f"expected at most {MAX_SUBSTEPS} plant steps per "
                        f"control period 1/{c.rate_hz:g} s, got {substeps(c.rate_hz, p.step_s)}",
                        also=(("controller", "rate_hz"),))
    solref, solimp = p.mujoco.weld_solref, p.mujoco.weld_solimp
    if p.type == "mujoco" and solref[0] < 2 * p.step_s:
        raise src.error(("plant", "mujoco", "weld_solref"), f"expected a time constant >= 2 step_s "
                        f"= {2 * p.step_s:g} s (MuJoCo's stability limit), got {solref[0]:g} s",
                        also=(("plant", "step_s"), ("plant", "type")))
    if max(solimp[:2]) > MUJOCO_MAX_IMPEDANCE:
        raise src.error(("plant", "mujoco", "weld_solimp"), f"expected d0 and dmax <= "
                        f"{MUJOCO_MAX_IMPEDANCE} (MuJoCo clips larger values), got {list(solimp)}")
    _check_grasp(s, doc, src)
    _check_sensors(s, src)


def _check_builtin(s: Scenario, doc: dict, src: Source) -> None:
    what = f"with builtin = {s.robot.builtin!r}"
    for name in doc.get("robot", {}):
        if name not in _BUILTIN_ROBOT_KEYS:
            raise src.error(("robot", name), f"has no effect {what} (the built-in system and its "
                            f"variant fix the robot); remove it")
    if "object" in doc:
        raise src.error(("object",), f"has no effect {what} (the built-in system carries its own "
                        f"object); remove the table", table=True)
    t = s.trajectory
    if _present(doc, "trajectory", "waypoints"):
        raise src.error(("trajectory", "waypoints"), f"has no effect {what}; the built-in system "
                        f"follows planar corners (corners, duration_s, closed)")
    if len(t.corners) < 2:
        raise src.error(("trajectory", "corners"), f"expected a list of >= 2 corners [x, y, "
                        f"theta_deg], got {show([list(c) for c in t.corners])}")
    if t.closed and np.allclose(t.corners[0], t.corners[-1]):
        raise src.error(("trajectory", "corners"), "the last corner repeats the first; with "
                        "closed = true the trajectory returns to the first corner by itself")
    if t.duration_s is None:
        raise src.error(("trajectory", "duration_s"), "missing; expected a positive number [s]")


def _check_urdf_robot(s: Scenario, doc: dict, src: Source) -> None:
    r, t = s.robot, s.trajectory
    if r.urdf is None:
        raise src.error(("robot",), f"expected 'urdf' (a URDF file) or 'builtin' (one of "
                        f"{list(BUILTINS)})", table=True)
    if _present(doc, "robot", "variant"):
        raise src.error(("robot", "variant"), "has no effect with a URDF robot (it chooses the "
                        "parameters of a built-in system); remove it")
    for name in ("frame_a", "frame_b"):
        if getattr(r, name) is None:
            raise src.error(("robot", name), "missing; expected the name of a grasp frame")
    urdf = resolve_urdf(s)
    if not urdf.is_file():
        raise src.error(("robot", "urdf"), f"expected a URDF file, {urdf} does not exist (use a path "
                        f"relative to the scenario file or '{ERD_PREFIX}<robot>_description/urdf/"
                        f"<file>.urdf')")
    for name in _BUILTIN_TRAJECTORY_KEYS:
        if _present(doc, "trajectory", name):
            raise src.error(("trajectory", name), "has no effect with a URDF robot (it belongs to "
                            "the built-in planar system); use [[trajectory.waypoints]]")
    if not t.waypoints:
        got = ", got []" if _present(doc, "trajectory", "waypoints") else ""
        raise src.error(("trajectory", "waypoints"), f"{'' if got else 'missing; '}expected a "
                        f"non-empty list of tables [[trajectory.waypoints]]{got}")
    o = s.object
    if o is None:
        raise src.error(("object",), "missing; expected a table with mass and size (or inertia)",
                        table=True)
    if (o.size is None) == (o.inertia is None):
        raise src.error(("object", "size"), "expected exactly one of 'size' (a solid box [m]) and "
                        "'inertia' (3x3 about the CoM [kg m^2])", also=(("object", "inertia"),))
    if o.inertia is not None:
        inertia = np.array(o.inertia)
        if not np.allclose(inertia, inertia.T, atol=1e-12):
            raise src.error(("object", "inertia"), f"expected a symmetric matrix, got "
                                                   f"{inertia.tolist()}")
        smallest = np.linalg.eigvalsh(inertia)[0]
        if smallest <= 0:
            raise src.error(("object", "inertia"), f"expected a positive definite matrix, smallest "
                                                   f"eigenvalue {smallest:.3g}")


def facts(s: Scenario) -> dict:
    """What a report says about the file itself: name, file, robot, frames, locked joints, the
    trajectory in words (``bimanual.report.scenario_markdown``)."""
    t = s.trajectory
    out = {"name": s.name, "file": str(s.path)}
    # the settings of the plant not chosen: read and checked, kept for --plant, not used
    other = "mujoco" if s.plant.type == "pinocchio" else "pinocchio"
    out["unused_tables"] = [f"[plant.{other}]"] if _present(read_document(s.path), "plant", other) else []
    if s.robot.builtin is not None:
        sides = len(t.corners) if t.closed else len(t.corners) - 1
        out.update(robot=f"{s.robot.builtin} (built in, variant {s.robot.variant})",
                   trajectory=f"{sides} planar quintic sides through {len(t.corners)} corners"
                              + (", closed" if t.closed else ""))
    else:
        out.update(robot=resolve_urdf(s).name, frames=(s.robot.frame_a, s.robot.frame_b),
                   locked_joints=list(s.robot.locked_joints),
                   trajectory=f"{len(t.waypoints)} quintic SE(3) segments")
    return out


# --- the Setup of a scenario ----------------------------------------------------------------------
def build(s: Scenario, short: bool = False, check_reach: bool = True):
    """The ``bimanual.sim.setup.Setup`` of a checked scenario, with the robot-dependent checks:
    frame and joint names, the initial configuration, every waypoint within reach (``check_reach``).
    ``short``: the test mode's horizon."""
    from bimanual.sim.setup import Setup
    from bimanual.sim.spatial import box_inertia, planar_pose, pose
    from bimanual.sim.trajectory import PiecewiseQuintic, SE3Quintic

    common = dict(name=s.name, controller=s.controller, plant=s.plant, grasp=s.grasp,
                  monitor=s.monitor, identification=s.identification, sensors=s.sensors,
                  horizon_s=s.horizon(short), description=s.description)
    if s.planar:
        t = s.trajectory
        system = paper_planar_system(s.robot.variant)
        z0 = np.array(getattr(PlanarPaperParameters, s.robot.variant)().object_z0)  # (x, y, theta)
        corners = np.array(t.corners, dtype=float)  # (m, 3)
        corners[:, 2] = np.radians(corners[:, 2])
        if not np.allclose(corners[0], z0, atol=1e-9):
            start = [float(z0[0]), float(z0[1]), float(np.degrees(z0[2]))]
            raise s.error(("trajectory", "corners"), f"expected the first corner at the object's "
                          f"initial pose {start} (theta in deg), got {list(t.corners[0])}")
        if t.closed:
            reference = PiecewiseQuintic.closed_loop(corners, t.duration_s)
        else:
            n = len(corners) - 1
            reference = PiecewiseQuintic(corners, np.full(n, t.duration_s / n))
        check_against_system(s, system)
        return Setup(system=system, q0=np.array(system.reference_configuration),
                     reference=reference, T_o0=planar_pose(z0), **common)

    r, o = s.robot, s.object
    urdf = resolve_urdf(s)
    if r.floating_base:
        system, names = floating_system(s, urdf)
    else:
        system = _urdf_system(s, urdf)
        names = list(system.joint_names)
    missing = [j for j in names if j not in r.initial_configuration]
    unknown = [j for j in r.initial_configuration if j not in names]
    if unknown or missing:
        raise s.error(("robot", "initial_configuration"), f"expected one value for each free joint "
                      f"{names}; missing {missing}, unknown {unknown}", table=True)
    if r.floating_base:
        q0 = initial_configuration(s, names)  # (nq): base pose, then the joints
    else:
        q0 = np.array([r.initial_configuration[j] for j in names])  # (nq)
    system.gravity = np.array(r.gravity)
    damping = np.full(system.nv, r.damping)
    if r.floating_base:
        damping[:6] = 0.0  # the free flyer's base has no joint to damp
    system.damping = damping
    T_a, T_b = (np.asarray(T) for T in system.hand_poses(q0))
    gap = np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])
    if gap < 1e-3:
        raise s.error(("robot", "initial_configuration"), f"the two hands coincide ({gap:.2g} m "
                      f"apart); expected a two-handed grasp", table=True)
    T_o0 = pose(np.eye(3), 0.5 * (T_a[:3, 3] + T_b[:3, 3]) + np.array(o.com_offset))  # grasp midway
    inertia = box_inertia(o.mass, o.size) if o.size is not None else np.array(o.inertia)
    system.object = ObjectModel.from_poses(o.mass, o.inertia_scale * inertia, T_o0, T_a, T_b)
    check_against_system(s, system)
    system.reference_configuration = q0
    poses = [T_o0] + [pose(pin.exp3(np.radians(w.rotvec_deg)) @ T_o0[:3, :3],
                           T_o0[:3, 3] + np.array(w.position)) for w in s.trajectory.waypoints]
    reference = SE3Quintic(np.array(poses), np.array([w.duration_s for w in s.trajectory.waypoints]))
    setup = Setup(system=system, q0=q0, reference=reference, T_o0=T_o0, urdf=urdf,
                  q_locked={j: r.q_locked.get(j, 0.0) for j in r.locked_joints},
                  object_size=o.size, contact_radii=tuple(c.radius for c in r.contacts),
                  **common)
    if s.grasp.contact == "surface":  # the pads press two faces flat at q0
        from bimanual.sim.pads import PadPlacementError, pad_frames

        try:
            pad_frames(setup, s.grasp.pad_half_size)
        except PadPlacementError as e:
            raise s.error(("grasp", e.key), e.detail) from None
    if check_reach and not r.floating_base:  # the closed-chain IK would move the base freely
        check_waypoints_reach(s, setup)
    return setup


def _urdf_system(s: Scenario, urdf: Path) -> SystemModel:
    """The system of the URDF with the scenario's locked joints (the object comes later)."""
    r = s.robot
    q_locked = []
    try:
        if any(v != 0.0 for v in r.q_locked.values()):
            # The core takes q_locked as a configuration of the full URDF model (its nq).
            full = pin.buildModelFromUrdf(str(urdf))
            q_full = pin.neutral(full)
            for j, value in r.q_locked.items():
                if not full.existJointName(j) or full.joints[full.getJointId(j)].nq != 1:
                    raise s.error(("robot", "q_locked"), f"expected 1-DoF joints of the URDF, "
                                                         f"got {j!r}")
                q_full[full.joints[full.getJointId(j)].idx_q] = value
            q_locked = [q_full]
        return SystemModel.from_urdf_file(str(urdf), r.frame_a, r.frame_b, TaskSpace.SPATIAL,
                                          ObjectModel(), list(r.locked_joints), *q_locked)
    except (BimanualError, RuntimeError, ValueError) as e:
        if isinstance(e, ScenarioError):
            raise
        message = str(e)
        head, sep, rest = message.partition(":")
        known = sep and head in ("frame_a", "frame_b", "locked_joints", "q_locked")
        raise s.error(("robot", head if known else "urdf"), rest.strip() if known else message) \
            from None


def check_waypoints_reach(s: Scenario, setup, tol: float = REACH_TOLERANCE_M,
                          iters: int = 300) -> List[np.ndarray]:
    """Solve the closed chain's inverse kinematics at every waypoint (hands at T_o G_i, damped
    least squares from the previous solution); raise ScenarioError naming the first waypoint whose
    hands cannot be brought within ``tol`` [m] (or 100 tol [rad]). Returns the configurations.
    Joint limits are not checked."""
    from bimanual.sim.kinematics import ClosedChainIk

    ik = ClosedChainIk(setup.system)
    q = np.array(setup.q0)
    out = []
    for i, T_o in enumerate(setup.reference.poses[1:]):
        res = ik.solve(q, object_pose=T_o, tol=0.1 * tol, max_iter=iters, damping=1e-6,
                       step_limit=0.2)
        if res.position_error > tol or res.orientation_error > 100 * tol:
            raise s.error(("trajectory", "waypoints", i), f"outside the robot's reach: inverse "
                          f"kinematics leaves the hands {res.position_error:.3g} m and "
                          f"{res.orientation_error:.3g} rad from their grasp frames (tolerance "
                          f"{tol:g} m) at the object pose p = {np.round(T_o[:3, 3], 4).tolist()} m")
        q = res.q
        out.append(q.copy())
    return out
