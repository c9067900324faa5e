"""Settings of one closed-loop run: the controller and the plant.

Each field is written once, with its default, its unit and a one-line meaning in the field's
metadata (``unit``, ``doc``, and ``choices`` for strings). The scenario schema
(``bimanual.study.schema``) nests these classes and generates its documentation from them, so the
defaults and units below are the only ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def setting(default, unit: str = "", doc: str = "", choices: tuple | None = None,
            allow_inf: bool = False, scalar_ok: bool = False, or_numbers: bool = False, **kw):
    """A dataclass field carrying its unit, its meaning and, for strings and integers, the valid
    choices; ``allow_inf``: a number that may be +inf (TOML's ``inf``: no bound)."""
    meta = {"unit": unit, "doc": doc}
    if choices is not None:
        meta["choices"] = tuple(choices)
    if allow_inf:
        meta["allow_inf"] = True
    if scalar_ok:  # a list of numbers that may be written as one number
        meta["scalar_ok"] = True
    if or_numbers:  # a string choice or a list of positive numbers (inf allowed)
        meta["or_numbers"] = True
    if isinstance(default, (list, dict, set)):
        return field(default_factory=lambda: type(default)(default), metadata=meta, **kw)
    return field(default=default, metadata=meta, **kw)


CONTROLLER_TYPES = ("full_model", "model_free")
COSTS = ("torque", "contact_force")
INITIAL_ESTIMATES = ("zero", "static_hold")
TDE_ACCELERATIONS = ("start_of_hold", "end_of_hold", "mean")
PLANTS = ("pinocchio", "mujoco")
INTEGRATORS = ("semi_implicit_euler", "rk4")
CONTACT_MODELS = ("rigid", "surface")
REACTIONS = ("report", "exclude_sensor", "model_free")
IDENTIFICATION_SOURCES = ("sensors", "joints")
CONTACT_CONES = ("pyramidal", "elliptic")
CONTACT_CONDIMS = (3, 4, 6)
TEMPORARY_WELDS = ("hands", "world")
SENSOR_WRISTS = ("none", "a", "b", "both")
SENSOR_FAULTS = ("none", "bias_jump", "drift", "dropout", "saturation", "stuck")
PUSH_PROFILES = ("constant", "half_sine")
#: [plant] keys that switch the MuJoCo plant's imperfections and events on (MuJoCo only).
MUJOCO_ONLY_KEYS = ("joint_friction_coulomb", "joint_friction_viscous", "torque_delay_s",
                    "torque_noise", "push_time_s", "mass_change_time_s")
#: Every [plant] key of the imperfections and events (those above and their parameters).
IMPERFECTION_KEYS = MUJOCO_ONLY_KEYS + ("seed", "push_duration_s", "push_force", "push_profile",
                                        "mass_change_kg", "mass_change_offset")


@dataclass(frozen=True)
class ModelFreeSettings:
    """The object-model-free controller of [Shahbazi] eqs. (17)-(20)."""

    mass: float = setting(1.0, "kg", "rough object mass of M_bar_o = diag(m, m, m, I)", )
    inertia: tuple = setting((0.1, 0.1, 0.1), "kg m^2",
                             "rough inertia diagonal (object frame); the plane uses the z entry")
    delay_steps: int = setting(1, "control periods", "the delay L of eq. (19)")
    initial_estimate: str = setting(
        "zero", "", "H before the first delayed estimate exists: zero (the paper) or the rough "
        "model's static-hold torque", INITIAL_ESTIMATES)
    tde_acceleration: str = setting(
        "start_of_hold", "", "which measured q-ddot enters eq. (19): right after the torque update "
        "at t - L, at the end of that hold, or the mean over the period", TDE_ACCELERATIONS)


@dataclass(frozen=True)
class ControllerSettings:
    """The controller of a run."""

    type: str = setting("full_model", "", "full object model, or object-model-free", CONTROLLER_TYPES)
    cost: str = setting("torque", "", "min 1/2 tau^T tau, eq. (13), or min 1/2 lambda^T lambda, "
                        "eqs. (14)-(15)", COSTS)
    rate_hz: float = setting(200.0, "Hz", "control rate; the torque is held between updates")
    kp: float = setting(200.0, "1/s^2", "object pose PD of eq. (21), stiffness")
    kd: float = setting(40.0, "1/s", "object pose PD of eq. (21), damping")
    posture_kp: float = setting(0.0, "1/s^2",
                                "null-space posture towards the initial configuration (full model)")
    posture_kd: float = setting(0.0, "1/s", "null-space posture damping (full model)")
    squeeze_des: tuple[float, ...] = setting(
        (), "N, N m", "internal-force setpoint (full model): the squeeze along the line between "
        "the grasp points, > 0 pressing; a list sets the leading internal-force coordinates "
        "(squeeze, twist, bend_a1, bend_a2, bend_b1, bend_b2); empty: none", scalar_ok=True)
    torque_limits: str = setting(
        "none", "N m", "joint torque limits (full model): none, urdf (the URDF's effort), or a "
        "list |tau_i| <= bound_i, one per joint", ("none", "urdf"), or_numbers=True)
    object_mass_error: float = setting(
        0.0, "", "the full-model controller's object mass relative to the true one, minus 1 "
        "(-0.5: it believes the object half as heavy); the plant keeps the true object")
    object_com_error: tuple = setting(
        (0.0, 0.0, 0.0), "m", "the full-model controller's CoM minus the true CoM, object frame "
        "(the grasp points stay where they are on the object)")
    com_task: bool = setting(True, "", "floating base: hold the robot's centre of mass at its "
                             "initial position, in priority with the object (full model)")
    com_kp: float = setting(100.0, "1/s^2", "floating base: centre-of-mass PD, stiffness")
    com_kd: float = setting(20.0, "1/s", "floating base: centre-of-mass PD, damping")
    contact_limits: bool = setting(True, "", "world contacts: keep each sole's or wheel's force "
                                   "in its friction pyramid (and a sole's centre of pressure "
                                   "inside it), by a QP over the free torques when the analytic "
                                   "optimum breaks one")
    model_free: ModelFreeSettings = setting(ModelFreeSettings(), "", "used when type = model_free")


@dataclass(frozen=True)
class GraspSettings:
    """How each hand holds the object: a weld, or a flat pad pressing a face of the object.

    A surface grasp has a flat rectangular pad centred on the grasp point, its normal n_a = +e on
    hand a and n_b = -e on hand b (e: the unit vector from grasp point a to grasp point b at the
    initial configuration), pressing into the object. The controller's limits use mu, the pad
    size, f_min and f_max; the MuJoCo plant builds the pads (``bimanual.sim.pads``); the Pinocchio
    plant welds the hands to the object in either mode."""

    contact: str = setting("rigid", "", "rigid: each hand welded to the object; surface: a pad "
                           "pressing a face, friction only (MuJoCo)", CONTACT_MODELS)
    friction_cones: bool = setting(False, "", "the controller keeps each pad's contact wrench "
                                   "inside its linearised contact wrench cone (surface only)")
    mu: float = setting(0.6, "", "friction coefficient of the pads on the object (surface only)")
    pad_half_size: tuple = setting((0.03, 0.03), "m", "pad half sizes along the tangents e1, e2 "
                                   "(surface only); a Baxter finger pad is about 3 cm wide")
    pad_thickness: float = setting(0.01, "m", "pad thickness along its normal, MuJoCo's pad geoms "
                                   "(surface only)")
    f_min: float = setting(0.0, "N", "least normal force of each pad (the controller's bound)")
    f_max: float = setting(float("inf"), "N", "largest normal force of each pad, the grip bound "
                           "(the controller's); inf: none", allow_inf=True)
    weld_release_s: float = setting(0.25, "s", "the object starts on temporary welds, released at "
                                    "this time once the squeeze is built; 0: free from the start "
                                    "(surface only)")


@dataclass(frozen=True)
class PinocchioPlantSettings:
    """Pinocchio's constrained dynamics of arms + object body (``bimanual.sim.pinocchio_plant``)."""

    integrator: str = setting("rk4", "", "fine-step integrator", INTEGRATORS)
    baumgarte_kp: float = setting(1.0e4, "1/s^2", "weld drift correction, position gain")
    baumgarte_kd: float = setting(200.0, "1/s", "weld drift correction, velocity gain")
    proximal_mu: float = setting(1.0e-9, "", "proximal regularisation of the KKT solve (> 0: the "
                                 "planar welds are redundant)")
    proximal_accuracy: float = setting(1.0e-12, "", "absolute accuracy of the proximal iterations")
    proximal_max_iter: int = setting(20, "", "proximal iterations per dynamics call")


@dataclass(frozen=True)
class MujocoPlantSettings:
    """MuJoCo, the object a free body welded to both hands, or held by the friction of two pads
    ([grasp] contact = "surface"; ``bimanual.sim.mujoco_plant``)."""

    weld_solref: tuple = setting((0.002, 1.0), "s, -", "weld time constant (>= 2 step_s) and "
                                 "damping ratio")
    weld_solimp: tuple = setting((0.9999, 0.9999, 0.001), "-, -, m",
                                 "weld impedance d0, dmax, width (0.9999 is MuJoCo's maximum)")
    # --- [grasp] contact = "surface": the pad-object contacts and the temporary welds
    temporary_weld: str = setting("hands", "", "surface grasps until weld_release_s: each hand "
                                  "welded to the object (weld_solref, weld_solimp), or the object "
                                  "welded to the world (a fixture the hands squeeze it on)",
                                  TEMPORARY_WELDS)
    contact_cone: str = setting("elliptic", "", "friction cone; with MuJoCo's default pyramidal "
                                "cone a held box creeps 2.6 times faster at impratio 1 "
                                "(bimanual.study.creep_study)", CONTACT_CONES)
    contact_impratio: float = setting(100.0, "", "frictional-to-normal impedance ratio; soft "
                                      "friction creeps at a speed ~ 1/impratio (MuJoCo's default "
                                      "1; Menagerie's quadrupeds use 100)")
    contact_condim: int = setting(3, "", "contact dimension: 3 sliding friction; 4 + torsional; "
                                  "6 + rolling (each contact point of a pad)", CONTACT_CONDIMS)
    contact_solref: tuple = setting((0.02, 1.0), "s, -", "contact time constant (>= 2 step_s) "
                                    "and damping ratio (MuJoCo's default)")
    contact_solimp: tuple = setting((0.9, 0.95, 0.001), "-, -, m", "contact impedance d0, dmax, "
                                    "width (MuJoCo's default); creep ~ (1 - d) / d")
    contact_torsional_friction: float = setting(0.005, "m", "torsional friction per contact "
                                                "point, condim 4 and 6 (MuJoCo's default)")
    contact_rolling_friction: float = setting(0.0001, "m", "rolling friction per contact point, "
                                              "condim 6 (MuJoCo's default)")
    contact_noslip_iterations: int = setting(0, "", "MuJoCo's no-slip post-solver iterations; > 0 "
                                             "hides the creep of soft friction rather than "
                                             "modelling friction (keep 0 to measure it)")
    pad_penetration: float = setting(1.0e-4, "m", "initial overlap of each pad with the object's "
                                     "face: the squeeze the pads start with")


@dataclass(frozen=True)
class PlantSettings:
    """The simulated robot and object. The imperfections and events below are the MuJoCo plant's
    (``bimanual.sim.mujoco_plant``); the controller's model knows none of them. At their
    defaults (no friction, delay or noise; events at inf) the plant is the ideal one."""

    type: str = setting("pinocchio", "", "the physics engine", PLANTS)
    step_s: float = setting(2.5e-4, "s", "fine integration step; must divide the control period")
    joint_friction_coulomb: tuple[float, ...] = setting(
        (), "N m", "Coulomb friction of each joint (MuJoCo's frictionloss): one number for every "
        "joint or one per joint; empty: none", scalar_ok=True)
    joint_friction_viscous: tuple[float, ...] = setting(
        (), "N m s/rad", "viscous friction added to the robot's damping: one number for every "
        "joint or one per joint; empty: none", scalar_ok=True)
    torque_delay_s: float = setting(0.0, "s", "the torque reaches the joints this late (rounded "
                                    "to plant steps; before the first command has arrived the "
                                    "first command acts)")
    torque_noise: float = setting(0.0, "N m", "std of white noise added to each joint's "
                                  "commanded torque, one draw per control period (held with "
                                  "the torque)")
    seed: int = setting(0, "", "seed of the torque noise")
    push_time_s: float = setting(float("inf"), "s", "an external push on the object starts "
                                 "(inf: no push)", allow_inf=True)
    push_duration_s: float = setting(0.1, "s", "how long the push acts")
    push_force: tuple = setting((0.0, 0.0, 0.0), "N", "the push, world axes, at the object's "
                                "CoM (the peak of a half sine)")
    push_profile: str = setting("constant", "", "the push over its duration: constant, or "
                                "F sin(pi (t - push_time_s) / push_duration_s)", PUSH_PROFILES)
    mass_change_time_s: float = setting(float("inf"), "s", "a mass is added to the object "
                                        "(inf: never)", allow_inf=True)
    mass_change_kg: float = setting(0.0, "kg", "the added mass, a point mass (< 0 removes mass)")
    mass_change_offset: tuple = setting((0.0, 0.0, 0.0), "m", "where the added mass sits, object "
                                        "frame, from the object's CoM")

    def imperfections(self) -> list:
        """The MuJoCo plant's imperfections and events that are on (``MUJOCO_ONLY_KEYS``): a
        friction with a non-zero entry, a delay or noise > 0, an event at a finite time."""
        on = []
        for name in MUJOCO_ONLY_KEYS:
            value, default = getattr(self, name), self.__dataclass_fields__[name].default
            if (any(v != 0 for v in value) if isinstance(value, tuple) else value != default):
                on.append(name)
        return on
    pinocchio: PinocchioPlantSettings = setting(PinocchioPlantSettings(), "", "used when type = pinocchio")
    mujoco: MujocoPlantSettings = setting(MujocoPlantSettings(), "", "used when type = mujoco")


@dataclass(frozen=True)
class SensorSettings:
    """Wrist force/torque sensors and joint encoders of the plant (``bimanual.sim.sensors``).

    Each F/T sensor sits between a wrist and the hand that touches the object (the MuJoCo plant,
    ``bimanual.sim.mujoco_model``); its ideal reading, compensated for the hand's weight and
    inertia, is lambda_i (the controller's frame and sign, k entries: force, then moment). The
    driver's output adds bias, drift, noise, saturation, latency, dropout and one fault; the
    encoders add noise and quantisation to q. Vectors of k entries may be written as one number
    (the same on each axis: N on force axes, N m on moment axes)."""

    wrists: str = setting("none", "", "which wrists have a force/torque sensor", SENSOR_WRISTS)
    ft_link_a: str = setting("", "", "the body beyond sensor a (a URDF link); empty: the first "
                             "body from hand a's towards the root whose parent moves (the planar "
                             "system: the hand's body)")
    ft_link_b: str = setting("", "", "the body beyond sensor b; empty: as for a")
    noise_force: float = setting(0.0, "N", "std of white noise on each force axis")
    noise_moment: float = setting(0.0, "N m", "std of white noise on each moment axis")
    bias: tuple[float, ...] = setting((), "N, N m", "constant bias, k entries (or one number); "
                                      "empty: none", scalar_ok=True)
    drift: tuple[float, ...] = setting((), "N/s, N m/s", "bias growing linearly from t = 0, k "
                                       "entries (or one number); empty: none", scalar_ok=True)
    latency_s: float = setting(0.0, "s", "a reading arrives this late (rounded to control "
                               "periods; nothing arrives before the first)")
    range_force: float = setting(float("inf"), "N", "each force axis saturates at +- this (the "
                                 "reading is clipped and flagged); inf: never", allow_inf=True)
    range_moment: float = setting(float("inf"), "N m", "each moment axis saturates at +- this; "
                                  "inf: never", allow_inf=True)
    dropout_probability: float = setting(0.0, "", "probability that a reading does not arrive "
                                         "(NaN, flagged), per sample and sensor")
    dropout_start_s: float = setting(float("inf"), "s", "no reading arrives from this time ... "
                                     "(inf: never)", allow_inf=True)
    dropout_end_s: float = setting(float("inf"), "s", "... until this time", allow_inf=True)
    fault_kind: str = setting("none", "", "one fault from fault_time_s on: the bias jumps by "
                              "fault_size, a drift of fault_size per second starts, the readings "
                              "stop, the range drops to fault_size, or the reading freezes",
                              SENSOR_FAULTS)
    fault_sensor: str = setting("a", "", "the sensor that fails", ("a", "b"))
    fault_time_s: float = setting(float("inf"), "s", "when the fault starts (inf: never)",
                                  allow_inf=True)
    fault_size: tuple[float, ...] = setting((), "N, N m", "the fault's vector, k entries (or one "
                                            "number): bias jump, drift per second, or the new "
                                            "range", scalar_ok=True)
    encoder_noise: float = setting(0.0, "rad", "std of white noise on each joint's reading")
    encoder_resolution: float = setting(0.0, "rad", "one encoder count: the reading is rounded "
                                        "to a multiple of it (after the noise); 0: continuous")
    seed: int = setting(0, "", "seed of the sensors' random numbers (noise, dropout)")

    @property
    def enabled(self) -> bool:
        """Whether the run produces sensor readings (a wrist sensor or a non-ideal encoder)."""
        return self.wrists != "none" or self.encoder_noise > 0 or self.encoder_resolution > 0


@dataclass(frozen=True)
class MonitorSettings:
    """What the controller knows about the forces beyond its model (``bimanual.sim.monitoring``):
    the joint-side momentum observer, the fusion of the model's predicted grasp wrenches with the
    wrist sensors, and the residual tests that detect and isolate sensor faults, pushes on the
    object and changes of the held object. Its noise model is the sensors' datasheet ([sensors])
    and the plant's stated imperfections ([plant]): the thresholds follow from them."""

    enabled: bool = setting(False, "", "run the estimators and the residual tests (full model)")
    reaction: str = setting(
        "report", "", "what a detection changes: report only; exclude_sensor: a faulty wrist "
        "sensor leaves the fusion and the object residual (the joint side stands in for it); "
        "model_free: after a change of the object or a push, the model-free controller of eqs. "
        "(17)-(20) takes over", REACTIONS)
    false_alarm_probability: float = setting(
        1e-7, "", "per control step and test: the chi-square threshold is its 1 - p quantile")
    persistence: int = setting(3, "control periods", "consecutive steps over the threshold before "
                               "a detection")
    observer_gain: float = setting(100.0, "1/s", "bandwidth K of the momentum observer; the wrist "
                                   "readings pass the same first-order filter before comparison")
    fusion_process_noise: tuple = setting(
        (0.05, 0.005), "N, N m", "the fusion's unexplained change of each grasp force and moment per "
        "control period (its process noise q_abs)")
    fusion_relative_noise: float = setting(
        0.5, "", "the fusion's relative error of the model's predicted change per period (q_rel)")
    jerk_density: float = setting(10.0, "rad^2/s^5", "the encoder state estimator's white-jerk "
                                  "spectral density (sets its bandwidth)")


@dataclass(frozen=True)
class IdentificationSettings:
    """Online identification of the held object's 10 inertial parameters by recursive least
    squares on the object's wrench regressor (``bimanual.ObjectIdentifier``)."""

    enabled: bool = setting(False, "", "identify the object while the run goes (full model)")
    source: str = setting("sensors", "", "the grasp wrenches the regression uses: the wrist "
                          "sensors (both needed), or the joints' momentum observer",
                          IDENTIFICATION_SOURCES)
    start_s: float = setting(0.1, "s", "first sample (the loop's transient excluded)")
    forgetting: float = setting(1.0, "", "forgetting factor per sample, in (0, 1]; it forgets "
                                "towards the prior")
    prior_mass_std: float = setting(1.0, "kg", "prior std of the mass (around the controller's)")
    prior_com_std: float = setting(0.1, "m", "prior std of each CoM coordinate")
    prior_inertia_std: float = setting(0.05, "kg m^2", "prior std of each inertia entry")
    update_model: bool = setting(True, "", "give the controller the identified object once it "
                                 "has converged")
    converged_mass_std: float = setting(0.01, "", "converged: the mass's posterior std relative "
                                        "to the mass is below this")
    converged_com_std: float = setting(0.002, "m", "converged: the identified CoM coordinates' "
                                       "posterior std is below this")
