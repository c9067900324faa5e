"""The simulation study of [Shahbazi] section IV: settings, runs, rate sweep and summary.

Two named variants (issue 3):

- ``paper``: the printed text (q0 as printed, gravity on, no joint damping). What the text leaves
  open takes the same values as in ``authors``: arm bases at (+-0.25, 0), the triangle's corners,
  k_p = 200, k_d = 40. The forces are compared right after each torque update, and the model-free
  estimate (19) takes q-ddot at t - L itself (right after the torque update at t - L), which is how
  eq. (19) reads.
- ``authors``: what appear to be the authors' original settings: third joints of q0 at -pi/6 and
  +pi/6, third link's inertia computed with 1.5 kg, gravity off, viscous joint damping 2 N m s/rad
  in model and plant, forces logged and the model-free previous q-ddot taken at the end of each
  hold interval.

Runs: case 1 (min 1/2 tau^T tau, W = I), case 2 (min 1/2 lambda^T lambda, W_lambda = I), the
object-model-free controller (case 1's cost, M_bar_o = diag(1 kg, 1 kg, 0.1 kg m^2), CoM assumed
midway between the grasp points) at several loop rates.

Every run drives the closed-chain plant of ``bimanual.plant`` (Pinocchio's constrained dynamics
of arms + object body, not the controller's formulation) under a zero-order hold.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from bimanual._core import (
    Controller,
    CostKind,
    InvalidArgumentError,
    ModelFreeController,
    SystemModel,
    rough_object_midway,
)
from bimanual.plant import ClosedChainPlant, PlantSettings, planar_coordinates
from bimanual.systems import paper_planar_system
from bimanual.trajectory import PiecewiseQuintic, rigid_offset_reference

SCHEMA = 1
VARIANTS = ("paper", "authors")
FORCE_SAMPLING = ("after_update", "end_of_hold")
TDE_ACCELERATION = ("start_of_hold", "end_of_hold", "mean")

#: What the paper states, for the report's comparison (section IV-B).
PAPER_CLAIMS = {
    "model_free_worst_error_pct_200hz": 24.6,  # "the least accuracy, in the y component"
    "model_free_worst_error_pct_1000hz": 7.1,
}

TRIANGLE = ((0.0, 0.9, 0.0), (-0.5, 0.5, math.pi / 3), (0.5, 0.5, -math.pi / 3))
Q0_PRINTED = (math.pi / 3, math.pi / 3, -math.pi / 3, 2 * math.pi / 3, -math.pi / 3, math.pi / 3)
Q0_AUTHORS = (math.pi / 3, math.pi / 3, -math.pi / 6, 2 * math.pi / 3, -math.pi / 3, math.pi / 6)
SWEEP_RATES_HZ = (100.0, 125.0, 160.0, 200.0, 250.0, 400.0, 500.0, 800.0, 1000.0, 2000.0)


@dataclass(frozen=True)
class VariantSettings:
    """Everything a reproduction depends on. Units in the comments; angles in radians."""

    name: str = "paper"
    # --- the planar system (PlanarPaperParameters) ---
    base_x_a: float = 0.25  #: arm a's base (x, 0), the "right arm" of Figs. 4, 5, 9 [m]
    base_x_b: float = -0.25  #: arm b's base [m]
    q0: tuple = Q0_PRINTED  #: initial joint positions, arm a then arm b [rad]
    link_mass: tuple = (1.5, 1.5, 1.0)  #: [kg]
    link_inertia_mass: tuple = (1.5, 1.5, 1.0)  #: masses the links' I_zz are computed with [kg]
    link_length: tuple = (0.4, 0.4, 0.15)  #: [m]
    link_width: float = 0.1  #: w of the cuboid links [m]
    object_mass: float = 2.0  #: m_o [kg]
    object_izz: float = 0.0142  #: I_zz,o [kg m^2]
    object_z0: tuple = (0.0, 0.9, 0.0)  #: object pose at q0 (x [m], y [m], theta [rad])
    gravity: float = 9.81  #: along -y [m/s^2]
    damping: float = 0.0  #: viscous joint damping, model and plant [N m s/rad]
    # --- the reference (Fig. 2): a closed triangle of quintic segments ---
    corners: tuple = TRIANGLE  #: (x [m], y [m], theta [rad]) corners, starting at z_o,0
    duration_s: float = 4.5  #: whole triangle, three equal sides [s]
    horizon_s: float | None = None  #: simulated time; None = duration_s [s]
    # --- the controllers ---
    kp: float = 200.0  #: object PD of eq. (21) [1/s^2]
    kd: float = 40.0  #: [1/s]
    control_rate_hz: float = 200.0  #: rate of cases 1 and 2 [Hz]
    model_free_rates_hz: tuple = (200.0, 1000.0)  #: the two model-free runs [Hz]
    model_free_mass: float = 1.0  #: M_bar_o = diag(m, m, I) [kg]
    model_free_inertia: tuple = (0.1, 0.1, 0.1)  #: inertia diagonal; the plane uses zz [kg m^2]
    delay_steps: int = 1  #: L in control periods (L = 5 ms at 200 Hz)
    tde_acceleration: str = "start_of_hold"  #: q-ddot(t - L) of eq. (19): see TDE_ACCELERATION
    force_sampling: str = "after_update"  #: when the plant's true force is compared
    sweep_rates_hz: tuple = SWEEP_RATES_HZ  #: model-free force prediction error vs rate [Hz]
    # --- the plant ---
    plant: PlantSettings = field(default_factory=PlantSettings)
    # --- outputs ---
    gif_frames: int = 60  #: frames of motion.gif
    gif_dpi: int = 80
    figure_dpi: int = 120

    def validate(self) -> None:
        if self.name not in VARIANTS:
            raise InvalidArgumentError(f"name: expected one of {VARIANTS}, got {self.name!r}")
        if self.force_sampling not in FORCE_SAMPLING:
            raise InvalidArgumentError(
                f"force_sampling: expected one of {FORCE_SAMPLING}, got {self.force_sampling!r}"
            )
        if self.tde_acceleration not in TDE_ACCELERATION:
            raise InvalidArgumentError(
                f"tde_acceleration: expected one of {TDE_ACCELERATION}, got {self.tde_acceleration!r}"
            )
        self.plant.validate()
        for rate in (self.control_rate_hz, *self.model_free_rates_hz, *self.sweep_rates_hz):
            substeps(rate, self.plant.step_s)

    @property
    def horizon(self) -> float:
        return self.duration_s if self.horizon_s is None else self.horizon_s

    def fast(self) -> "VariantSettings":
        """The test mode: the first side of the triangle only, fewer sweep points, small GIF."""
        return replace(self, horizon_s=self.duration_s / 3, sweep_rates_hz=(100.0, 200.0, 1000.0, 2000.0),
                       gif_frames=12, gif_dpi=40, figure_dpi=60)

    def system(self) -> SystemModel:
        """The planar system of these settings (every parameter passed explicitly)."""
        return paper_planar_system(
            "paper",
            base_x_a=self.base_x_a, base_x_b=self.base_x_b, q0=np.array(self.q0, dtype=float),
            link_mass=list(self.link_mass), link_inertia_mass=list(self.link_inertia_mass),
            link_length=list(self.link_length), link_width=self.link_width,
            object_mass=self.object_mass, object_izz=self.object_izz,
            object_z0=np.array(self.object_z0, dtype=float), gravity=self.gravity,
            damping=self.damping,
        )

    def reference(self) -> PiecewiseQuintic:
        return PiecewiseQuintic.closed_loop(self.corners, self.duration_s)


def paper_settings() -> VariantSettings:
    return VariantSettings(name="paper")


def authors_settings() -> VariantSettings:
    return VariantSettings(
        name="authors", q0=Q0_AUTHORS, link_inertia_mass=(1.5, 1.5, 1.5), gravity=0.0,
        damping=2.0, tde_acceleration="end_of_hold", force_sampling="end_of_hold",
    )


def variant_settings(name: str, fast: bool = False) -> VariantSettings:
    if name == "paper":
        s = paper_settings()
    elif name == "authors":
        s = authors_settings()
    else:
        raise InvalidArgumentError(f"variant: expected one of {VARIANTS}, got {name!r}")
    return s.fast() if fast else s


def substeps(rate_hz: float, plant_step_s: float) -> int:
    """Plant steps per control period; the period must be a whole number of plant steps."""
    n = round(1.0 / (rate_hz * plant_step_s))
    if n < 1 or abs(n * plant_step_s * rate_hz - 1.0) > 1e-9:
        raise InvalidArgumentError(
            f"control rate {rate_hz} Hz: expected a period that is a whole number (>= 1) of plant "
            f"steps of {plant_step_s} s"
        )
    return n


def wrap_angle(x):
    return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


# --- one run -----------------------------------------------------------------------------------
@dataclass
class RunLog:
    """What one run logged, one row per control step k at t_k = k / rate.

    Forces are (2k) = [lambda_a; lambda_b], forces of the object on the hands, world-aligned at the
    grasp point, linear first [N, N, N m]."""

    name: str
    control_rate_hz: float
    plant_step_s: float
    t: np.ndarray  # (N) [s]
    z_des: np.ndarray  # (N, 3) reference of the object's CoM
    z_o: np.ndarray  # (N, 3) the plant's object CoM at t_k
    error: np.ndarray  # (N, 3) z_des - z_o (theta wrapped)
    controlled_point_error: np.ndarray  # (N, 3) error of the point the controller tracks
    q: np.ndarray  # (N, nq) arms
    tau: np.ndarray  # (N, nu)
    lambda_hat: np.ndarray  # (N, 6) the controller's force (eq. (12)+(2), or (14) model-free)
    lambda_m: np.ndarray  # (N, 6) its motion-inducing part, eq. (16)
    lambda_s: np.ndarray  # (N, 6) its squeeze part
    lambda_after: np.ndarray  # (N, 6) the plant's true force right after the torque update at t_k
    lambda_end: np.ndarray  # (N, 6) ... at the end of the hold interval, t_{k+1}^-
    valid: np.ndarray  # (N) bool: the steps the prediction error counts (model-free: estimate ready)
    closure_error_max: float = 0.0  # [m]
    closure_orientation_error_max: float = 0.0  # [rad]
    wall_time_s: float = 0.0


def planar_grasp_matrices(theta: np.ndarray, system: SystemModel) -> np.ndarray:
    """G_o = [G_oa; G_ob] (N, 6, 3), eq. (3), of the planar object at orientations theta (N).

    G_oi = [[1, 0, p_y], [0, 1, -p_x], [0, 0, 1]] with p = p_{o/i} = -R(theta) r_i, r_i the grasp
    point in the object frame."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    G = np.zeros((theta.size, 6, 3))
    for i, grasp in enumerate((system.object.grasp_a, system.object.grasp_b)):
        rx, ry = np.asarray(grasp)[0, 3], np.asarray(grasp)[1, 3]
        px, py = -(c * rx - s * ry), -(s * rx + c * ry)
        G[:, 3 * i:3 * i + 3] = np.eye(3)
        G[:, 3 * i, 2], G[:, 3 * i + 1, 2] = py, -px
    return G


def force_split(G_o: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (16), unweighted pseudo-inverse: lambda_m = G_o (G_o^T G_o)^-1 G_o^T lambda,
    lambda_s = lambda - lambda_m, for G_o (N, 2k, k) and lambda (N, 2k).

    The orthogonal projector onto range(G_o) does not depend on where the CoM is assumed (moving
    the CoM multiplies G_o on the right by an invertible matrix), so the true and the rough
    object split a force the same way."""
    Gt = np.swapaxes(G_o, 1, 2)
    y = np.linalg.solve(Gt @ G_o, (Gt @ lam[..., None]))
    lm = (G_o @ y)[..., 0]
    return lm, lam - lm


def simulate(
    settings: VariantSettings,
    kind: str,
    rate_hz: float,
    progress: Callable[[int], None] | None = None,
) -> RunLog:
    """One run: ``kind`` is "case1", "case2" or "model_free"; ``rate_hz`` the control rate.

    At each control instant t_k the controller reads the plant's (q, v) and the reference, and
    its torque is held for the control period. The plant's true force is read twice: right after
    the update (the first plant step's constrained dynamics, under the new torque, at the state of
    t_k) and at the end of the hold (the state of t_{k+1} under the same torque).
    """
    settings.validate()
    wall0 = time.perf_counter()
    system = settings.system()
    q0 = np.asarray(system.reference_configuration)
    plant = ClosedChainPlant(system, settings.plant)
    ref = settings.reference()
    period = 1.0 / rate_hz
    n_sub = substeps(rate_hz, settings.plant.step_s)
    n_ctrl = int(round(settings.horizon / period))
    nu, nv = system.nu, system.nv

    if kind in ("case1", "case2"):
        cost = CostKind.TORQUE if kind == "case1" else CostKind.CONTACT_FORCE
        ctrl = Controller(system, cost=cost, kp=settings.kp, kd=settings.kd)
        offset = np.zeros(3)
    elif kind == "model_free":
        rough = settings.system()  # a copy whose object we replace
        rough.object = rough_object_midway(
            rough, q0, settings.model_free_mass, np.array(settings.model_free_inertia, dtype=float)
        )
        mf = ModelFreeController(rough, delay_steps=settings.delay_steps, kp=settings.kp, kd=settings.kd)
        # The controller tracks its assumed CoM frame; give it the triangle carried rigidly onto
        # that frame (its placement in the true object frame is fixed: grasp_a^true grasp_a^rough^-1).
        offset = planar_coordinates(
            np.asarray(system.object.grasp_a) @ np.linalg.inv(np.asarray(rough.object.grasp_a))
        )
    else:
        raise InvalidArgumentError(f"kind: expected 'case1', 'case2' or 'model_free', got {kind!r}")

    N = n_ctrl
    log = {name: np.full((N, 3), np.nan) for name in ("z_des", "z_o", "error", "cp_error")}
    log.update({name: np.full((N, 6), np.nan) for name in
                ("lambda_hat", "lambda_m", "lambda_s", "lambda_after", "lambda_end")})
    tau_log = np.full((N, nu), np.nan)
    q_log = np.full((N, system.nq), np.nan)
    valid = np.ones(N, dtype=bool)
    a_start = a_end = np.zeros(nv)
    v_prev = np.zeros(nv)

    for k in range(N):
        t = k * period
        q, v = plant.q_arms, plant.v_arms
        z, vz, az = ref.sample(t)
        z_o = plant.object_pose()
        log["z_des"][k], log["z_o"][k] = z, z_o
        e = z - z_o
        e[2] = wrap_angle(e[2])
        log["error"][k] = e
        q_log[k] = q
        if kind == "model_free":
            zc, vc, ac = rigid_offset_reference(z, vz, az, offset)
            a_meas = {"start_of_hold": a_start, "end_of_hold": a_end,
                      "mean": (v - v_prev) / period}[settings.tde_acceleration]
            tau = np.array(mf.step(q, v, zc, vc, ac, a_meas))
            valid[k] = mf.estimate_ready
            lam_hat = np.array(mf.lambda_predicted)
            lm = ls = np.full(6, np.nan)  # split after the run, see below
            zcp = zc - rigid_offset_reference(z_o, np.zeros(3), np.zeros(3), offset)[0]
            zcp[2] = wrap_angle(zcp[2])
            log["cp_error"][k] = zcp
        else:
            tau = np.array(ctrl.step(q, v, z, vz, az))
            lam_hat, lm, ls = np.array(ctrl.lambda_c), np.array(ctrl.lambda_m), np.array(ctrl.lambda_s)
            log["cp_error"][k] = np.array(ctrl.pose_error)
        tau_log[k] = tau
        log["lambda_hat"][k], log["lambda_m"][k], log["lambda_s"][k] = lam_hat, lm, ls

        plant.step(tau)  # its first dynamics call: state of t_k, new torque
        log["lambda_after"][k] = plant.contact_force
        a_start = plant.a_arms
        plant.hold(tau, n_sub - 1)
        plant.forward(tau)  # state of t_{k+1}, torque of t_k: the end of the hold
        log["lambda_end"][k] = plant.contact_force
        a_end = plant.a_arms
        v_prev = v
        if progress is not None:
            progress(n_sub)

    if kind == "model_free":
        # Eq. (16) on the predicted force. The model-free controller has no lambda_m, lambda_s of
        # its own; the split needs only the grasp points' relative geometry (see force_split).
        G = planar_grasp_matrices(log["z_o"][:, 2], system)
        log["lambda_m"], log["lambda_s"] = force_split(G, log["lambda_hat"])

    return RunLog(
        name=kind, control_rate_hz=rate_hz, plant_step_s=settings.plant.step_s,
        t=np.arange(N) * period, z_des=log["z_des"], z_o=log["z_o"], error=log["error"],
        controlled_point_error=log["cp_error"], q=q_log, tau=tau_log,
        lambda_hat=log["lambda_hat"], lambda_m=log["lambda_m"], lambda_s=log["lambda_s"],
        lambda_after=log["lambda_after"], lambda_end=log["lambda_end"], valid=valid,
        closure_error_max=plant.closure_position_error_max,
        closure_orientation_error_max=plant.closure_orientation_error_max,
        wall_time_s=time.perf_counter() - wall0,
    )


# --- metrics -----------------------------------------------------------------------------------
def rms(x: np.ndarray) -> np.ndarray:
    """Root mean square over time (axis 0)."""
    return np.sqrt(np.mean(np.square(x), axis=0))


def prediction_error_pct(lam_hat: np.ndarray, lam: np.ndarray, valid: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Arm a's force prediction error per component (x, y, theta) [%]:
    100 RMS(lambda_hat - lambda) / RMS(lambda) and 100 max|lambda_hat - lambda| / max|lambda|,
    over the control steps marked ``valid``."""
    d = (lam_hat - lam)[valid, :3]
    ref = lam[valid, :3]
    return 100.0 * rms(d) / rms(ref), 100.0 * np.max(np.abs(d), axis=0) / np.max(np.abs(ref), axis=0)


def prediction_error_argmax_time(log: "RunLog", lam: np.ndarray) -> np.ndarray:
    """Time [s] (x, y, theta) at which arm a's |lambda_hat - lambda| peaks over the valid steps."""
    d = np.abs(log.lambda_hat - lam)[:, :3]
    d[~log.valid] = -np.inf
    return log.t[np.argmax(d, axis=0)]


def true_force(log: RunLog, sampling: str) -> np.ndarray:
    return log.lambda_after if sampling == "after_update" else log.lambda_end


def run_summary(log: RunLog, settings: VariantSettings, system: SystemModel) -> dict:
    """The RUN record of summary.json (schema 1) plus added keys."""
    out = {
        "control_rate_hz": float(log.control_rate_hz),
        "duration_s": float(len(log.t) / log.control_rate_hz),
        "plant_step_s": float(log.plant_step_s),
        "tracking_error_max": np.max(np.abs(log.error), axis=0).tolist(),
        "tracking_error_rms": rms(log.error).tolist(),
        "torque_sq_mean": float(np.mean(np.sum(np.square(log.tau), axis=1))),
        "motion_force_rms": rms(log.lambda_m).tolist(),
        "squeeze_force_rms": rms(log.lambda_s).tolist(),
    }
    per_instant = {}
    for sampling in FORCE_SAMPLING:
        per_instant[sampling] = prediction_error_pct(log.lambda_hat, true_force(log, sampling), log.valid)
    pct, pct_max = per_instant[settings.force_sampling]
    out["force_prediction_error_pct"] = pct.tolist()
    out["force_prediction_error_max_pct"] = pct_max.tolist()
    out["closure_error_max"] = float(log.closure_error_max)
    out["wall_time_s"] = float(log.wall_time_s)
    # --- added keys (schema 1 allows additions) ---
    out["controller"] = "model_free" if log.name == "model_free" else "full_model"
    out["cost"] = "contact_force" if log.name == "case2" else "torque"
    out["force_sampling"] = settings.force_sampling
    for sampling in FORCE_SAMPLING:
        out[f"force_prediction_error_pct_{sampling}"] = per_instant[sampling][0].tolist()
        out[f"force_prediction_error_max_pct_{sampling}"] = per_instant[sampling][1].tolist()
    out["force_prediction_error_max_time_s"] = prediction_error_argmax_time(
        log, true_force(log, settings.force_sampling)).tolist()
    out["force_rms_arm_a"] = rms(true_force(log, settings.force_sampling)[log.valid, :3]).tolist()
    out["closure_orientation_error_max"] = float(log.closure_orientation_error_max)
    out["controlled_point_tracking_error_max"] = np.max(np.abs(log.controlled_point_error), axis=0).tolist()
    G = planar_grasp_matrices(log.z_o[:, 2], system)
    lm_true, ls_true = force_split(G, log.lambda_after)
    out["true_motion_force_rms"] = rms(lm_true).tolist()
    out["true_squeeze_force_rms"] = rms(ls_true).tolist()
    out["prediction_steps_excluded"] = int(np.count_nonzero(~log.valid))
    return out


def run_key(kind: str, rate_hz: float) -> str:
    return f"model_free_{int(round(rate_hz))}hz" if kind == "model_free" else kind


def planned_runs(settings: VariantSettings) -> list[tuple[str, float, str]]:
    """(kind, rate, tde_acceleration) of every run: the two cases, the model-free rates and the
    sweep under the variant's q-ddot sampling, then the model-free rates under the other two."""
    tde = settings.tde_acceleration
    runs = [("case1", settings.control_rate_hz, tde), ("case2", settings.control_rate_hz, tde)]
    rates = sorted(set(settings.model_free_rates_hz) | set(settings.sweep_rates_hz))
    runs += [("model_free", r, tde) for r in rates]
    runs += [("model_free", r, other) for r in settings.model_free_rates_hz
             for other in TDE_ACCELERATION if other != tde]
    return runs


def plant_steps_of(settings: VariantSettings) -> int:
    """Plant steps of all the runs (for a progress bar)."""
    per_run = int(round(settings.horizon / settings.plant.step_s))
    return per_run * len(planned_runs(settings))


def _error_record(s: dict) -> dict:
    return {
        **{f"force_prediction_error_pct_{m}": s[f"force_prediction_error_pct_{m}"] for m in FORCE_SAMPLING},
        **{f"force_prediction_error_max_pct_{m}": s[f"force_prediction_error_max_pct_{m}"]
           for m in FORCE_SAMPLING},
        "tracking_error_max": s["tracking_error_max"],
    }


def run_variant(settings: VariantSettings, progress: Callable[[int], None] | None = None,
                on_run: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """All runs of one variant. Returns (summary dict as in summary.json, {key: RunLog}).

    Besides the schema-1 keys, the summary holds ``tde_comparison``: the model-free runs at the
    model-free rates with each way of sampling q-ddot for eq. (19)."""
    settings.validate()
    wall0 = time.perf_counter()
    system = settings.system()
    logs: dict[str, RunLog] = {}
    sweep_logs: dict[float, RunLog] = {}
    tde_logs: dict[tuple[float, str], RunLog] = {}
    for kind, rate, tde in planned_runs(settings):
        key = run_key(kind, rate)
        if on_run is not None:
            on_run(key if tde == settings.tde_acceleration else f"{key}, q-ddot {tde}")
        log = simulate(replace(settings, tde_acceleration=tde), kind, rate, progress)
        if kind != "model_free":
            logs[key] = log
        elif tde != settings.tde_acceleration:
            tde_logs[(rate, tde)] = log
        else:
            sweep_logs[rate] = log
            tde_logs[(rate, tde)] = log
            if rate in settings.model_free_rates_hz:
                logs[key] = log
    runs = {key: run_summary(log, settings, system) for key, log in logs.items()}
    sweep = []
    for rate in sorted(settings.sweep_rates_hz):
        s = run_summary(sweep_logs[rate], settings, system)
        sweep.append({
            "control_rate_hz": float(rate),
            "force_prediction_error_pct": s["force_prediction_error_pct"],
            "force_prediction_error_max_pct": s["force_prediction_error_max_pct"],
            **_error_record(s),
        })
    tde_comparison = []
    for rate in settings.model_free_rates_hz:
        for tde in TDE_ACCELERATION:
            s = run_summary(tde_logs[(rate, tde)], settings, system)
            tde_comparison.append({"control_rate_hz": float(rate), "tde_acceleration": tde,
                                   **_error_record(s)})
    summary = {
        "schema": SCHEMA,
        "variant": settings.name,
        "runs": runs,
        "rate_sweep": sweep,
        "tde_comparison": tde_comparison,
        "fast": settings.horizon_s is not None,
        "settings": settings_dict(settings),
        "paper_claims": dict(PAPER_CLAIMS),
        "simulation_wall_time_s": time.perf_counter() - wall0,
    }
    return summary, logs


def settings_dict(settings: VariantSettings) -> dict:
    d = asdict(settings)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
