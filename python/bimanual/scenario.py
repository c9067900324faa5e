"""Scenario files: a robot, the object it holds, a 6-D object trajectory, a controller, a plant.

A scenario is a TOML file read with the standard library's ``tomllib`` (no code is executed from
it). Every value is checked here, and a bad one raises ``ScenarioError`` whose message names the
file, the key and what was expected, e.g.::

    scenarios/x.toml: [robot] frame_a: unknown frame 'right_hand'; the model's frames include ...

The schema (units in brackets; see ``scenarios/baxter_box.toml`` for a commented example)::

    name = "baxter_box"                     # optional, default: the file's stem
    [robot]
    urdf = "example-robot-data:baxter_description/urdf/baxter.urdf"  # or a path (relative to the file)
    frame_a = "right_gripper"               # grasp frame of arm a
    frame_b = "left_gripper"
    locked_joints = ["head_pan"]            # joints held fixed (not part of the system)
    q_locked = { head_pan = 0.0 }           # optional, default 0 for each locked joint [rad or m]
    damping = 0.0                           # viscous joint damping, model and plant [N m s/rad]
    [robot.initial_configuration]           # one value per free joint [rad]
    right_s0 = 0.55
    [object]
    mass = 2.0                              # [kg]
    size = [0.3, 0.2, 0.2]                  # solid box [m]  (or inertia = 3x3 about the CoM [kg m^2])
    grasp = "midway"                        # CoM midway between the hands at the initial
                                            # configuration, axes of the world
    com_offset = [0.0, 0.0, 0.0]            # CoM's offset from there (world axes) [m]
    [[trajectory.waypoints]]                # poses of the object's CoM frame, relative to its
    duration_s = 1.5                        # initial pose: p = p0 + position, R = exp(rotvec) R0
    position = [0.0, 0.0, 0.1]              # [m], world axes
    rotvec_deg = [0.0, 0.0, 0.0]            # rotation vector in world axes [deg]
    [controller]
    type = "full_model"                     # or "model_free"
    cost = "torque"                         # or "contact_force"
    rate_hz = 200.0
    kp = 200.0                              # object PD of eq. (21) [1/s^2]
    kd = 40.0                               # [1/s]
    posture_kp = 25.0                       # null-space posture towards the initial configuration
    posture_kd = 10.0
    [plant]
    type = "pinocchio"                      # or "mujoco"
    step_s = 5e-4                           # [s]; must divide the control period
    integrator = "rk4"                      # Pinocchio plant: or "semi_implicit_euler"
    baumgarte_kp = 1e4                      # Pinocchio plant: weld drift correction [1/s^2]
    baumgarte_kd = 200.0                    # [1/s]
    weld_solref = [0.002, 1.0]              # MuJoCo plant: time constant [s] (>= 2 step_s), damping ratio
    weld_solimp = [0.9999, 0.9999, 0.001]   # MuJoCo plant: impedance d0, dmax, width [m]
    [run]
    horizon_s = 9.0                         # default: the trajectory's duration + settle_s
    short_horizon_s = 0.5                   # the CI / test mode (--short)

Waypoints are checked for reach by the closed chain's inverse kinematics (joint limits are not
checked). The planar system of [Shahbazi] section IV is ``[robot] builtin = "planar_paper"`` with
``variant = "paper"`` and planar corners ``corners = [[x, y, theta_deg], ...]`` (see
``scenarios/planar_paper.toml``); on the Pinocchio plant it runs the whole study of
``bimanual reproduce``, on MuJoCo the scenario's controller.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bimanual._core import (
    BimanualError,
    InvalidArgumentError,
    ObjectModel,
    SystemModel,
    TaskSpace,
)
from bimanual.se3_trajectory import SE3Quintic, pose
from bimanual.systems import example_robot_data_dir, to_pinocchio

ERD_PREFIX = "example-robot-data:"
CONTROLLERS = ("full_model", "model_free")
COSTS = ("torque", "contact_force")
PLANTS = ("pinocchio", "mujoco")
BUILTINS = ("planar_paper",)
GRASPS = ("midway",)
INTEGRATORS = ("semi_implicit_euler", "rk4")
REACH_TOLERANCE_M = 1e-4  #: a waypoint whose hands IK cannot bring closer than this is out of reach


class ScenarioError(InvalidArgumentError):
    """A scenario file that cannot be used: the message names the file, the key, the expectation."""


# --- the parsed scenario --------------------------------------------------------------------------
@dataclass
class RobotSpec:
    urdf: Path | None
    builtin: str | None
    variant: str
    frame_a: str
    frame_b: str
    locked_joints: list[str]
    q_locked: dict[str, float]
    initial_configuration: dict[str, float]
    damping: float
    gravity: tuple[float, float, float]


@dataclass
class ObjectSpec:
    mass: float
    inertia: np.ndarray  # (3, 3) about the CoM, object frame [kg m^2]
    size: tuple[float, float, float] | None  # box size for drawing [m]
    grasp: str
    com_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3) [m], world axes


@dataclass
class TrajectorySpec:
    positions: np.ndarray  # (m, 3) offsets from the initial CoM position [m], world axes
    rotvecs: np.ndarray  # (m, 3) rotation vectors in world axes [rad]
    durations: np.ndarray  # (m) time to reach each waypoint from the previous one [s]
    settle_s: float
    corners: np.ndarray | None = None  # planar: (m, 3) absolute (x [m], y [m], theta [rad])
    closed: bool = False  # planar: back to the first corner


@dataclass
class ControllerSpec:
    type: str
    cost: str
    rate_hz: float
    kp: float
    kd: float
    posture_kp: float
    posture_kd: float
    model_free_mass: float
    model_free_inertia: tuple[float, float, float]
    delay_steps: int


@dataclass
class PlantSpec:
    type: str
    step_s: float
    integrator: str
    baumgarte_kp: float
    baumgarte_kd: float
    weld_solref: tuple[float, float]
    weld_solimp: tuple[float, float, float]


@dataclass
class Scenario:
    path: Path
    name: str
    description: str
    robot: RobotSpec
    object: ObjectSpec
    trajectory: TrajectorySpec
    controller: ControllerSpec
    plant: PlantSpec
    horizon_s: float | None
    short_horizon_s: float
    gif_frames: int
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def planar(self) -> bool:
        return self.robot.builtin == "planar_paper"

    def horizon(self, short: bool = False) -> float:
        if short:
            return self.short_horizon_s
        if self.horizon_s is not None:
            return self.horizon_s
        return float(np.sum(self.trajectory.durations)) + self.trajectory.settle_s

    def error(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.path}: {key}: {message}")


# --- reading -------------------------------------------------------------------------------------
class _Reader:
    """Typed access to one table of the TOML document, with errors that name file and key."""

    def __init__(self, path: Path, table: dict, section: str):
        self.path, self.table, self.section = path, table, section
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"[{self.section}] {name}" if self.section else name

    def fail(self, name: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.path}: {self.key(name)}: {message}")

    def get(self, name: str, default: Any = ..., kind: str = "any") -> Any:
        self.used.add(name)
        if name not in self.table:
            if default is ...:
                raise self.fail(name, f"missing; expected {kind}")
            return default
        return self.table[name]

    def number(self, name: str, default: Any = ..., positive: bool = False,
               nonnegative: bool = False) -> float:
        what = "a positive number" if positive else "a number >= 0" if nonnegative else "a number"
        value = self.get(name, default, what)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(name, f"expected {what}, got {value!r}")
        if (positive and not value > 0) or (nonnegative and value < 0):
            raise self.fail(name, f"expected {what}, got {value!r}")
        return float(value)

    def integer(self, name: str, default: Any = ..., minimum: int = 1) -> int:
        value = self.get(name, default, f"an integer >= {minimum}")
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(name, f"expected an integer >= {minimum}, got {value!r}")
        return int(value)

    def string(self, name: str, default: Any = ..., choices: tuple | None = None) -> str:
        what = f"one of {list(choices)}" if choices else "a string"
        value = self.get(name, default, what)
        if value is None:
            return None
        if not isinstance(value, str) or (choices and value not in choices):
            raise self.fail(name, f"expected {what}, got {value!r}")
        return value

    def vector(self, name: str, size: int, default: Any = ..., positive: bool = False) -> np.ndarray:
        what = f"a list of {size} {'positive ' if positive else ''}numbers"
        value = self.get(name, default, what)
        if value is None:
            return None
        ok = (isinstance(value, list) and len(value) == size and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value))
        if not ok or (positive and not all(x > 0 for x in value)):
            raise self.fail(name, f"expected {what}, got {value!r}")
        return np.array(value, dtype=float)

    def names(self, name: str, default: Any = ...) -> list[str]:
        value = self.get(name, default, "a list of strings")
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise self.fail(name, f"expected a list of strings, got {value!r}")
        return list(value)

    def mapping(self, name: str, default: Any = ...) -> dict[str, float]:
        value = self.get(name, default, "a table of name = number")
        if not isinstance(value, dict) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value.values()):
            raise self.fail(name, f"expected a table of name = number, got {value!r}")
        return {k: float(v) for k, v in value.items()}

    def sub(self, name: str, required: bool = True) -> "_Reader":
        value = self.get(name, ... if required else {}, "a table")
        if not isinstance(value, dict):
            raise self.fail(name, f"expected a table, got {value!r}")
        return _Reader(self.path, value, f"{self.section}.{name}" if self.section else name)

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.fail(unknown[0], f"unknown key; expected one of {sorted(self.used)}")


def _resolve_urdf(path: Path, r: _Reader) -> Path:
    text = r.string("urdf")
    if text.startswith(ERD_PREFIX):
        candidate = example_robot_data_dir() / text[len(ERD_PREFIX):]
    else:
        candidate = Path(text)
        if not candidate.is_absolute():
            candidate = path.parent / candidate
    if not candidate.is_file():
        raise r.fail("urdf", f"expected a URDF file, {candidate} does not exist (use a path relative "
                             f"to the scenario file or '{ERD_PREFIX}<robot>_description/urdf/<x>.urdf')")
    return candidate


def load(path: str | Path) -> Scenario:
    """Read and check a scenario file (the robot-dependent checks are in ``build``)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: expected a scenario file (TOML), it does not exist")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    top = _Reader(path, doc, "")
    name = top.string("name", path.stem)
    description = top.string("description", "")

    # [robot]
    r = top.sub("robot")
    builtin = r.string("builtin", None, BUILTINS)
    if builtin is None:
        urdf = _resolve_urdf(path, r)
        frame_a, frame_b = r.string("frame_a"), r.string("frame_b")
        variant = "paper"
    else:
        urdf, frame_a, frame_b = None, "a_hand", "b_hand"
        variant = r.string("variant", "paper", ("paper", "authors"))
    locked = r.names("locked_joints", [])
    q_locked = r.mapping("q_locked", {})
    for j in q_locked:
        if j not in locked:
            raise r.fail("q_locked", f"joint {j!r} is not in locked_joints {locked}")
    initial = r.mapping("initial_configuration", {})
    damping = r.number("damping", 0.0, nonnegative=True)
    gravity = tuple(r.vector("gravity", 3, [0.0, 0.0, -9.81]))
    r.finish()
    robot = RobotSpec(urdf, builtin, variant, frame_a, frame_b, locked, q_locked, initial, damping,
                      gravity)

    # [object]
    o = top.sub("object", required=builtin is None)
    if builtin is None:
        mass = o.number("mass", positive=True)
        size = o.vector("size", 3, None, positive=True)
        inertia_value = o.get("inertia", None)
        if (size is None) == (inertia_value is None):
            raise o.fail("size", "expected exactly one of 'size' (a solid box [m]) and 'inertia' "
                                 "(3x3 about the CoM [kg m^2])")
        if size is not None:
            x, y, z = size
            inertia = mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
        else:
            try:
                inertia = np.array(inertia_value, dtype=float)
            except (TypeError, ValueError):
                inertia = np.zeros(0)
            if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
                raise o.fail("inertia", f"expected a 3x3 matrix [kg m^2], got {inertia_value!r}")
            if not np.allclose(inertia, inertia.T, atol=1e-12):
                raise o.fail("inertia", f"expected a symmetric matrix, got {inertia.tolist()}")
            eig = np.linalg.eigvalsh(inertia)
            if eig[0] <= 0:
                raise o.fail("inertia", f"expected a positive definite matrix, smallest eigenvalue "
                                        f"{eig[0]:.3g} kg m^2 (eigenvalues {eig.tolist()})")
            e = np.sort(eig)
            if e[2] > e[0] + e[1] + 1e-12:
                raise o.fail("inertia", f"not the inertia of a body: principal moments {e.tolist()} "
                                        "violate the triangle inequality I3 <= I1 + I2")
        grasp = o.string("grasp", "midway", GRASPS)
        com_offset = o.vector("com_offset", 3, [0.0, 0.0, 0.0])
        o.finish()
        obj = ObjectSpec(mass, inertia, None if size is None else tuple(size), grasp, com_offset)
    else:
        obj = ObjectSpec(float("nan"), np.full((3, 3), np.nan), None, "builtin")
        o.finish()

    # [trajectory]
    t = top.sub("trajectory")
    settle = t.number("settle_s", 0.5, nonnegative=True)
    if builtin is None:
        wps = t.get("waypoints", kind="a list of tables [[trajectory.waypoints]]")
        if not isinstance(wps, list) or not wps or not all(isinstance(w, dict) for w in wps):
            raise t.fail("waypoints", f"expected a non-empty list of tables [[trajectory.waypoints]], "
                                      f"got {wps!r}")
        P, Rv, D = [], [], []
        for i, w in enumerate(wps):
            wr = _Reader(path, w, f"trajectory.waypoints[{i}]")
            D.append(wr.number("duration_s", positive=True))
            P.append(wr.vector("position", 3, [0.0, 0.0, 0.0]))
            Rv.append(np.radians(wr.vector("rotvec_deg", 3, [0.0, 0.0, 0.0])))
            wr.finish()
        traj = TrajectorySpec(np.array(P), np.array(Rv), np.array(D), settle)
    else:
        corners = t.get("corners", kind="a list of [x, y, theta_deg]")
        try:
            c = np.array(corners, dtype=float)
        except (TypeError, ValueError):
            c = np.zeros(0)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 2:
            raise t.fail("corners", f"expected a list of >= 2 corners [x, y, theta_deg], got {corners!r}")
        c[:, 2] = np.radians(c[:, 2])
        duration = t.number("duration_s", positive=True)
        closed = t.get("closed", True, "true or false")
        n_sides = c.shape[0] if closed else c.shape[0] - 1
        traj = TrajectorySpec(np.zeros((0, 3)), np.zeros((0, 3)), np.full(n_sides, duration / n_sides),
                              settle, corners=c, closed=bool(closed))
    t.finish()

    # [controller]
    c = top.sub("controller")
    ctrl = ControllerSpec(
        type=c.string("type", "full_model", CONTROLLERS),
        cost=c.string("cost", "torque", COSTS),
        rate_hz=c.number("rate_hz", 200.0, positive=True),
        kp=c.number("kp", 200.0, positive=True),
        kd=c.number("kd", 40.0, nonnegative=True),
        posture_kp=c.number("posture_kp", 0.0, nonnegative=True),
        posture_kd=c.number("posture_kd", 0.0, nonnegative=True),
        model_free_mass=c.number("model_free_mass", 1.0, positive=True),
        model_free_inertia=tuple(c.vector("model_free_inertia", 3, [0.1, 0.1, 0.1], positive=True)),
        delay_steps=c.integer("delay_steps", 1),
    )
    c.finish()

    # [plant]
    p = top.sub("plant")
    plant = PlantSpec(
        type=p.string("type", "pinocchio", PLANTS),
        step_s=p.number("step_s", 5e-4, positive=True),
        integrator=p.string("integrator", "rk4", INTEGRATORS),
        baumgarte_kp=p.number("baumgarte_kp", 1.0e4, nonnegative=True),
        baumgarte_kd=p.number("baumgarte_kd", 200.0, nonnegative=True),
        weld_solref=tuple(p.vector("weld_solref", 2, [0.002, 1.0], positive=True)),
        weld_solimp=tuple(p.vector("weld_solimp", 3, [0.9999, 0.9999, 0.001], positive=True)),
    )
    p.finish()
    n = plant_substeps(ctrl.rate_hz, plant.step_s)
    if n < 1:
        raise p.fail("step_s", f"expected a step that divides the control period 1/{ctrl.rate_hz:g} s")
    if plant.type == "mujoco" and plant.weld_solref[0] < 2 * plant.step_s:
        raise p.fail("weld_solref", f"expected a time constant >= 2 step_s = {2 * plant.step_s:g} s "
                                    f"(MuJoCo's stability limit), got {plant.weld_solref[0]:g} s")

    # [run]
    run = top.sub("run", required=False)
    horizon = run.number("horizon_s", None, positive=True)
    short = run.number("short_horizon_s", 0.5, positive=True)
    gif_frames = run.integer("gif_frames", 60, minimum=2)
    run.finish()
    top.finish()
    return Scenario(path, name, description, robot, obj, traj, ctrl, plant, horizon, short,
                    gif_frames, raw=doc)


def plant_substeps(rate_hz: float, step_s: float) -> int:
    """Plant steps per control period, or 0 if the period is not a whole number of steps."""
    n = round(1.0 / (rate_hz * step_s))
    return n if n >= 1 and abs(n * step_s * rate_hz - 1.0) < 1e-9 else 0


# --- building the system -------------------------------------------------------------------------
@dataclass
class Built:
    """What a scenario turns into: the system, its initial configuration, the object reference."""

    scenario: Scenario
    system: SystemModel
    q0: np.ndarray  # (nq) initial configuration (the chain closes there)
    reference: Any  # SE3Quintic (spatial) or trajectory.PiecewiseQuintic (planar)
    T_o0: np.ndarray  # (4, 4) the object's initial CoM pose


def build(s: Scenario, check_reach: bool = True) -> Built:
    """The SystemModel, q0 and the reference of a scenario, with the robot-dependent checks:
    frame and joint names, the initial configuration, every waypoint within reach."""
    if s.planar:
        return _build_planar(s)
    r = s.robot
    q_locked = None
    if any(v != 0.0 for v in r.q_locked.values()):
        # The core takes q_locked as a configuration of the full URDF model (its nq).
        full = pin.buildModelFromUrdf(str(r.urdf))
        q_locked = pin.neutral(full)
        for j, value in r.q_locked.items():
            if not full.existJointName(j) or full.joints[full.getJointId(j)].nq != 1:
                raise s.error("[robot] q_locked", f"expected 1-DoF joints of the URDF, got {j!r}")
            q_locked[full.joints[full.getJointId(j)].idx_q] = value
    try:
        args = [str(r.urdf), r.frame_a, r.frame_b, TaskSpace.SPATIAL, ObjectModel(), r.locked_joints]
        system = SystemModel.from_urdf_file(*args, *([] if q_locked is None else [q_locked]))
    except BimanualError as e:
        msg = str(e)
        key = msg.split(":", 1)[0] if ":" in msg else "urdf"
        raise s.error(f"[robot] {key}", msg.split(":", 1)[1].strip() if ":" in msg else msg) from None
    names = list(system.joint_names)
    missing = [j for j in names if j not in r.initial_configuration]
    unknown = [j for j in r.initial_configuration if j not in names]
    if unknown or missing:
        raise s.error("[robot.initial_configuration]",
                      f"expected one angle for each free joint {names}; "
                      f"missing {missing}, unknown {unknown}")
    q0 = np.array([r.initial_configuration[j] for j in names])
    system.gravity = np.array(r.gravity)
    system.damping = np.full(system.nv, r.damping)
    T_a, T_b = (np.asarray(T) for T in system.hand_poses(q0))
    gap = np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])
    if gap < 1e-3:
        raise s.error("[robot.initial_configuration]",
                      f"the two hands coincide ({gap:.2g} m apart); expected a two-handed grasp")
    T_o0 = pose(np.eye(3), 0.5 * (T_a[:3, 3] + T_b[:3, 3]) + s.object.com_offset)
    system.object = ObjectModel.from_poses(s.object.mass, s.object.inertia, T_o0, T_a, T_b)
    system.reference_configuration = q0
    tr = s.trajectory
    poses = [T_o0]
    for p, w in zip(tr.positions, tr.rotvecs):
        poses.append(pose(pin.exp3(w) @ T_o0[:3, :3], T_o0[:3, 3] + p))
    reference = SE3Quintic(np.array(poses), tr.durations)
    built = Built(s, system, q0, reference, T_o0)
    if check_reach:
        check_waypoints_reach(built)
    return built


def _build_planar(s: Scenario) -> Built:
    from bimanual.trajectory import PiecewiseQuintic
    from bimanual import experiments

    settings = experiments.variant_settings(s.robot.variant)
    corners = s.trajectory.corners
    system = settings.system()
    z0 = np.asarray(settings.object_z0)
    if not np.allclose(corners[0], z0, atol=1e-9):
        raise s.error("[trajectory] corners", f"expected the first corner at the object's initial pose "
                                              f"{z0.tolist()} (theta in deg), got {corners[0].tolist()}")
    if s.trajectory.closed:
        reference = PiecewiseQuintic.closed_loop(corners, float(np.sum(s.trajectory.durations)))
    else:
        reference = PiecewiseQuintic(corners, s.trajectory.durations)
    from bimanual.plant import planar_pose

    return Built(s, system, np.asarray(system.reference_configuration), reference, planar_pose(z0))


def check_waypoints_reach(b: Built, tol: float = REACH_TOLERANCE_M, iters: int = 300) -> list[np.ndarray]:
    """Solve the closed chain's inverse kinematics at every waypoint (hands at T_o G_i, damped
    least squares from the previous solution); raise ScenarioError naming the first waypoint whose
    hands cannot be brought within ``tol`` [m] (or 100 tol [rad]). Returns the configurations."""
    system = b.system
    model = to_pinocchio(system)
    data = model.createData()
    fa, fb = model.getFrameId(system.frame_a), model.getFrameId(system.frame_b)
    Ga, Gb = np.asarray(system.object.grasp_a), np.asarray(system.object.grasp_b)
    q = b.q0.copy()
    out = []
    for i, T_o in enumerate(b.reference.poses[1:]):
        targets = (pin.SE3(T_o @ Ga), pin.SE3(T_o @ Gb))
        err = np.inf
        for _ in range(iters):
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            pin.computeJointJacobians(model, data, q)
            es, Js = [], []
            for fid, target in zip((fa, fb), targets):
                dM = data.oMf[fid].actInv(target)
                e = pin.log6(dM).vector  # (6) in the hand's local frame
                J = pin.Jlog6(dM.inverse()) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL)
                es.append(e)
                Js.append(J)
            e, J = np.concatenate(es), np.vstack(Js)
            err_p = max(np.linalg.norm(es[0][:3]), np.linalg.norm(es[1][:3]))
            err_r = max(np.linalg.norm(es[0][3:]), np.linalg.norm(es[1][3:]))
            err = max(err_p, err_r / 100.0)
            if err < 0.1 * tol:
                break
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(12), e)
            q = pin.integrate(model, q, np.clip(dq, -0.2, 0.2))
        if err > tol:
            raise b.scenario.error(
                f"[trajectory] waypoints[{i}]",
                f"outside the robot's reach: inverse kinematics leaves the hands {err_p:.3g} m and "
                f"{err_r:.3g} rad from their grasp frames (tolerance {tol:g} m) at the object pose "
                f"p = {np.round(T_o[:3, 3], 4).tolist()} m")
        out.append(q.copy())
    return out
