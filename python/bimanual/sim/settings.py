"""Settings of one closed-loop run: the controller and the plant.

Each field is written once, with its default, its unit and a one-line meaning in the field's
metadata (``unit``, ``doc``, and ``choices`` for strings). The scenario schema
(``bimanual.study.schema``) nests these classes and generates its documentation from them, so the
defaults and units below are the only ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def setting(default, unit: str = "", doc: str = "", choices: tuple | None = None, **kw):
    """A dataclass field carrying its unit, its meaning and, for strings, the valid choices."""
    meta = {"unit": unit, "doc": doc}
    if choices is not None:
        meta["choices"] = tuple(choices)
    if isinstance(default, (list, dict, set)):
        return field(default_factory=lambda: type(default)(default), metadata=meta, **kw)
    return field(default=default, metadata=meta, **kw)


CONTROLLER_TYPES = ("full_model", "model_free")
COSTS = ("torque", "contact_force")
INITIAL_ESTIMATES = ("zero", "static_hold")
TDE_ACCELERATIONS = ("start_of_hold", "end_of_hold", "mean")
PLANTS = ("pinocchio", "mujoco")
INTEGRATORS = ("semi_implicit_euler", "rk4")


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
    model_free: ModelFreeSettings = setting(ModelFreeSettings(), "", "used when type = model_free")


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
    """MuJoCo, the object a free body welded to both hands (``bimanual.sim.mujoco_plant``)."""

    weld_solref: tuple = setting((0.002, 1.0), "s, -", "weld time constant (>= 2 step_s) and "
                                 "damping ratio")
    weld_solimp: tuple = setting((0.9999, 0.9999, 0.001), "-, -, m",
                                 "weld impedance d0, dmax, width (0.9999 is MuJoCo's maximum)")


@dataclass(frozen=True)
class PlantSettings:
    """The simulated robot and object."""

    type: str = setting("pinocchio", "", "the physics engine", PLANTS)
    step_s: float = setting(2.5e-4, "s", "fine integration step; must divide the control period")
    pinocchio: PinocchioPlantSettings = setting(PinocchioPlantSettings(), "", "used when type = pinocchio")
    mujoco: MujocoPlantSettings = setting(MujocoPlantSettings(), "", "used when type = mujoco")
