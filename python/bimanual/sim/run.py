"""The one closed loop: a controller of the core drives a plant under a zero-order hold.

At each control instant t_k = k / rate the controller reads the plant's arm state (q, v) and the
object reference, its torque is held for the control period (``Plant.hold``), and the plant
reports its contact forces right after the torque update (the plant's dynamics at the state of
t_k under the new torque: what the controller predicts) and at the end of the hold. The paper's
study and every scenario run through ``run``. A run whose plant reports the object dropped (a pad
lost contact, ``PeriodRecord.extras["dropped"]``) stops at the end of that period, with the reason
in ``Log.stopped``: the controller still acts on the closed chain that no longer exists, and the
arms would soon diverge.

With sensors ([sensors], ``bimanual.sim.sensors``) each period's row of ``Log.extras`` also holds
what the drivers deliver beside the truth: ``ft_measured`` (2, k) (NaN: no sample arrived),
``ft_saturated`` (2), ``ft_dropped`` (2), ``ft_fault_active`` and ``ft_ideal`` (2, k), the
compensated ideal reading (the MuJoCo plant's; an ideal sensor at the grasp point, lambda_end,
on a plant without wrist sensors), all at the end of the hold, t_(k+1), like ``lambda_end``; and
``q_measured`` (nq), the encoders' reading of ``Log.q`` at t_k. Without [monitor] the controller
still uses the true state; with it, the encoders' state estimate (``bimanual.sim.monitoring``),
whose estimators and decisions also go into ``Log.extras`` and ``Log.records``.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from bimanual._core import (
    Controller,
    CostKind,
    InvalidArgumentError,
    ModelFreeController,
    ObjectModel,
    Status,
    SurfaceContact,
    grasp_matrix,
    rough_object_midway,
)
from bimanual.sim.log import Log
from bimanual.sim.metrics import split_one
from bimanual.sim.pads import pad_frames
from bimanual.sim.plant import (
    MAX_LOG_BYTES,
    MAX_PLANT_STEPS,
    MAX_SUBSTEPS,
    PeriodRecord,
    Plant,
    PlantState,
    SimulationDiverged,
    substeps,
)
from bimanual.sim.sensors import Sensors
from bimanual.sim.setup import Setup
from bimanual.sim.settings import PlantSettings
from bimanual.sim.spatial import planar_pose, pose_error
from bimanual.sim.trajectory import rigid_offset
from bimanual.systems import copy_system, effort_limits


def make_plant(setup: Setup, settings: PlantSettings | None = None) -> Plant:
    """The plant of ``settings`` (default: the setup's), reset to the setup's q0."""
    settings = settings if settings is not None else setup.plant
    if settings.type == "pinocchio":
        from bimanual.sim.pinocchio_plant import PinocchioPlant

        plant = PinocchioPlant(setup.system, settings)
        plant.reset(setup.q0)
        return plant
    if settings.type == "mujoco":
        from bimanual.sim.mujoco_plant import MujocoPlant

        return MujocoPlant(setup, settings)
    raise InvalidArgumentError(f"plant: expected 'pinocchio' or 'mujoco', got {settings.type!r}")


def controller_torque_limits(setup: Setup):
    """(the robot's effort limits or None, the controller's torque limits or None) from
    ``[controller] torque_limits``: "none", "urdf" or a list, one bound per joint."""
    try:
        effort = effort_limits(setup.system)
    except InvalidArgumentError:
        effort = None  # no effort in the model (e.g. the planar arms): no ratio to report
    lim = setup.controller.torque_limits
    if lim == "none":
        return effort, None
    if lim == "urdf":
        if effort is None:
            effort_limits(setup.system)  # raises, naming what is missing
        return effort, effort
    bounds = np.asarray(lim, dtype=float)
    if bounds.shape != (setup.system.nu,):
        raise InvalidArgumentError(f"controller.torque_limits: expected 'none', 'urdf' or a list of "
                                   f"{setup.system.nu} bounds (one per joint), got {len(bounds)}")
    return bounds, bounds


def surface_contacts(setup: Setup) -> tuple:
    """The controller's model of each pad from ``[grasp]``: friction mu, the pad's half sizes and
    normal-force bounds, at the face of the object it presses (bimanual.sim.pads: the face lies
    ``face_distance`` from the grasp point along the pad's normal)."""
    g = setup.grasp
    # the linear pyramid |f_t1|, |f_t2| <= mu' f_n inscribed in the Coulomb cone |f_t| <= mu f_n
    # (mu' = mu / sqrt 2): a force it allows does not slide on a round cone (MuJoCo's elliptic)
    mu = g.mu / np.sqrt(2.0)
    return tuple(SurfaceContact(mu=mu, half_x=g.pad_half_size[0], half_y=g.pad_half_size[1],
                                f_min=g.f_min, f_max=g.f_max, offset=pad.face_distance)
                 for pad in pad_frames(setup, g.pad_half_size))


def believed_object(setup: Setup) -> ObjectModel:
    """The object the full-model controller is given: the true one unless ``[controller]
    object_mass_error`` or ``object_com_error`` say otherwise. A wrong mass scales the inertia
    with it (a box of the same size, another density); a wrong CoM moves the controller's CoM
    frame by the error (object axes) while the grasp points stay where they are on the object."""
    c, true = setup.controller, setup.system.object
    scale, e = 1.0 + c.object_mass_error, np.asarray(c.object_com_error, dtype=float)
    if scale == 1.0 and not e.any():
        return true
    shift = np.eye(4)
    shift[:3, 3] = -e  # the true CoM frame seen from the believed one
    believed = ObjectModel()
    believed.mass, believed.inertia = true.mass * scale, np.asarray(true.inertia) * scale
    believed.grasp_a = shift @ np.asarray(true.grasp_a)
    believed.grasp_b = shift @ np.asarray(true.grasp_b)
    return believed


class _FullModel:
    """[Shahbazi] eqs. (8)-(16), (21) with the object of ``believed_object`` (by default the true
    one): ``bimanual.Controller``. The controller tracks the CoM frame it believes in; it receives
    the reference carried rigidly onto that frame (``offset``: its placement in the true CoM
    frame), so both follow the same rigid motion. ``set_object`` gives it another object (online
    identification) and moves the offset with it."""

    def __init__(self, setup: Setup):
        c = setup.controller
        cost = CostKind.TORQUE if c.cost == "torque" else CostKind.CONTACT_FORCE
        self.effort, limits = controller_torque_limits(setup)
        pads = surface_contacts(setup) if setup.grasp.friction_cones else (None, None)
        system = setup.system
        self.true_object = system.object
        believed = believed_object(setup)
        if believed is not system.object:
            system = copy_system(system)
            system.object = believed
        self.offset = self.placement_of(believed)
        self.ctrl = Controller(system, cost=cost, kp=c.kp, kd=c.kd, posture_kp=c.posture_kp,
                               posture_kd=c.posture_kd, q_posture=np.asarray(setup.q0),
                               squeeze_des=list(c.squeeze_des) or None, torque_limits=limits,
                               contact_a=pads[0], contact_b=pads[1])
        self.k = setup.k
        self.valid = True
        self.stop_reason = ""
        self.extras = {}

    def placement_of(self, obj: ObjectModel) -> np.ndarray | None:
        """(4, 4) the CoM frame of ``obj`` in the true CoM frame; None when they coincide."""
        X = np.asarray(self.true_object.grasp_a) @ np.linalg.inv(np.asarray(obj.grasp_a))
        return None if np.allclose(X, np.eye(4), rtol=0.0, atol=1e-15) else X

    def set_object(self, obj: ObjectModel) -> None:
        """The controller's object from now on (``Controller.set_object``), and the offset."""
        self.ctrl.set_object(obj)
        self.offset = self.placement_of(obj)

    def step(self, s: PlantState, ref: tuple, _prev: PeriodRecord | None) -> np.ndarray:
        if self.offset is not None:
            ref = rigid_offset(*ref, self.offset)
        status = self.ctrl.try_step(s.q, s.v, *ref)
        c, k = self.ctrl, self.k
        if status == Status.INFEASIBLE:  # no torque within the limits: stop, say where
            self.stop_reason = f"infeasible: {c.last_report.describe()}"
            self.extras = {"limit_status": "infeasible"}
            return np.zeros(c.system.nu)
        if status not in (Status.OK, Status.CONSTRAINED, Status.RELAXED):
            c.step(s.q, s.v, *ref)  # raises the failed check's exception
        tau = np.array(c.tau)
        self.extras = {"limit_status": c.limit_report["status"] or "analytic",
                       "internal_forces": np.array(c.internal_forces)}
        if self.effort is not None:  # the commanded torque against the robot's limits
            self.extras["torque_ratio"] = float(np.max(np.abs(tau) / self.effort))
        self.lambda_hat = np.array(c.lambda_c).reshape(-1, k)
        self.lambda_m = np.array(c.lambda_m).reshape(-1, k)
        self.lambda_s = np.array(c.lambda_s).reshape(-1, k)
        self.controlled_point_error = np.array(c.pose_error)
        return tau


class _ModelFree:
    """Eqs. (17)-(20): a rough object (the settings' mass and inertia, CoM midway between the
    grasp points at q0). The controller tracks the frame it assumes; it receives the reference
    carried rigidly onto that frame (its placement in the true object frame is fixed:
    grasp_a^true (grasp_a^rough)^-1), so both follow the same rigid motion when it tracks well."""

    def __init__(self, setup: Setup):
        c, mf = setup.controller, setup.controller.model_free
        rough = copy_system(setup.system)
        rough.object = rough_object_midway(rough, np.asarray(setup.q0), mf.mass,
                                           np.array(mf.inertia, dtype=float))
        self.ctrl = ModelFreeController(rough, delay_steps=mf.delay_steps, kp=c.kp, kd=c.kd,
                                        initial_estimate=mf.initial_estimate)
        self.offset = np.asarray(setup.system.object.grasp_a) @ np.linalg.inv(np.asarray(rough.object.grasp_a))
        self.tde = mf.tde_acceleration
        self.k, self.planar, self.nv = setup.k, setup.planar, setup.system.nv

    def step(self, s: PlantState, ref: tuple, prev: PeriodRecord | None) -> np.ndarray:
        pose_c, v_c, a_c = rigid_offset(*ref, self.offset)
        if prev is None:
            a_meas = np.zeros(self.nv)
        else:
            a_meas = {"start_of_hold": prev.a_after, "end_of_hold": prev.a_end,
                      "mean": prev.a_mean}[self.tde]
        tau = np.array(self.ctrl.step(s.q, s.v, pose_c, v_c, a_c, a_meas))
        self.valid = bool(self.ctrl.estimate_ready)
        self.lambda_hat = np.array(self.ctrl.lambda_predicted).reshape(-1, self.k)
        self.lambda_m = self.lambda_s = None  # split by the loop with the plant's grasp matrix
        T_c = planar_pose(pose_c) if self.planar else pose_c
        self.controlled_point_error = pose_error(T_c, s.T_o @ self.offset, self.planar)
        return tau


def make_monitoring(setup: Setup, ctrl, period: float):
    """The estimators of ``[monitor]`` and ``[identification]`` (``bimanual.sim.monitoring``) for
    the full-model controller ``ctrl``."""
    if not isinstance(ctrl, _FullModel):
        raise InvalidArgumentError("[monitor] enabled / [identification] enabled: expected "
                                   "[controller] type = 'full_model' (the model-free controller "
                                   "predicts its wrenches from delayed estimates, not a model)")
    from bimanual.sim.monitoring import Monitoring

    return Monitoring(setup, ctrl, period, make_model_free=lambda: _ModelFree(setup))


def make_controller(setup: Setup):
    if setup.system.grasp_count > 2 or setup.system.world_contacts:  # the whole-body controller
        from bimanual.sim.whole_body_control import WholeBodyControl

        return WholeBodyControl(setup)
    if setup.controller.type == "full_model":
        return _FullModel(setup)
    if setup.controller.type == "model_free":
        return _ModelFree(setup)
    raise InvalidArgumentError(
        f"controller type: expected 'full_model' or 'model_free', got {setup.controller.type!r}")


def divergence_hint(setup: Setup) -> str:
    """The likely cause of a diverged run, from the settings alone (a hint, not a diagnosis)."""
    c, T = setup.controller, 1.0 / setup.controller.rate_hz
    if c.kp * T * T > 1.0 or c.kd * T > 2.0:
        return (f"likely the object PD gains are too high for the control rate (k_p T^2 = "
                f"{c.kp * T * T:.3g}, k_d T = {c.kd * T:.3g} with T = {T:g} s; keep them below 1 and 2)")
    if c.type == "model_free":
        rough, true = c.model_free.mass, setup.system.object.mass
        if rough > 2.0 * true:
            # time-delay estimation is stable for a rough inertia below about twice the true one
            # (in sweeps/robustness.toml a 0.22 kg box diverged with 1 kg, not with 0.7 kg)
            return (f"likely the model-free controller's rough object mass ([controller.model_free]"
                    f" mass = {rough:g} kg) is too far above the object's ({true:.3g} kg): "
                    f"time-delay estimation with a rough inertia above about twice the true one "
                    f"can diverge; give it a lighter one")
    h = setup.plant.step_s
    if setup.plant.type == "pinocchio":
        b = setup.plant.pinocchio
        if b.baumgarte_kp * h * h > 1.0 or b.baumgarte_kd * h > 2.0:
            return (f"likely the plant's Baumgarte gains are too high for its step "
                    f"(baumgarte_kp h^2 = {b.baumgarte_kp * h * h:.3g}, baumgarte_kd h = "
                    f"{b.baumgarte_kd * h:.3g} with h = {h:g} s; keep them below 1 and 2)")
    if setup.plant.type == "mujoco" and setup.grasp.contact == "surface":
        m = setup.plant.mujoco
        return (f"likely the controller asks the pads for more than friction gives, or MuJoCo's "
                f"contacts or welds are too stiff for the step (contact_solref = "
                f"{tuple(m.contact_solref)}, weld_solref = {tuple(m.weld_solref)}, step "
                f"{setup.plant.step_s:g} s)")
    if setup.plant.type == "mujoco":
        m = setup.plant.mujoco
        return (f"likely MuJoCo's welds are too stiff or underdamped for the step (solref = "
                f"{tuple(m.weld_solref)}, step {setup.plant.step_s:g} s)")
    return "check the object's mass and inertia, gravity and the plant step"


def control_periods(setup: Setup, horizon_s: float | None = None) -> int:
    """Control periods in a run of ``horizon_s`` (default: the setup's)."""
    horizon = setup.horizon_s if horizon_s is None else horizon_s
    rate = setup.controller.rate_hz
    periods = horizon * rate if np.isfinite(horizon) and horizon > 0 else 0.0
    return int(round(periods)) if np.isfinite(periods) else 2 ** 62  # 1e308 s at 200 Hz overflows


def plant_steps(setup: Setup, horizon_s: float | None = None) -> int:
    """Plant steps in a run of ``horizon_s``: what ``run`` reports to its progress callback."""
    return control_periods(setup, horizon_s) * substeps(setup.controller.rate_hz, setup.plant.step_s)


def run(setup: Setup, plant: Plant | None = None, horizon_s: float | None = None,
        progress: Callable[[int], None] | None = None) -> Log:
    """Simulate ``setup`` for ``horizon_s`` (default: the setup's) on ``plant`` (default: the
    setup's). ``progress(n)`` is called after each control period with its number of plant steps.
    Raises SimulationDiverged when the plant's state stops being finite."""
    wall0 = time.perf_counter()
    c = setup.controller
    plant = plant if plant is not None else make_plant(setup)
    n_sub = substeps(c.rate_hz, plant.step_s)
    if n_sub < 1:
        raise InvalidArgumentError(
            f"step_s: expected a plant step that divides the control period 1/{c.rate_hz:g} s, "
            f"got {plant.step_s:g} s")
    if n_sub > MAX_SUBSTEPS:
        raise InvalidArgumentError(
            f"step_s: expected at most {MAX_SUBSTEPS} plant steps per control period "
            f"1/{c.rate_hz:g} s, got {n_sub} (step {plant.step_s:g} s)")
    period = 1.0 / c.rate_hz
    horizon = setup.horizon_s if horizon_s is None else horizon_s
    n = control_periods(setup, horizon)
    if n < 1:
        raise InvalidArgumentError(f"horizon_s: expected at least one control period "
                                   f"({period:g} s), got {horizon!r}")
    if n * n_sub > MAX_PLANT_STEPS:
        raise InvalidArgumentError(
            f"horizon_s: expected at most {MAX_PLANT_STEPS} plant steps in a run, got {n * n_sub} "
            f"({horizon:g} s at a step of {plant.step_s:g} s)")
    nbytes = Log.bytes_per_step(setup.system.nq, setup.system.nv, setup.system.nu, setup.k,
                                len(plant.contact_names)) * n
    if nbytes > MAX_LOG_BYTES:
        raise InvalidArgumentError(f"horizon_s: the run's log would take {nbytes / 2**30:.3g} GiB, "
                                   f"expected at most {MAX_LOG_BYTES / 2**30:g} GiB; shorten the "
                                   f"horizon or lower the control rate")
    if c.type == "model_free" and c.model_free.delay_steps >= n:
        raise InvalidArgumentError(
            f"delay_steps: expected fewer than the run's {n} control periods (the model-free "
            f"controller predicts nothing before L periods), got {c.model_free.delay_steps}")
    system, k, planar = setup.system, setup.k, setup.planar
    ctrl = make_controller(setup)
    log = Log.empty(n, system.nq, system.nv, system.nu, k, plant.contact_names, name=setup.name,
                    plant=plant.name, controller=c.type, cost=c.cost, control_rate_hz=c.rate_hz,
                    plant_step_s=plant.step_s, planar=planar)
    sensor_settings = getattr(setup, "sensors", None)
    sensors = (Sensors(sensor_settings, k, c.rate_hz)
               if sensor_settings is not None and sensor_settings.enabled else None)
    monitoring = None
    if setup.monitor.enabled or setup.identification.enabled:
        monitoring = make_monitoring(setup, ctrl, period)
    record = None
    for i in range(n):
        t = i * period
        s = plant.state()
        ref = setup.reference.sample(t)
        T_des = planar_pose(ref[0]) if planar else ref[0]
        s_ctrl = s if monitoring is None else monitoring.controller_state(s)
        tau = ctrl.step(s_ctrl, ref, record)
        for key, value in getattr(ctrl, "extras", {}).items():  # the controller's status, z
            log.extras.setdefault(key, []).append(value)
        if getattr(ctrl, "stop_reason", ""):
            log.truncate(i)
            log.stopped = f"{ctrl.stop_reason} (t = {t:.4g} s)"
            break
        T_a, T_b = (np.asarray(T) for T in system.hand_poses(s.q))
        p_o = s.T_o[:3, 3]
        G_o = np.asarray(grasp_matrix(system.task_space, p_o - T_a[:3, 3], p_o - T_b[:3, 3]))  # (2k, k)
        if ctrl.lambda_m is None:
            ctrl.lambda_m, ctrl.lambda_s = split_one(G_o, ctrl.lambda_hat)
        try:
            record = plant.hold(tau, n_sub)
        except SimulationDiverged as e:
            log.truncate(i)
            raise SimulationDiverged(f"{setup.name}: the {plant.name} plant diverged: {e}; "
                                     f"{divergence_hint(setup)}") from None
        log.t[i], log.T_des[i], log.T_o[i] = t, T_des, s.T_o
        log.pose_error[i] = pose_error(T_des, s.T_o, planar)
        log.controlled_point_error[i] = ctrl.controlled_point_error
        log.q[i], log.v[i], log.tau[i], log.valid[i] = s.q, s.v, tau, ctrl.valid
        log.lambda_hat[i], log.lambda_m_hat[i], log.lambda_s_hat[i] = (
            ctrl.lambda_hat, ctrl.lambda_m, ctrl.lambda_s)
        log.lambda_after[i], log.lambda_end[i] = record.lambda_after, record.lambda_end
        log.G[i] = G_o.reshape(-1, k, k)
        log.closure_position[i] = record.closure_position
        log.closure_orientation[i] = record.closure_orientation
        after = plant.state()
        extras = record.extras
        if sensors is not None:
            ideal = extras.get("ft_ideal", record.lambda_end)
            extras = {**extras, "ft_ideal": ideal, **sensors.period(t + period, after.q, ideal)}
        if monitoring is not None and np.all(np.isfinite(after.q)):
            extras = {**extras, **monitoring.after_hold(t + period, after, extras, tau, ctrl,
                                                          record)}
            ctrl = monitoring.react(ctrl, t + period)
        for key, value in extras.items():  # sensor readings, slip, ...: one entry per step
            log.extras.setdefault(key, []).append(value)
        if progress is not None:
            progress(n_sub)
        if not (np.all(np.isfinite(after.q)) and np.all(np.isfinite(after.v))
                and np.all(np.isfinite(record.lambda_end))):
            log.truncate(i + 1)
            raise SimulationDiverged(
                f"{setup.name}: the {plant.name} plant diverged at t = {t + period:.4g} s "
                f"(non-finite state); {divergence_hint(setup)}")
        if record.extras.get("dropped"):
            log.truncate(i + 1)
            log.stopped = f"the object was dropped at t = {t + period:.4g} s (a pad lost contact)"
            break
    if monitoring is not None:
        log.records.update(monitoring.records(log))
    if system.world_contacts:
        from bimanual.sim.standing_metrics import standing_record

        log.records["standing"] = standing_record(system, log)
    log.wall_time_s = time.perf_counter() - wall0
    return log
