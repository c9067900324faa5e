"""The scenario file's schema: one frozen dataclass per table, each key written once.

Every key is a dataclass field made with ``setting(default, unit, doc, choices)`` (see
``bimanual.sim.settings``), or ``key`` (the same, with a range); its type comes from the
annotation. The tables ``[controller]`` and ``[plant]`` are the run settings of
``bimanual.sim.settings`` themselves, so their defaults and units are the only ones; the other
tables are defined here. One generic reader (``bimanual.study.reader.read_table``) walks the
fields, so the check of every key and its error message come from one place::

    scenarios/x.toml: [plant] step_s: expected a positive number, got -1

``schema_text()`` lists every key with its default, unit and meaning (it is appended to this
docstring and shown by ``bimanual simulate --help``). The checks that involve several keys, and
the keys that have no effect in the chosen mode, are in ``bimanual.study.scenario``.
"""

from __future__ import annotations

import dataclasses
import textwrap
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterator, Optional, Tuple

from bimanual.sim.settings import (
    ControllerSettings,
    GraspSettings,
    IdentificationSettings,
    MonitorSettings,
    PlantSettings,
    SensorSettings,
)
from bimanual.study.reader import (
    NONNEGATIVE,
    POSITIVE,
    ScenarioError,
    Source,
    at_least,
    between,
    default_of,
    domain_of,
    dotted,
    expected,
    fields_of,
    is_table,
    key,
    unoptional,
)
from bimanual.systems import PAPER_VARIANTS

BUILTINS = ("planar_paper",)
GRASPS = ("midway",)
ERD_PREFIX = "example-robot-data:"

#: Ranges of the run settings in ``bimanual.sim.settings`` (its fields carry no range).
SETTINGS_DOMAINS = {
    "ModelFreeSettings.mass": POSITIVE,
    "ModelFreeSettings.inertia": POSITIVE,
    "ModelFreeSettings.delay_steps": between(1, 10000),
    "ControllerSettings.rate_hz": POSITIVE,
    "ControllerSettings.kp": POSITIVE,
    "ControllerSettings.kd": NONNEGATIVE,
    "ControllerSettings.posture_kp": NONNEGATIVE,
    "ControllerSettings.posture_kd": NONNEGATIVE,
    "ControllerSettings.com_kp": NONNEGATIVE,
    "ControllerSettings.com_kd": NONNEGATIVE,
    "PinocchioPlantSettings.baumgarte_kp": NONNEGATIVE,
    "PinocchioPlantSettings.baumgarte_kd": NONNEGATIVE,
    "PinocchioPlantSettings.proximal_mu": POSITIVE,
    "PinocchioPlantSettings.proximal_accuracy": POSITIVE,
    # bounds on resources: the model-free ring buffer (the core's kMaxDelaySteps) and the proximal
    # iterations of one dynamics call
    "PinocchioPlantSettings.proximal_max_iter": between(1, 1000),
    "MujocoPlantSettings.weld_solref": POSITIVE,
    "MujocoPlantSettings.weld_solimp": POSITIVE,
    "MujocoPlantSettings.contact_impratio": POSITIVE,
    "MujocoPlantSettings.contact_solref": POSITIVE,
    "MujocoPlantSettings.contact_solimp": POSITIVE,
    "MujocoPlantSettings.contact_torsional_friction": NONNEGATIVE,
    "MujocoPlantSettings.contact_rolling_friction": NONNEGATIVE,
    # a bound on the work of one plant step
    "MujocoPlantSettings.contact_noslip_iterations": between(0, 1000),
    "MujocoPlantSettings.pad_penetration": NONNEGATIVE,
    "GraspSettings.mu": POSITIVE,
    "GraspSettings.pad_half_size": POSITIVE,
    "GraspSettings.pad_thickness": POSITIVE,
    "GraspSettings.f_min": NONNEGATIVE,
    "GraspSettings.f_max": POSITIVE,
    "GraspSettings.weld_release_s": NONNEGATIVE,
    "PlantSettings.step_s": POSITIVE,
    "ControllerSettings.object_mass_error": between(-0.9, 10.0),
    "MonitorSettings.false_alarm_probability": between(1e-15, 0.5),
    "MonitorSettings.persistence": between(1, 1000),
    "MonitorSettings.observer_gain": POSITIVE,
    "MonitorSettings.fusion_process_noise": POSITIVE,
    "MonitorSettings.fusion_relative_noise": NONNEGATIVE,
    "MonitorSettings.jerk_density": POSITIVE,
    "IdentificationSettings.start_s": NONNEGATIVE,
    "IdentificationSettings.forgetting": between(0.5, 1.0),
    "IdentificationSettings.prior_mass_std": POSITIVE,
    "IdentificationSettings.prior_com_std": POSITIVE,
    "IdentificationSettings.prior_inertia_std": POSITIVE,
    "IdentificationSettings.converged_mass_std": POSITIVE,
    "IdentificationSettings.converged_com_std": POSITIVE,
    "PlantSettings.joint_friction_coulomb": NONNEGATIVE,
    "PlantSettings.joint_friction_viscous": NONNEGATIVE,
    # bounds on resources: the ring buffers of the torque delay and of the sensors' latency
    "PlantSettings.torque_delay_s": between(0, 1),
    "PlantSettings.torque_noise": NONNEGATIVE,
    "PlantSettings.seed": between(0, 2 ** 32 - 1),  # numpy's SeedSequence takes any; a plain word
    "PlantSettings.push_time_s": NONNEGATIVE,
    "PlantSettings.push_duration_s": POSITIVE,
    "PlantSettings.mass_change_time_s": NONNEGATIVE,
    "SensorSettings.noise_force": NONNEGATIVE,
    "SensorSettings.noise_moment": NONNEGATIVE,
    "SensorSettings.latency_s": between(0, 1),
    "SensorSettings.range_force": POSITIVE,
    "SensorSettings.range_moment": POSITIVE,
    "SensorSettings.dropout_probability": between(0, 1),
    "SensorSettings.dropout_start_s": NONNEGATIVE,
    "SensorSettings.dropout_end_s": NONNEGATIVE,
    "SensorSettings.fault_time_s": NONNEGATIVE,
    "SensorSettings.encoder_noise": NONNEGATIVE,
    "SensorSettings.encoder_resolution": NONNEGATIVE,
    "SensorSettings.seed": between(0, 2 ** 32 - 1),
}

#: Keys of an earlier layout and where they are now.
MOVED_KEYS = {
    ("controller", "model_free_mass"): ("controller", "model_free", "mass"),
    ("controller", "model_free_inertia"): ("controller", "model_free", "inertia"),
}

Vector3 = Tuple[float, float, float]


# --- the tables ------------------------------------------------------------------------------------
CONTACT_TYPES = ("surface", "point", "rigid")


@dataclass(frozen=True)
class WorldContactSettings:
    """A contact of the robot with the ground, held still: a sole, a wheel, a hand on a table."""

    frame: Optional[str] = key(None, "", "the robot's frame at the contact; its z axis is the "
                                         "contact normal, pointing into the robot", required=True)
    type: str = key("surface", "", "surface: a flat sole (unilateral, friction, centre of "
                                   "pressure); point: a point (unilateral, friction; a locked "
                                   "wheel); rigid: a weld", CONTACT_TYPES)
    friction: float = key(0.7, "", "Coulomb friction coefficient", domain=POSITIVE)
    half_lengths: Tuple[float, float] = key((0.1, 0.05), "m", "surface: the sole's half-lengths "
                                            "along the frame's x and y (centred on its origin)",
                                            domain=POSITIVE)
    radius: float = key(0.0, "m", "point: the wheel's radius for MuJoCo's collision sphere (the "
                                  "frame is the wheel's centre, the ground point is radius below)",
                        domain=NONNEGATIVE)


@dataclass(frozen=True)
class RobotSettings:
    """A URDF robot (urdf, frame_a, frame_b, joints) or a built-in system (builtin, variant)."""

    urdf: Optional[str] = key(None, "", f"URDF robots: a path relative to the scenario file, or "
                                        f"'{ERD_PREFIX}<robot>_description/urdf/<file>.urdf'")
    builtin: Optional[str] = key(None, "", "a built-in system instead of a URDF", BUILTINS)
    variant: str = key("paper", "", "built-in: the printed text, or the authors' settings",
                       PAPER_VARIANTS)
    frame_a: Optional[str] = key(None, "", "URDF robots: grasp frame of arm a")
    frame_b: Optional[str] = key(None, "", "URDF robots: grasp frame of arm b")
    locked_joints: Tuple[str, ...] = key((), "", "URDF robots: joints held fixed (not part of the "
                                                 "system)", unique=True)
    q_locked: Dict[str, float] = key({}, "rad or m", "URDF robots: values of locked joints "
                                                     "(default 0 each)")
    initial_configuration: Dict[str, float] = key(
        {}, "rad or m", "URDF robots: one value per free joint, by name; the chain closes there")
    damping: float = key(0.0, "N m s/rad", "URDF robots: viscous joint damping, model and plant",
                         domain=NONNEGATIVE)
    gravity: Vector3 = key((0.0, 0.0, -9.81), "m/s^2", "URDF robots: gravity, world frame")
    floating_base: bool = key(False, "", "URDF robots: a free-flyer root joint, not actuated "
                                         "(S = [0 I]); the robot stands on its [[robot.contacts]]")
    base_position: Vector3 = key((0.0, 0.0, 0.0), "m", "floating base: the root link's initial "
                                                      "position, world frame")
    base_rpy_deg: Vector3 = key((0.0, 0.0, 0.0), "deg", "floating base: the root link's initial "
                                                       "roll, pitch, yaw (world axes)")
    contacts: Tuple[WorldContactSettings, ...] = key((), "", "floating base: the contacts with "
                                                     "the ground")


@dataclass(frozen=True)
class ObjectSettings:
    """The held object of a URDF robot (the built-in system carries its own)."""

    mass: Optional[float] = key(None, "kg", "the object's mass", domain=POSITIVE, required=True)
    size: Optional[Vector3] = key(None, "m", "a solid box's sides x, y, z (or inertia)",
                                  domain=POSITIVE)
    inertia: Optional[Tuple[Vector3, Vector3, Vector3]] = key(
        None, "kg m^2", "inertia about the CoM, object frame (or size)",
        expected="a 3x3 matrix [[a, b, c], [d, e, f], [g, h, i]]")
    grasp: str = key("midway", "", "the CoM midway between the hands at the initial configuration, "
                                   "axes of the world", GRASPS)
    com_offset: Vector3 = key((0.0, 0.0, 0.0), "m", "the CoM's offset from there, world axes")
    inertia_scale: float = key(1.0, "", "multiplies the inertia (of the box or the given one), "
                                        "model and plant: < 1 a hollow box, > 1 mass far from "
                                        "the CoM", domain=between(1e-3, 1e3))


@dataclass(frozen=True)
class Waypoint:
    """A pose of the object's CoM frame relative to its initial pose (p0, R0)."""

    duration_s: Optional[float] = key(None, "s", "time from the previous waypoint",
                                      domain=POSITIVE, required=True)
    position: Vector3 = key((0.0, 0.0, 0.0), "m", "p = p0 + position, world axes")
    rotvec_deg: Vector3 = key((0.0, 0.0, 0.0), "deg", "R = exp(rotvec) R0, rotation vector in "
                                                      "world axes")


@dataclass(frozen=True)
class TrajectorySettings:
    """The object's reference: quintic segments, rest to rest."""

    waypoints: Tuple[Waypoint, ...] = key((), "", "URDF robots: the poses to pass through")
    corners: Tuple[Vector3, ...] = key((), "m, m, deg", "built-in: planar corners (x, y, theta), "
                                       "the first at the object's initial pose",
                                       expected="a list of corners [x, y, theta_deg]")
    duration_s: Optional[float] = key(None, "s", "built-in: time along all corners (equal sides)",
                                      domain=POSITIVE)
    closed: bool = key(True, "", "built-in: back to the first corner")
    settle_s: float = key(0.5, "s", "rest after the last pose, part of the default horizon",
                          domain=NONNEGATIVE)


@dataclass(frozen=True)
class RunSettings:
    """How long to simulate and what to draw."""

    # Bounds: an hour of simulated time (a run is also bounded in plant steps), a thousand frames.
    horizon_s: Optional[float] = key(None, "s", "simulated time (default: the trajectory's "
                                                "duration + settle_s)", domain=between(1e-3, 3600))
    short_horizon_s: float = key(0.5, "s", "simulated time of the test mode (--short)",
                                 domain=between(1e-3, 3600))
    gif_frames: int = key(60, "", "frames of the animation", domain=between(2, 1000))


@dataclass(frozen=True)
class Scenario:
    """A checked scenario file: a robot, the object it holds, a trajectory, a controller, a plant."""

    name: str = key("", "", "the run's name (default: the file's stem)")
    description: str = key("", "", "one line for the report")
    robot: RobotSettings = key(RobotSettings(), "", "the robot", required=True)
    object: Optional[ObjectSettings] = key(None, "", "the held object (URDF robots)")
    grasp: GraspSettings = key(GraspSettings(), "", "how the hands hold the object: welds, or "
                                                    "pads and friction")
    trajectory: TrajectorySettings = key(TrajectorySettings(), "", "the object's reference",
                                         required=True)
    controller: ControllerSettings = key(ControllerSettings(), "", "the controller")
    plant: PlantSettings = key(PlantSettings(), "", "the simulated robot and object")
    sensors: SensorSettings = key(SensorSettings(), "", "wrist force/torque sensors and joint "
                                                        "encoders (off by default)")
    monitor: MonitorSettings = key(MonitorSettings(), "", "force estimation beyond the model: "
                                   "fusion with wrist sensors, fault and collision detection")
    identification: IdentificationSettings = key(IdentificationSettings(), "", "online "
                                                 "identification of the held object")
    run: RunSettings = key(RunSettings(), "", "the run")
    path: Optional[Path] = dataclasses.field(default=None, metadata={"key": False})  # the file read
    #: the overrides applied, ((key path, text), ...), named by the errors of ``build``
    overrides: tuple = dataclasses.field(default=(), metadata={"key": False})

    @property
    def planar(self) -> bool:
        return self.robot.builtin == "planar_paper"

    @property
    def duration_s(self) -> float:
        """The trajectory's duration [s]."""
        t = self.trajectory
        if self.robot.builtin is not None:
            return float(t.duration_s or 0.0)
        return float(sum(w.duration_s for w in t.waypoints))

    def horizon(self, short: bool = False) -> float:
        """Simulated time [s]: the test mode's, the one given, or the trajectory's + settle_s."""
        if short:
            return self.run.short_horizon_s
        if self.run.horizon_s is not None:
            return self.run.horizon_s
        return self.duration_s + self.trajectory.settle_s

    def error(self, path: tuple, message: str, table: bool = False) -> ScenarioError:
        return Source(self.path, dict(self.overrides)).error(path, message, table)


# --- the schema as text --------------------------------------------------------------------------------
@dataclass(frozen=True)
class SchemaKey:
    """One key of the schema: where it is, its field and type (Optional removed)."""

    path: tuple  # e.g. ("plant", "mujoco", "weld_solref"); an array of tables has index 0
    owner: type
    field: dataclasses.Field
    hint: Any

    @property
    def is_table(self) -> bool:
        return is_table(self.hint)

    @property
    def is_table_list(self) -> bool:
        parts = typing.get_args(self.hint) if typing.get_origin(self.hint) is tuple else ()
        return len(parts) == 2 and parts[1] is Ellipsis and is_table(parts[0])

    @property
    def unit(self) -> str:
        return self.field.metadata.get("unit", "")

    @property
    def doc(self) -> str:
        return self.field.metadata.get("doc", "")

    @property
    def default(self):
        return default_of(self.field)

    @property
    def domain(self):
        return domain_of(self.owner, self.field, SETTINGS_DOMAINS)

    @property
    def expected(self) -> str:
        return expected(self.hint, self.domain, self.default, self.field.metadata, self.path)


def schema_keys(cls: type = Scenario, where: tuple = ()) -> Iterator[SchemaKey]:
    """Every key of the schema, tables included, in the order of the file."""
    hints = typing.get_type_hints(cls)
    keys = [SchemaKey(where + (f.name,), cls, f, unoptional(hints[f.name])) for f in fields_of(cls)]
    yield from (k for k in keys if not (k.is_table or k.is_table_list))  # a table's own keys first
    for k in keys:
        if k.is_table:
            yield k
            yield from schema_keys(k.hint, k.path)
        elif k.is_table_list:
            yield k
            yield from schema_keys(typing.get_args(k.hint)[0], k.path + (0,))


def _toml(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = f"{value:.6g}"
        return text if any(c in text for c in ".en") else text + ".0"  # still a float in TOML
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)


def schema_text(width: int = 34, line_width: int = 100, cls: type = Scenario) -> str:
    """Every key: ``key = default  [unit] meaning; range or choices``, one table after another
    (of a scenario file, or of another file read the same way, e.g. a sweep file)."""
    lines = []
    for k in schema_keys(cls):
        if k.is_table or k.is_table_list:
            head = f"[[{dotted(k.path)}]]" if k.is_table_list else f"[{dotted(k.path)}]"
            lines += ["", f"{head:<{width}}{k.doc}"]
            continue
        name = k.path[-1]
        left = f"  {name} = {_toml(k.default)}" if k.default not in (None, ()) else f"  {name}"
        if k.field.metadata.get("required"):
            left += " (required)"
        unit = f"[{k.unit}] " if k.unit else ""
        choices = k.field.metadata.get("choices")
        tail = (f"; one of {', '.join(_toml(c) for c in choices)}" if choices
                else f"; in [{k.domain[1]:g}, {k.domain[2]:g}]" if k.domain and k.domain[0] == "in"
                else f"; {k.domain[0]} {k.domain[1]:g}" if k.domain else "")
        text = textwrap.wrap(f"{unit}{k.doc}{tail}", max(line_width - width, 30),
                             break_on_hyphens=False)
        lines.append(f"{left:<{width - 1}} " + ("\n" + " " * width).join(text))
    return "\n".join(lines).lstrip("\n") + "\n"


if __doc__ is not None:
    __doc__ += "\nThe keys (default, [unit], meaning)::\n\n" + "\n".join(
        "    " + line if line else "" for line in schema_text().splitlines()) + "\n"
