"""Figures of the monitor (``bimanual.sim.monitoring``): the grasp force predicted by the model,
measured by the wrist sensors and fused, against the plant's; the residual tests with their
thresholds and the detections; the identification of the held object."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bimanual.report.style import save, subplots
from bimanual.sim.log import Log

FORCES = "fusion_forces.png"
RESIDUALS = "residual_tests.png"
IDENTIFICATION = "identification.png"
SWEEP = "fusion_sweep.png"

_COLOURS = {"sensor_fault": "tab:red", "external_wrench": "tab:purple", "object_change": "tab:green"}


def _marks(ax, run: dict) -> None:
    """Injected events (dotted) and their detections (solid) as vertical lines."""
    for d in run.get("detections", []):
        c = _COLOURS.get(d["kind"], "k")
        ax.axvline(d["injected_s"], color=c, ls=":", lw=1)
        if d.get("detected_s") is not None:
            ax.axvline(d["detected_s"], color=c, ls="-", lw=0.8, alpha=0.7)
    for d in run.get("false_alarm_events", []):
        ax.axvline(d["detected_s"], color="k", ls="--", lw=0.8)


def fig_forces(log: Log, run: dict, out: Path, dpi: int) -> str:
    """Force along z (vertical) and y (between the hands) of each hand: the model's prediction,
    the sensor's reading, the fused estimate and the plant's contact force."""
    ex = log.extras
    fused = np.asarray(ex["fused"])
    meas = np.asarray(ex["ft_measured"]) if "ft_measured" in ex else None
    t_end = log.t + 1.0 / log.control_rate_hz  # the fused and measured values describe t_(k+1)
    fig, axes = subplots(2, 2, figsize=(9, 5.5), sharex=True)
    for i, hand in enumerate(log.contact_names):
        for r, (comp, name) in enumerate(((2, "f_z"), (1, "f_y"))):
            ax = axes[r, i]
            if meas is not None:
                ax.plot(t_end, meas[:, i, comp], color="0.7", lw=0.5, label="sensor")
            ax.plot(log.t, log.lambda_hat[:, i, comp], color="tab:orange", lw=1, label="model")
            ax.plot(t_end, fused[:, i, comp], color="tab:blue", lw=1, label="fused")
            ax.plot(t_end, log.lambda_end[:, i, comp], "k--", lw=0.8, label="plant (truth)")
            _marks(ax, run)
            ax.set_title(f"hand {hand}: ${name}$", fontsize=9)
            ax.set_ylabel("[N]")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=7, ncol=2)
    e = run.get("fused_force_error_rms", {})
    fmt = lambda x: "-" if x is None or x[0] is None else f"{x[0]:.3g} N"  # noqa: E731
    fig.suptitle(f"Grasp forces: model, sensor, fused vs the plant's (force error RMS: model "
                 f"{fmt(e.get('model'))}, sensor {fmt(e.get('sensor'))}, fused {fmt(e.get('fused'))})",
                 fontsize=9)
    return save(fig, out, FORCES, dpi)


def fig_residuals(log: Log, run: dict, out: Path, dpi: int) -> str:
    """The test statistics of the sensor residuals (each sensor against the joint side) and of
    the object residual, against their chi-square thresholds; events marked."""
    ex = log.extras
    t_end = log.t + 1.0 / log.control_rate_hz
    d_s = np.asarray(ex["stat_sensor"])
    d_o = np.asarray(ex["stat_object"])
    fig, axes = subplots(2, 1, figsize=(7.5, 5), sharex=True)
    for i, hand in enumerate(log.contact_names):
        axes[0].semilogy(t_end, np.maximum(d_s[:, i], 1e-3), lw=0.8, label=f"sensor {hand}")
    axes[0].axhline(float(ex["threshold_sensor"][-1]), color="k", lw=0.8, label="threshold")
    axes[1].semilogy(t_end, np.maximum(d_o, 1e-3), lw=0.8, color="tab:purple", label="object")
    axes[1].axhline(float(ex["threshold_object"][-1]), color="k", lw=0.8, label="threshold")
    for ax in axes:
        _marks(ax, run)
        ax.legend(loc="upper left", fontsize=7)
        ax.set_ylabel("$e^T S^{-1} e$")
    axes[0].set_title("sensor residuals: filtered reading - joint side (momentum observer)", fontsize=9)
    axes[1].set_title("object residual: joint side's wrench on the object - model's", fontsize=9)
    axes[1].set_xlabel("time [s]  (dotted: injected, solid: detected, dashed: false alarm)")
    return save(fig, out, RESIDUALS, dpi)


def fig_identification(log: Log, run: dict, out: Path, dpi: int) -> str:
    """The identified mass and CoM over time against the true values."""
    ex = log.extras
    ident = run["identification"]
    t_end = log.t + 1.0 / log.control_rate_hz
    mass = np.asarray(ex["ident_mass"])
    com = np.asarray(ex["ident_com"])
    fig, axes = subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(t_end, mass, lw=1, label="estimate")
    axes[0].axhline(ident["mass_true_kg"], color="k", ls="--", lw=0.8, label="true")
    axes[0].set_ylabel("mass [kg]")
    truth = np.asarray(ident["com_true_m"])
    for j, c in enumerate("xyz"):
        line, = axes[1].plot(t_end, 100 * com[:, j], lw=1, label=f"$c_{c}$")
        axes[1].axhline(100 * truth[j], color=line.get_color(), ls="--", lw=0.8)
    axes[1].set_ylabel("CoM in the believed frame [cm]")
    axes[1].set_xlabel("time [s]")
    if ident.get("model_updated_at_s") is not None:
        for ax in axes:
            ax.axvline(ident["model_updated_at_s"], color="tab:green", lw=0.8, label="model update")
    for ax in axes:
        ax.legend(loc="best", fontsize=7, ncol=2)
    fig.suptitle("Online identification of the held object (dashed: true values)", fontsize=9)
    return save(fig, out, IDENTIFICATION, dpi)


def fig_sweep(sweep: dict, out: Path, dpi: int) -> str:
    """Force error RMS of model, sensor and fused estimate over the sensor noise, one panel per
    error of the controller's object mass."""
    rows = sweep["rows"]
    errors = sorted({r["mass_error"] for r in rows}, key=abs)
    fig, axes = subplots(1, len(errors), figsize=(3.2 * len(errors), 3.2), sharey=True, squeeze=False)
    for ax, e in zip(axes[0], errors):
        sel = sorted((r for r in rows if r["mass_error"] == e), key=lambda r: r["noise_force_n"])
        x = [r["noise_force_n"] for r in sel]
        for key, style in (("model", "o-"), ("sensor", "s-"), ("fused", "^-")):
            ax.loglog(x, [r[f"{key}_force_rms_n"] for r in sel], style, ms=4, lw=1, label=key)
        ax.set_title(f"object mass error {100 * e:.0f} %", fontsize=9)
        ax.set_xlabel("sensor noise (force std) [N]")
    axes[0, 0].set_ylabel("force error RMS [N]")
    axes[0, 0].legend(loc="best", fontsize=7)
    fig.suptitle("Where fusion helps: model, sensor and fused force estimates vs the plant's",
                 fontsize=9)
    return save(fig, out, SWEEP, dpi)


def write(log: Log, run: dict, out: Path, dpi: int, summary: dict | None = None) -> list[str]:
    """The monitor's figures, when the run had the monitor (and the identification, the sweep)."""
    if "fused" not in log.extras:
        return []
    files = [fig_forces(log, run, out, dpi)]
    if np.isfinite(np.asarray(log.extras["stat_object"], dtype=float)).any() or \
            np.isfinite(np.asarray(log.extras["stat_sensor"], dtype=float)).any():
        files.append(fig_residuals(log, run, out, dpi))  # the tests ran ([monitor] enabled)
    if "identification" in run and "ident_mass" in log.extras:
        files.append(fig_identification(log, run, out, dpi))
    if summary and summary.get("fusion_sweep"):
        files.append(fig_sweep(summary["fusion_sweep"], out, dpi))
    return files
