"""Figures of one scenario run: tracking, torques, contact wrenches (predicted vs plant), the
prediction error, squeeze force and closure, and the MuJoCo weld study.

Forces are per contact and component (``Log.lambda_*`` (N, nc, k)); planar logs have k = 3
(f_x, f_y, m_z), spatial ones k = 6 (f_x ... m_z).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bimanual.report.style import force_components, force_names, force_unit, num, save, subplots, tex
from bimanual.sim.log import Log
from bimanual.sim.metrics import flat

TRACKING = "tracking.png"
TORQUES = "torques.png"
WRENCHES = "wrenches.png"
PREDICTION = "prediction_error.png"
SQUEEZE = "squeeze_closure.png"
WELD_STUDY = "agreement_study.png"
FIGURES = (TRACKING, TORQUES, WRENCHES, PREDICTION, SQUEEZE)
_FLOOR = 1e-16  # below this a log-scale plot shows the floor


def fig_tracking(log: Log, out: Path, dpi: int) -> str:
    """The object CoM's pose error: position components [mm] and rotation [deg]."""
    e = log.pose_error
    n_p = 2 if log.planar else 3
    fig, axes = subplots(2, 1, figsize=(6.5, 5), sharex=True)
    for i, c in enumerate("xyz"[:n_p]):
        axes[0].plot(log.t, 1000 * e[:, i], lw=1, label=f"$e_{c}$")
    if log.planar:
        axes[1].plot(log.t, np.degrees(e[:, 2]), lw=1, label="$e_θ$")
        what = "$z_{o,des} - z_o$ (x, y, θ)"
    else:
        for i, c in enumerate("xyz"):
            axes[1].plot(log.t, np.degrees(e[:, 3 + i]), lw=1, label=f"$e_{{R,{c}}}$")
        axes[1].plot(log.t, np.degrees(np.linalg.norm(e[:, 3:], axis=1)), "k--", lw=1,
                     label="angle $|\\log_3(R_{des} R^T)|$")
        what = "$p_{des} - p$, $\\log_3(R_{des} R^T)$ on SO(3)"
    axes[0].set_ylabel("position error [mm]")
    axes[1].set_ylabel("orientation error [deg]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="best", ncol=4)
    fig.suptitle(f"Object CoM tracking ({log.plant} plant): {what}")
    return save(fig, out, TRACKING, dpi)


def fig_torques(log: Log, joint_names, out: Path, dpi: int) -> str:
    fig, ax = subplots(figsize=(6.5, 3.6))
    for j in range(log.tau.shape[1]):
        ax.plot(log.t, log.tau[:, j], lw=0.9, drawstyle="steps-post", label=joint_names[j])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6)
    ax.set_title("Joint torques, eq. (10)")
    return save(fig, out, TORQUES, dpi)


def fig_wrenches(log: Log, out: Path, dpi: int) -> str:
    """One panel per contact (column) and component (row): the plant's force right after the
    torque update and the controller's prediction."""
    nc, k = len(log.contact_names), log.k
    comps = force_components(k)
    fig, axes = subplots(k, nc, figsize=(4 * nc, 1.4 * k + 1.2), sharex=True, squeeze=False)
    for c, contact in enumerate(log.contact_names):
        for i, comp in enumerate(comps):
            ax = axes[i, c]
            ax.plot(log.t, log.lambda_after[:, c, i], color="tab:blue", lw=1.4,
                    label=f"{log.plant} plant")
            ax.plot(log.t, log.lambda_hat[:, c, i], color="tab:orange", lw=1.0, ls="--",
                    label="predicted")
            ax.set_ylabel(f"{tex(f'{contact}: {comp}')} [{force_unit(comp)}]", fontsize=7)
        axes[0, c].set_title(f"hand {contact}" + (" (object on hand, world axes, at the grasp point)"
                                                  if c == 0 else ""), fontsize=8)
        axes[-1, c].set_xlabel("time [s]")
    axes[0, 0].legend(loc="best")
    what = "eq. (14)" if log.controller == "model_free" else "eqs. (12), (2)"
    fig.suptitle(f"Grasp wrenches: predicted ({what}) vs simulated, right after each torque update")
    return save(fig, out, WRENCHES, dpi)


def fig_prediction_error(log: Log, run: dict, out: Path, dpi: int) -> str:
    """|predicted - simulated| over time, and the per-component RMS-based error of ``run`` (the
    run record of ``metrics.run_summary``), whole run and settled."""
    names = force_names(log.contact_names, log.k)
    fig, axes = subplots(2, 1, figsize=(7, 5.5))
    d = np.abs(flat(log.lambda_hat - log.lambda_after))
    d[~log.valid] = np.nan
    for c, name in enumerate(names):
        axes[0].semilogy(log.t, np.maximum(d[:, c], _FLOOR), lw=0.8, label=tex(name))
    axes[0].set_ylabel("|predicted − simulated| [N, N m]")
    axes[0].set_xlabel("time [s]")
    axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6)
    x = np.arange(len(names))
    axes[1].bar(x, np.maximum(run["force_prediction_error_pct"], 1e-12), color="tab:blue",
                label="whole run")
    if "settled" in run:
        axes[1].bar(x + 0.3, np.maximum(run["settled"]["force_prediction_error_pct"], 1e-12), 0.3,
                    color="tab:green", label=f"t ≥ {num(run['settled']['from_s'])} s")
    axes[1].set_yscale("log")
    axes[1].set_xticks(x, [tex(n) for n in names], fontsize=6, rotation=45)
    axes[1].set_ylabel("100 RMS(λ̂−λ)/RMS(λ) [%]")
    axes[1].legend(loc="best")
    fig.suptitle(f"Force prediction error per component ({log.plant} plant, λ sampled right "
                 "after each torque update)")
    return save(fig, out, PREDICTION, dpi)


def fig_squeeze_closure(log: Log, run: dict, out: Path, dpi: int) -> str:
    names = force_names(log.contact_names, log.k)
    fig, axes = subplots(1, 2, figsize=(8.5, 3.4))
    x = np.arange(len(names))
    axes[0].bar(x - 0.2, run["squeeze_force_rms"], 0.4, label="predicted λ_s")
    axes[0].bar(x + 0.2, run["true_squeeze_force_rms"], 0.4, label="plant λ_s")
    axes[0].set_xticks(x, [tex(n) for n in names], fontsize=6, rotation=45)
    axes[0].set_ylabel("RMS [N] or [N m]")
    axes[0].set_title("Squeeze force, eq. (16)", fontsize=9)
    axes[0].legend(loc="best")
    axes[1].semilogy(log.t, np.maximum(log.closure_position, 1e-18), label="position [m]")
    axes[1].semilogy(log.t, np.maximum(log.closure_orientation, 1e-18), label="orientation [rad]")
    axes[1].set_xlabel("time [s]")
    axes[1].set_title("Closure error of the welds (worst hand)", fontsize=9)
    axes[1].legend(loc="best")
    return save(fig, out, SQUEEZE, dpi)


def fig_weld_study(rows: list[dict], settle_s: float, out: Path, dpi: int, dmax=None,
                   steps_s=None) -> str:
    """The weld study's force error against the weld time constant, one panel per solimp dmax,
    one line per plant step (``dmax`` / ``steps_s``: the grid's values; default: those in rows)."""
    dmax = sorted({r["solimp_dmax"] for r in rows}) if dmax is None else list(dmax)
    steps_s = sorted({r["step_s"] for r in rows}) if steps_s is None else list(steps_s)
    fig, axes = subplots(1, len(dmax), figsize=(4.3 * len(dmax), 3.6), sharey=True,
                             squeeze=False)
    for ax, dm in zip(axes[0], dmax):
        for h, marker in zip(steps_s, "osd^v<>"):
            rr = [r for r in rows if r["solimp_dmax"] == dm and r["step_s"] == h and not r["diverged"]]
            if not rr:
                continue
            tc = [r["time_constant_s"] for r in rr]
            ax.loglog(tc, [r["force_prediction_relative_error_force"] for r in rr], "-" + marker,
                      ms=4, label=f"step {num(h * 1e3)} ms, whole run")
            ax.loglog(tc, [r["settled_relative_error_force"] for r in rr], "--" + marker, ms=4,
                      label=f"step {num(h * 1e3)} ms, t ≥ {num(settle_s)} s")
        ax.set_xlabel("weld time constant solref[0] [s]")
        ax.set_title(f"solimp d = {num(dm, 6)}", fontsize=9)
    axes[0, 0].set_ylabel("max|f̂ − f| / max|f| (forces)")
    axes[0, -1].legend(loc="best", fontsize=6)
    fig.suptitle("MuJoCo vs predicted grasp force: weld stiffness and time step")
    return save(fig, out, WELD_STUDY, dpi)


def write(summary: dict, log: Log, joint_names, out: Path, dpi: int, settle_s: float,
          weld_grid: dict | None = None) -> list[str]:
    """The figures of a scenario run (and of its weld study when the summary has one);
    ``weld_grid``: {"dmax": ..., "steps_s": ...} of the study."""
    run = summary["run"]
    files = [fig_tracking(log, out, dpi), fig_torques(log, list(joint_names), out, dpi),
             fig_wrenches(log, out, dpi), fig_prediction_error(log, run, out, dpi),
             fig_squeeze_closure(log, run, out, dpi)]
    from bimanual.report import monitoring_figures

    files += monitoring_figures.write(log, run, out, dpi, summary)
    if "agreement_study" in summary:
        files.append(fig_weld_study(summary["agreement_study"]["rows"], settle_s, out, dpi,
                                    **(weld_grid or {})))
    return files
