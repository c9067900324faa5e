"""``bimanual simulate SCENARIO.toml --out DIR``: run a scenario, write figures, summary.json,
report.md and an animation.

One run: at each control instant t_k = k / rate the controller reads the plant's arm state
(q, v) and the object reference, its torque is held for the control period (zero-order hold),
and the plant integrates. The plant's contact wrench is read *right after the torque update*
(the plant's dynamics at the state of t_k under the new torque: what the controller predicts)
and at the end of the hold. Both plants report, like the controller, [lambda_a; lambda_b]: the
force and moment of the object on each hand, world-aligned at the grasp point, linear first.

Also runnable as ``python -m bimanual.simulate SCENARIO.toml --out DIR``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")  # offscreen rendering without a display

from bimanual._core import (
    Controller,
    CostKind,
    InvalidArgumentError,
    ModelFreeController,
    TaskSpace,
    rough_object_midway,
)
from bimanual.plant import planar_pose
from bimanual import scenario as scn
from bimanual.se3_trajectory import orientation_error

FORCE_NAMES = ("a: f_x", "a: f_y", "a: f_z", "a: m_x", "a: m_y", "a: m_z",
               "b: f_x", "b: f_y", "b: f_z", "b: m_x", "b: m_y", "b: m_z")
FORCE_ROWS = np.array([0, 1, 2, 6, 7, 8])
MOMENT_ROWS = np.array([3, 4, 5, 9, 10, 11])


# --- plants --------------------------------------------------------------------------------------
def make_plant(built: scn.Built, plant_type: str | None = None, **overrides):
    """The plant of the scenario ("pinocchio" or "mujoco"), reset to q0."""
    s = built.scenario
    kind = plant_type or s.plant.type
    if kind == "pinocchio":
        from bimanual.plant import ClosedChainPlant, PlantSettings

        settings = PlantSettings(
            step_s=overrides.get("step_s", s.plant.step_s), integrator=s.plant.integrator,
            baumgarte_kp=s.plant.baumgarte_kp, baumgarte_kd=s.plant.baumgarte_kd)
        plant = ClosedChainPlant(built.system, settings)
        plant.reset(built.q0)
        plant.name, plant.step_s = "pinocchio", settings.step_s
        return plant
    if kind == "mujoco":
        from bimanual.mujoco_plant import MujocoPlant

        return MujocoPlant(
            built, step_s=overrides.get("step_s", s.plant.step_s),
            solref=overrides.get("solref", s.plant.weld_solref),
            solimp=overrides.get("solimp", s.plant.weld_solimp))
    raise InvalidArgumentError(f"plant: expected one of {scn.PLANTS}, got {kind!r}")


#: Rows of [lambda_a; lambda_b] (12) that a planar force (f_x, f_y, m_z per hand) fills.
PLANAR_FORCE_ROWS = np.array([0, 1, 5, 6, 7, 11])


def _spatial(lam: np.ndarray) -> np.ndarray:
    """A planar force (6) embedded in the spatial layout (12); a spatial one unchanged."""
    if lam.shape == (12,):
        return lam
    out = np.zeros(12)
    out[PLANAR_FORCE_ROWS] = lam
    return out


def grasp_matrix(T_a: np.ndarray, T_b: np.ndarray, p_o: np.ndarray) -> np.ndarray:
    """G_o = [G_oa; G_ob] (12, 6) of eq. (3): G_oi = [[I, [p]x], [0, I]], p = p_o - p_i."""
    G = np.zeros((12, 6))
    for i, T in enumerate((T_a, T_b)):
        p = p_o - T[:3, 3]
        G[6 * i:6 * i + 6] = np.eye(6)
        G[6 * i:6 * i + 3, 3:] = [[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]]
    return G


def squeeze_part(G_o: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Eq. (16), unweighted: lambda_s = lambda - G_o (G_o^T G_o)^-1 G_o^T lambda."""
    return lam - G_o @ np.linalg.solve(G_o.T @ G_o, G_o.T @ lam)


# --- one run -------------------------------------------------------------------------------------
@dataclass
class SpatialLog:
    """One row per control step. Forces (12) = [lambda_a; lambda_b] [N, N m]."""

    t: np.ndarray  # (N) [s]
    p_des: np.ndarray  # (N, 3) reference of the CoM [m]
    p_o: np.ndarray  # (N, 3) the plant's CoM [m]
    R_des: np.ndarray  # (N, 3, 3)
    R_o: np.ndarray  # (N, 3, 3)
    position_error: np.ndarray  # (N, 3) p_des - p_o [m]
    orientation_error: np.ndarray  # (N, 3) log3(R_des R_o^T), world [rad]
    q: np.ndarray  # (N, nq)
    tau: np.ndarray  # (N, nu) [N m]
    lambda_hat: np.ndarray  # (N, 12) controller's prediction, eqs. (12), (2) (model-free: (14))
    lambda_s_hat: np.ndarray  # (N, 12) its squeeze part, eq. (16)
    lambda_after: np.ndarray  # (N, 12) plant, right after the torque update at t_k
    lambda_end: np.ndarray  # (N, 12) plant, at the end of the hold (t_(k+1)^-)
    lambda_s_plant: np.ndarray  # (N, 12) squeeze part of lambda_after
    closure_position: np.ndarray  # (N) [m]
    closure_orientation: np.ndarray  # (N) [rad]
    valid: np.ndarray  # (N) bool (model-free: estimate ready)
    plant: str
    plant_step_s: float
    control_rate_hz: float
    wall_time_s: float = 0.0


def make_controller(built: scn.Built):
    c = built.scenario.controller
    system = built.system
    if c.type == "full_model":
        return Controller(system, cost=CostKind.TORQUE if c.cost == "torque" else CostKind.CONTACT_FORCE,
                          kp=c.kp, kd=c.kd, posture_kp=c.posture_kp, posture_kd=c.posture_kd,
                          q_posture=built.q0)
    rough = scn.build(built.scenario, check_reach=False).system
    rough.object = rough_object_midway(rough, built.q0, c.model_free_mass,
                                       np.array(c.model_free_inertia))
    return ModelFreeController(rough, delay_steps=c.delay_steps, kp=c.kp, kd=c.kd)


def run_spatial(built: scn.Built, horizon_s: float, plant=None,
                progress: Callable[[int], None] | None = None) -> SpatialLog:
    """Simulate the scenario for ``horizon_s`` seconds on ``plant`` (default: the scenario's)."""
    s = built.scenario
    if plant is None:
        plant = make_plant(built)
    wall0 = time.perf_counter()
    rate = s.controller.rate_hz
    period = 1.0 / rate
    n_sub = scn.plant_substeps(rate, plant.step_s)
    if n_sub < 1:
        raise InvalidArgumentError(
            f"plant step {plant.step_s} s: expected a divisor of the control period {period} s")
    N = int(round(horizon_s / period))
    planar = built.system.task_space == TaskSpace.PLANAR
    ctrl = make_controller(built)
    model_free = s.controller.type == "model_free"
    nq, nu = built.system.nq, built.system.nu
    f = lambda *shape: np.full((N, *shape), np.nan)  # noqa: E731  NaN-poisoned logs
    L = dict(p_des=f(3), p_o=f(3), R_des=f(3, 3), R_o=f(3, 3), position_error=f(3),
             orientation_error=f(3), q=f(nq), tau=f(nu), lambda_hat=f(12), lambda_s_hat=f(12),
             lambda_after=f(12), lambda_end=f(12), lambda_s_plant=f(12), closure_position=f(),
             closure_orientation=f())
    valid = np.ones(N, dtype=bool)
    a_start = np.zeros(built.system.nv)
    for k in range(N):
        t = k * period
        q, v = plant.q_arms, plant.v_arms
        z_des, v_des, a_des = built.reference.sample(t)  # planar: z = (x, y, theta); else 4x4
        T_des = planar_pose(z_des) if planar else z_des
        T_o = plant.object_pose()
        if planar and T_o.shape == (3,):
            T_o = planar_pose(T_o)
        L["p_des"][k], L["R_des"][k] = T_des[:3, 3], T_des[:3, :3]
        L["p_o"][k], L["R_o"][k] = T_o[:3, 3], T_o[:3, :3]
        L["position_error"][k] = T_des[:3, 3] - T_o[:3, 3]
        L["orientation_error"][k] = orientation_error(T_des[:3, :3], T_o[:3, :3])
        L["q"][k] = q
        if model_free:
            tau = np.array(ctrl.step(q, v, z_des, v_des, a_des, a_start))
            valid[k] = ctrl.estimate_ready
            lam_hat = _spatial(np.array(ctrl.lambda_predicted))
        else:
            tau = np.array(ctrl.step(q, v, z_des, v_des, a_des))
            lam_hat = _spatial(np.array(ctrl.lambda_c))
        L["tau"][k], L["lambda_hat"][k] = tau, lam_hat
        T_a, T_b = (np.asarray(T) for T in built.system.hand_poses(q))
        G = grasp_matrix(T_a, T_b, T_o[:3, 3])
        L["lambda_s_hat"][k] = squeeze_part(G, lam_hat)

        plant.step(tau)  # its first dynamics call: the state of t_k under the new torque
        L["lambda_after"][k] = _spatial(plant.contact_force)
        L["lambda_s_plant"][k] = squeeze_part(G, L["lambda_after"][k])
        L["closure_position"][k] = plant.closure_position_error
        L["closure_orientation"][k] = plant.closure_orientation_error
        a_start = plant.a_arms
        plant.hold(tau, n_sub - 1)
        plant.forward(tau)  # the state of t_(k+1) under the torque of t_k
        L["lambda_end"][k] = _spatial(plant.contact_force)
        if progress is not None:
            progress(1)
        if not np.all(np.isfinite(plant.q)):
            raise RuntimeError(f"{s.path}: the {plant.name} plant diverged at t = {t:.3f} s")
    return SpatialLog(t=np.arange(N) * period, valid=valid, plant=plant.name,
                      plant_step_s=plant.step_s, control_rate_hz=rate,
                      wall_time_s=time.perf_counter() - wall0, **L)


# --- metrics -------------------------------------------------------------------------------------
def rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=0))


def prediction_metrics(lam_hat: np.ndarray, lam: np.ndarray, valid: np.ndarray) -> dict:
    """Predicted vs simulated wrench: per component (12) and overall relative numbers."""
    d = (lam_hat - lam)[valid]
    ref = lam[valid]
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = 100.0 * rms(d) / rms(ref)
        pct_max = 100.0 * np.max(np.abs(d), axis=0) / np.max(np.abs(ref), axis=0)
    return {
        "force_prediction_error_pct": np.nan_to_num(pct, nan=0.0, posinf=0.0).tolist(),
        "force_prediction_error_max_pct": np.nan_to_num(pct_max, nan=0.0, posinf=0.0).tolist(),
        "force_prediction_error_rms": rms(d).tolist(),
        "force_prediction_error_abs_max": np.max(np.abs(d), axis=0).tolist(),
        # max over time and components of |error| over max |lambda|, forces and moments apart
        "force_prediction_relative_error_force": float(
            np.max(np.abs(d[:, FORCE_ROWS])) / np.max(np.abs(ref[:, FORCE_ROWS]))),
        "force_prediction_relative_error_moment": float(
            np.max(np.abs(d[:, MOMENT_ROWS])) / max(np.max(np.abs(ref[:, MOMENT_ROWS])), 1e-12)),
        "force_rms": rms(ref).tolist(),
    }


def run_summary(log: SpatialLog) -> dict:
    ang = np.linalg.norm(log.orientation_error, axis=1)
    pos = np.linalg.norm(log.position_error, axis=1)
    out = {
        "plant": log.plant,
        "control_rate_hz": float(log.control_rate_hz),
        "duration_s": float(len(log.t) / log.control_rate_hz),
        "plant_step_s": float(log.plant_step_s),
        "tracking_error_max": np.concatenate([np.max(np.abs(log.position_error), axis=0),
                                              np.max(np.abs(log.orientation_error), axis=0)]).tolist(),
        "tracking_error_rms": np.concatenate([rms(log.position_error),
                                              rms(log.orientation_error)]).tolist(),
        "position_error_max_m": float(np.max(pos)),
        "position_error_rms_m": float(np.sqrt(np.mean(pos ** 2))),
        "orientation_error_max_rad": float(np.max(ang)),
        "orientation_error_rms_rad": float(np.sqrt(np.mean(ang ** 2))),
        "torque_sq_mean": float(np.mean(np.sum(np.square(log.tau), axis=1))),
        "torque_max_abs": np.max(np.abs(log.tau), axis=0).tolist(),
        "squeeze_force_rms": rms(log.lambda_s_hat).tolist(),
        "true_squeeze_force_rms": rms(log.lambda_s_plant).tolist(),
        "closure_error_max": float(np.max(log.closure_position)),
        "closure_orientation_error_max": float(np.max(log.closure_orientation)),
        "prediction_steps_excluded": int(np.count_nonzero(~log.valid)),
        "wall_time_s": float(log.wall_time_s),
    }
    after = prediction_metrics(log.lambda_hat, log.lambda_after, log.valid)
    end = prediction_metrics(log.lambda_hat, log.lambda_end, log.valid)
    out.update(after)  # headline: sampled right after the torque update
    settled = log.valid & (log.t >= SETTLE_S)
    if np.any(settled):
        st = prediction_metrics(log.lambda_hat, log.lambda_after, settled)
        out["settled"] = {"from_s": SETTLE_S, **{k: st[k] for k in (
            "force_prediction_error_pct", "force_prediction_relative_error_force",
            "force_prediction_relative_error_moment")}}
    out["end_of_hold"] = {k: end[k] for k in ("force_prediction_error_pct",
                                               "force_prediction_relative_error_force",
                                               "force_prediction_relative_error_moment")}
    return out


# --- the MuJoCo agreement study ------------------------------------------------------------------
SETTLE_S = 0.2  #: the welds load from zero force at t = 0; "settled" metrics start here [s]
STUDY_TIME_CONSTANTS_S = (0.001, 0.002, 0.005, 0.01, 0.02)
STUDY_STEPS_S = (2.5e-4, 5e-4, 1e-3)
STUDY_DMAX = (0.99, 0.9999)


def study_grid(rate_hz: float):
    """(solimp dmax, plant step, weld time constant) with time constant >= 2 steps (MuJoCo's
    stability limit) and a step that divides the control period."""
    return [(dm, h, tc) for dm in STUDY_DMAX for h in STUDY_STEPS_S for tc in STUDY_TIME_CONSTANTS_S
            if tc >= 2 * h - 1e-15 and scn.plant_substeps(rate_hz, h)]


def agreement_study(built: scn.Built, horizon_s: float, progress=None) -> list[dict]:
    """MuJoCo's weld wrench vs the controller's prediction over the grid of ``study_grid``."""
    rows = []
    ps = built.scenario.plant
    for dm, h, tc in study_grid(built.scenario.controller.rate_hz):
        plant = make_plant(built, "mujoco", step_s=h, solref=(tc, ps.weld_solref[1]),
                           solimp=(dm, dm, ps.weld_solimp[2]))
        row = {"solimp_dmax": dm, "time_constant_s": tc, "step_s": h}
        try:
            log = run_spatial(built, horizon_s, plant)
            s = run_summary(log)
            row.update({"diverged": False, **{k: s[k] for k in (
                "force_prediction_relative_error_force", "force_prediction_relative_error_moment",
                "closure_error_max", "closure_orientation_error_max", "position_error_max_m",
                "orientation_error_max_rad", "wall_time_s")},
                "settled_relative_error_force": s["settled"]["force_prediction_relative_error_force"],
                "settled_relative_error_moment": s["settled"]["force_prediction_relative_error_moment"]})
        except RuntimeError:
            row["diverged"] = True
        rows.append(row)
        if progress is not None:
            progress(1)
    return rows


# --- figures, animation, report ------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3,
                         "legend.fontsize": 7, "figure.constrained_layout.use": True})
    return plt


def fig_tracking(log: SpatialLog, out: Path, dpi: int) -> str:
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(6.5, 5), sharex=True)
    for i, c in enumerate("xyz"):
        axes[0].plot(log.t, 1000 * log.position_error[:, i], lw=1, label=f"$e_{c}$")
        axes[1].plot(log.t, np.degrees(log.orientation_error[:, i]), lw=1, label=f"$e_{{R,{c}}}$")
    axes[1].plot(log.t, np.degrees(np.linalg.norm(log.orientation_error, axis=1)), "k--", lw=1,
                 label="angle $|\\log_3(R_{des} R^T)|$")
    axes[0].set_ylabel("position error [mm]")
    axes[1].set_ylabel("orientation error [deg]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="best", ncol=4)
    fig.suptitle(f"Object CoM tracking ({log.plant} plant): $p_{{des}} - p$, $\\log_3(R_{{des}} R^T)$ on SO(3)")
    fig.savefig(out / "tracking.png", dpi=dpi)
    plt.close(fig)
    return "tracking.png"


def fig_torques(log: SpatialLog, names: list[str], out: Path, dpi: int) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for j in range(log.tau.shape[1]):
        ax.plot(log.t, log.tau[:, j], lw=0.9, drawstyle="steps-post", label=names[j])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6)
    ax.set_title("Joint torques, eq. (10)")
    fig.savefig(out / "torques.png", dpi=dpi)
    plt.close(fig)
    return "torques.png"


def fig_wrenches(log: SpatialLog, out: Path, dpi: int) -> str:
    plt = _plt()
    fig, axes = plt.subplots(6, 2, figsize=(8, 8.5), sharex=True)
    for c in range(12):
        ax = axes[c % 6, c // 6]
        ax.plot(log.t, log.lambda_after[:, c], color="tab:blue", lw=1.4, label=f"{log.plant} plant")
        ax.plot(log.t, log.lambda_hat[:, c], color="tab:orange", lw=1.0, ls="--", label="predicted")
        ax.set_ylabel(FORCE_NAMES[c] + (" [N]" if c % 6 < 3 else " [N m]"), fontsize=7)
    axes[0, 0].legend(loc="best")
    axes[0, 0].set_title("hand a (object on hand, world axes, at the grasp point)", fontsize=8)
    axes[0, 1].set_title("hand b", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Grasp wrenches: predicted (eqs. (12), (2)) vs simulated")
    fig.savefig(out / "wrenches.png", dpi=dpi)
    plt.close(fig)
    return "wrenches.png"


def fig_prediction_error(log: SpatialLog, summary_run: dict, out: Path, dpi: int) -> str:
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5))
    d = np.abs(log.lambda_hat - log.lambda_after)
    for c in range(12):
        axes[0].semilogy(log.t, np.maximum(d[:, c], 1e-16), lw=0.8, label=FORCE_NAMES[c])
    axes[0].set_ylabel("|predicted − simulated| [N, N m]")
    axes[0].set_xlabel("time [s]")
    axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6)
    pct = np.asarray(summary_run["force_prediction_error_pct"])
    x = np.arange(12)
    axes[1].bar(x, np.maximum(pct, 1e-12), color="tab:blue", label="whole run")
    if "settled" in summary_run:
        axes[1].bar(x + 0.3, np.maximum(summary_run["settled"]["force_prediction_error_pct"], 1e-12),
                    0.3, color="tab:green", label=f"t ≥ {summary_run['settled']['from_s']} s")
    axes[1].set_yscale("log")
    axes[1].set_xticks(x, FORCE_NAMES, fontsize=6, rotation=45)
    axes[1].set_ylabel("100 RMS(λ̂−λ)/RMS(λ) [%]")
    axes[1].legend(loc="best")
    fig.suptitle(f"Force prediction error per component ({log.plant} plant)")
    fig.savefig(out / "prediction_error.png", dpi=dpi)
    plt.close(fig)
    return "prediction_error.png"


def fig_squeeze_closure(log: SpatialLog, summary_run: dict, out: Path, dpi: int) -> str:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.4))
    x = np.arange(12)
    axes[0].bar(x - 0.2, summary_run["squeeze_force_rms"], 0.4, label="predicted λ_s")
    axes[0].bar(x + 0.2, summary_run["true_squeeze_force_rms"], 0.4, label="plant λ_s")
    axes[0].set_xticks(x, FORCE_NAMES, fontsize=6, rotation=45)
    axes[0].set_ylabel("RMS [N] or [N m]")
    axes[0].set_title("Squeeze force, eq. (16)", fontsize=9)
    axes[0].legend(loc="best")
    axes[1].semilogy(log.t, np.maximum(log.closure_position, 1e-18), label="position [m]")
    axes[1].semilogy(log.t, np.maximum(log.closure_orientation, 1e-18), label="orientation [rad]")
    axes[1].set_xlabel("time [s]")
    axes[1].set_title("Closure error of the welds (worst hand)", fontsize=9)
    axes[1].legend(loc="best")
    fig.savefig(out / "squeeze_closure.png", dpi=dpi)
    plt.close(fig)
    return "squeeze_closure.png"


def fig_study(rows: list[dict], out: Path, dpi: int) -> str:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.6), sharey=True)
    for ax, dm in zip(axes, STUDY_DMAX):
        for h, marker in zip(STUDY_STEPS_S, "osd"):
            rr = [r for r in rows if r["solimp_dmax"] == dm and r["step_s"] == h and not r["diverged"]]
            if not rr:
                continue
            tc = [r["time_constant_s"] for r in rr]
            ax.loglog(tc, [r["force_prediction_relative_error_force"] for r in rr], "-" + marker,
                      ms=4, label=f"step {h * 1e3:g} ms, whole run")
            ax.loglog(tc, [r["settled_relative_error_force"] for r in rr], "--" + marker, ms=4,
                      label=f"step {h * 1e3:g} ms, t ≥ {SETTLE_S} s")
        ax.set_xlabel("weld time constant solref[0] [s]")
        ax.set_title(f"solimp d = {dm}", fontsize=9)
    axes[0].set_ylabel("max|f̂ − f| / max|f| (forces)")
    axes[1].legend(loc="best", fontsize=6)
    fig.suptitle("MuJoCo vs predicted grasp force: weld stiffness and time step")
    fig.savefig(out / "agreement_study.png", dpi=dpi)
    plt.close(fig)
    return "agreement_study.png"


def render_gif(log: SpatialLog, built: scn.Built, out: Path, frames: int, size=(320, 240)) -> tuple[str, str]:
    """motion.gif of the logged motion. MuJoCo's offscreen renderer (MUJOCO_GL=osmesa by
    default) replays q and the object's pose in the MuJoCo model; if that fails, a matplotlib
    3-D stick figure. Returns (file name, which renderer ran)."""
    from PIL import Image

    idx = np.unique(np.linspace(0, len(log.t) - 1, max(frames, 2)).round().astype(int))
    duration_ms = max(int(1000 * log.t[-1] / max(len(idx) - 1, 1)), 20)
    images = []
    try:
        import mujoco
        import pinocchio as pin

        from bimanual.mujoco_plant import MujocoPlant

        plant = MujocoPlant(built, step_s=built.scenario.plant.step_s)
        m, d = plant.model, plant.data
        renderer = mujoco.Renderer(m, height=size[1], width=size[0])
        cam = mujoco.MjvCamera()
        p_o = built.T_o0[:3, 3]
        cam.lookat[:] = 0.5 * p_o + np.array([0.0, 0.0, 0.1])  # between the robot's root and the box
        cam.distance = 2.0 + np.linalg.norm(p_o)
        cam.azimuth, cam.elevation = 215.0, -25.0
        if built.scenario.planar:  # the plane x-y, gravity along -y: look along -z, y up
            cam.lookat[:] = [0.0, 0.55, 0.0]
            cam.distance, cam.azimuth, cam.elevation = 2.4, 90.0, -89.9
        m.vis.headlight.ambient[:] = 0.45
        m.vis.headlight.diffuse[:] = 0.6
        opt = mujoco.MjvOption()
        opt.sitegroup[:] = 1
        for k in idx:
            d.qpos[plant._qadr] = log.q[k]
            d.qpos[plant._oq:plant._oq + 3] = log.p_o[k]
            d.qpos[plant._oq + 3:plant._oq + 7] = pin.Quaternion(log.R_o[k]).coeffs()[[3, 0, 1, 2]]
            mujoco.mj_kinematics(m, d)
            renderer.update_scene(d, camera=cam, scene_option=opt)
            images.append(Image.fromarray(renderer.render()).convert("P", palette=Image.ADAPTIVE))
        renderer.close()
        which = f"MuJoCo offscreen renderer (MUJOCO_GL={os.environ.get('MUJOCO_GL', 'default')})"
    except Exception as e:  # no OpenGL: a matplotlib stick figure
        images = _stick_frames(log, built, idx, size)
        which = f"matplotlib 3-D stick figure (MuJoCo rendering failed: {type(e).__name__}: {e})"
    images[0].save(out / "motion.gif", save_all=True, append_images=images[1:],
                   duration=duration_ms, loop=0)
    images[len(images) // 2].convert("RGB").save(out / "motion_frame.png")  # a still for a README
    return "motion.gif", which


def _stick_frames(log, built, idx, size):
    import pinocchio as pin
    from PIL import Image

    from bimanual.systems import to_pinocchio

    plt = _plt()
    model = to_pinocchio(built.system)
    data = model.createData()
    fig = plt.figure(figsize=(size[0] / 80, size[1] / 80), dpi=80)
    ax = fig.add_subplot(projection="3d")
    images = []
    for k in idx:
        ax.cla()
        pin.forwardKinematics(model, data, log.q[k])
        for j in range(1, model.njoints):
            a, b = data.oMi[model.parents[j]].translation, data.oMi[j].translation
            ax.plot(*np.c_[a, b], color="tab:blue", lw=2)
        ax.scatter(*log.p_o[k], color="tab:red", s=30)
        ax.set_xlim(-0.2, 1.2), ax.set_ylim(-0.7, 0.7), ax.set_zlim(-0.6, 0.8)
        ax.set_title(f"t = {log.t[k]:.2f} s", fontsize=7)
        fig.canvas.draw()
        images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]).convert(
            "P", palette=Image.ADAPTIVE))
    plt.close(fig)
    return images


def write_outputs(summary: dict, log: SpatialLog, built: scn.Built, out: Path, short: bool = False,
                  video: bool = True) -> list[str]:
    dpi = 60 if short else 110
    run_ = summary["run"]
    files = [fig_tracking(log, out, dpi), fig_torques(log, list(built.system.joint_names), out, dpi),
             fig_wrenches(log, out, dpi), fig_prediction_error(log, run_, out, dpi),
             fig_squeeze_closure(log, run_, out, dpi)]
    if "agreement_study" in summary:
        files.append(fig_study(summary["agreement_study"]["rows"], out, dpi))
    if video:
        frames = 8 if short else built.scenario.gif_frames
        name, which = render_gif(log, built, out, frames, (200, 150) if short else (400, 300))
        summary["animation"] = {"file": name, "renderer": which}
        files.append(name)
    return files


def _g(x: float) -> str:
    return f"{float(x):.3g}"


def _v(xs, scale=1.0) -> str:
    return "(" + ", ".join(_g(scale * float(x)) for x in xs) + ")"


def _v6(xs) -> str:
    """Six significant digits: 0.9999 must not print as 1."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in xs) + ")"


def build_report(summary: dict, log: SpatialLog, built: scn.Built, files: list[str]) -> str:
    s = built.scenario
    r = summary["run"]
    L = [f"# `bimanual simulate {s.path}`", "", s.description, ""]
    robot_name = s.robot.urdf.name if s.robot.urdf is not None else f"built-in {s.robot.builtin} ({s.robot.variant})"
    L += [f"- robot: `{robot_name}` (hands `{s.robot.frame_a}` = a, `{s.robot.frame_b}` = b; "
          f"locked: {', '.join(s.robot.locked_joints) or 'none'}), nv = {built.system.nv}",
          f"- object: {s.object.mass:g} kg" + (f", box {_v(s.object.size)} m" if s.object.size else ""),
          f"- trajectory: {len(s.trajectory.durations)} quintic {'planar' if s.planar else 'SE(3)'} segments, "
          f"{built.reference.duration:g} s; "
          f"simulated {summary['horizon_s']:g} s" + (" (short mode)" if summary["short"] else ""),
          f"- controller: {s.controller.type}, cost {s.controller.cost}, {s.controller.rate_hz:g} Hz, "
          f"k_p = {s.controller.kp:g}, k_d = {s.controller.kd:g}, posture k_p = {s.controller.posture_kp:g}, "
          f"k_d = {s.controller.posture_kd:g} (null space of the object task)",
          f"- plant: **{r['plant']}**, step {r['plant_step_s'] * 1e3:g} ms"
          + (f", welds solref = {_v(s.plant.weld_solref)}, solimp = {_v6(s.plant.weld_solimp)}"
             if r["plant"] == "mujoco" else f", {s.plant.integrator}, Baumgarte K_p = {s.plant.baumgarte_kp:g}, "
                                            f"K_d = {s.plant.baumgarte_kd:g}"), ""]
    L += ["## Results", "", "| quantity | value |", "| --- | --- |",
          f"| max position error | {_g(1000 * r['position_error_max_m'])} mm |",
          f"| max orientation error (angle of log3(R_des Rᵀ)) | {_g(math.degrees(r['orientation_error_max_rad']))}° |",
          f"| RMS position / orientation error | {_g(1000 * r['position_error_rms_m'])} mm / "
          f"{_g(math.degrees(r['orientation_error_rms_rad']))}° |",
          f"| predicted vs simulated wrench, max relative error (forces / moments) | "
          f"{_g(r['force_prediction_relative_error_force'])} / {_g(r['force_prediction_relative_error_moment'])} |"]
    if "settled" in r:
        L.append(f"| the same from t = {r['settled']['from_s']} s | {_g(r['settled']['force_prediction_relative_error_force'])}"
                 f" / {_g(r['settled']['force_prediction_relative_error_moment'])} |")
    L += [f"| squeeze RMS, predicted (a: f, m; b: f, m) | {_v(r['squeeze_force_rms'])} |",
          f"| squeeze RMS, plant | {_v(r['true_squeeze_force_rms'])} |",
          f"| max closure error | {_g(r['closure_error_max'])} m, {_g(r['closure_orientation_error_max'])} rad |",
          f"| mean τᵀτ | {_g(r['torque_sq_mean'])} N² m² |",
          f"| wall time of the run | {_g(r['wall_time_s'])} s |", ""]
    L += ["Per component (a: f_x, f_y, f_z, m_x, m_y, m_z; then b), 100 RMS(λ̂ − λ)/RMS(λ) [%], λ "
          "sampled right after each torque update:", "", f"    {_v(r['force_prediction_error_pct'])}", ""]
    if "agreement_study" in summary:
        st = summary["agreement_study"]
        L += ["## MuJoCo's welds: agreement against weld stiffness and time step", "",
              f"Each row: the scenario for {st['horizon_s']:g} s on MuJoCo; max|f̂ − f| / max|f| over the "
              f"force components (moments likewise), over the whole run and from t = {SETTLE_S} s (the "
              "welds start at zero force and load within the first control periods).", "",
              "| solimp d | step [ms] | solref[0] [ms] | forces, whole run | moments, whole run | forces, "
              f"t ≥ {SETTLE_S} s | moments, t ≥ {SETTLE_S} s | closure [m] | max position error [mm] |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for row in st["rows"]:
            if row["diverged"]:
                L.append(f"| {row['solimp_dmax']} | {row['step_s'] * 1e3:g} | {row['time_constant_s'] * 1e3:g} | "
                         "diverged | | | | | |")
                continue
            L.append(f"| {row['solimp_dmax']} | {row['step_s'] * 1e3:g} | {row['time_constant_s'] * 1e3:g} | "
                     f"{_g(row['force_prediction_relative_error_force'])} | "
                     f"{_g(row['force_prediction_relative_error_moment'])} | "
                     f"{_g(row['settled_relative_error_force'])} | {_g(row['settled_relative_error_moment'])} | "
                     f"{_g(row['closure_error_max'])} | {_g(1000 * row['position_error_max_m'])} |")
        good = [row for row in st["rows"] if not row["diverged"]]
        if good:
            best = min(good, key=lambda row: row["settled_relative_error_force"])
            L += ["", f"Trustworthy regime: solimp d = 0.9999 (MuJoCo's maximum). With d = 0.99 the weld "
                      "keeps 1 % of its compliance at zero violation, so the internal (squeeze) force, to "
                      "which the arms are stiff, loads only as the weld is violated: the squeeze "
                      "components are off by up to 100 % at the start. Best settled agreement here: "
                      f"{_g(best['settled_relative_error_force'])} (d = {best['solimp_dmax']}, step "
                      f"{best['step_s'] * 1e3:g} ms, solref[0] = {best['time_constant_s'] * 1e3:g} ms).", ""]
    L += ["## Figures", ""]
    for name in files:
        L += [f"![{name}]({name})", ""]
    if "animation" in summary:
        L += [f"Animation rendered with: {summary['animation']['renderer']}.", ""]
    return "\n".join(L)


def write_report(summary: dict, log: SpatialLog, built: scn.Built, out: Path, files: list[str]) -> None:
    (out / "report.md").write_text(build_report(summary, log, built, files) + "\n")


# --- the planar scenario -------------------------------------------------------------------------
def planar_variant_settings(s: scn.Scenario, short: bool = False):
    """The experiments.VariantSettings that a planar_paper scenario file describes."""
    from bimanual import experiments
    from bimanual.plant import PlantSettings

    base = experiments.variant_settings(s.robot.variant)
    tr = s.trajectory
    corners = tr.corners[:-1] if tr.closed and np.allclose(tr.corners[0], tr.corners[-1]) else tr.corners
    settings = replace(
        base, corners=tuple(tuple(float(x) for x in c) for c in corners),
        duration_s=float(np.sum(tr.durations)), kp=s.controller.kp, kd=s.controller.kd,
        control_rate_hz=s.controller.rate_hz, horizon_s=s.horizon_s,
        plant=PlantSettings(step_s=s.plant.step_s, integrator=s.plant.integrator,
                            baumgarte_kp=s.plant.baumgarte_kp, baumgarte_kd=s.plant.baumgarte_kd))
    return settings.fast() if short else settings


def run_planar(s: scn.Scenario, args, out: Path) -> int:
    """planar_paper.toml: the study ``bimanual reproduce`` runs, through experiments and report."""
    from bimanual import experiments, report

    settings = planar_variant_settings(s, short=args.short)
    summary, logs = experiments.run_variant(settings)
    report.write_figures(summary, logs, settings, out)
    report.write_summary(summary, out)
    report.write_report(summary, logs, settings, out)
    print(f"wrote the planar study to {out}/ (see {out / 'report.md'})")
    return 0


# --- the command ---------------------------------------------------------------------------------
def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "simulate", help="run a scenario file (robot, object, trajectory, controller, plant); "
                         "write figures, summary.json, report.md and an animation")
    _arguments(p)
    p.set_defaults(func=run)
    return p


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario file (TOML), e.g. scenarios/baxter_box.toml")
    p.add_argument("--out", default=None, help="output folder (default: results/<scenario name>)")
    p.add_argument("--plant", choices=scn.PLANTS, default=None,
                   help="override the scenario's plant")
    p.add_argument("--short", action="store_true",
                   help="test mode: the scenario's short horizon, small animation, no study")
    p.add_argument("--horizon", type=float, default=None, help="simulated time [s]")
    p.add_argument("--no-study", action="store_true",
                   help="skip the MuJoCo weld-stiffness / time-step agreement study")
    p.add_argument("--no-video", action="store_true", help="skip the animation")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    wall0 = time.perf_counter()
    s = scn.load(args.scenario)
    if args.plant is not None:
        s.plant = replace(s.plant, type=args.plant)
    out = Path(args.out) if args.out else Path("results") / s.name
    out.mkdir(parents=True, exist_ok=True)
    if s.planar and s.plant.type == "pinocchio":
        return run_planar(s, args, out)  # the whole study of `bimanual reproduce`
    built = scn.build(s)
    horizon = args.horizon if args.horizon is not None else s.horizon(args.short)
    period = 1.0 / s.controller.rate_hz
    n = int(round(horizon / period))
    with tqdm(total=n, desc=f"{s.name} ({s.plant.type})", unit="step", dynamic_ncols=True) as bar:
        log = run_spatial(built, horizon, progress=bar.update)
    summary = {"schema": 1, "scenario": s.name, "scenario_file": str(s.path), "short": bool(args.short),
               "horizon_s": horizon, "run": run_summary(log)}
    study = []
    if s.plant.type == "mujoco" and not args.short and not args.no_study:
        study_h = min(horizon, 2.0)
        n_study = len(study_grid(s.controller.rate_hz))
        with tqdm(total=n_study, desc="weld stiffness / step study", unit="run") as bar:
            study = agreement_study(built, study_h, progress=bar.update)
        summary["agreement_study"] = {"horizon_s": study_h, "rows": study}
    files = write_outputs(summary, log, built, out, short=args.short,
                                      video=not args.no_video)
    summary["wall_time_s"] = time.perf_counter() - wall0
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_report(summary, log, built, out, files)
    print(f"wrote {len(files) + 2} files to {out}/ in {summary['wall_time_s']:.1f} s "
          f"(see {out / 'report.md'})")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bimanual.simulate", description=__doc__.split("\n")[0])
    _arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
