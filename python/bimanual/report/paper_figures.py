"""Figures of the paper's study, in the style of [Shahbazi] section IV (Figs. 3-9), the force
prediction error against the loop rate, and the model-free start-up under each first estimate.

Arm a is the paper's "right arm" (Figs. 4, 5, 9): ``log.lambda_hat[:, 0, :]``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from bimanual.report.style import (
    COLORS,
    COMPONENTS,
    SAMPLING_TEXT,
    force_components,
    force_names,
    force_unit,
    num,
    rate_label,
    save,
    subplots,
    tex,
)
from bimanual.sim.log import Log
from bimanual.sim.settings import INITIAL_ESTIMATES
from bimanual.study.paper_record import STARTUP_S

FIG3 = "fig3_object_tracking.png"
FIG4 = "fig4_torques_case1.png"
FIG5 = "fig5_torques_case2.png"
FIG6 = "fig6_motion_force_rms.png"
FIG7 = "fig7_squeeze_force_rms.png"
FIG8 = "fig8_model_free_tracking_error.png"
FIG9 = "fig9_force_prediction_error.png"
RATE = "force_error_vs_rate.png"
STARTUP = "model_free_startup.png"
FIGURES = (FIG3, FIG4, FIG5, FIG6, FIG7, FIG8, FIG9, RATE, STARTUP)
#: The start-up figure shows the first this many seconds [s].
STARTUP_WINDOW_S = 0.5
RATE_COLORS = ("tab:red", "tab:purple", "tab:cyan", "tab:olive")
ESTIMATE_STYLE = {"zero": ("tab:red", "-"), "static_hold": ("tab:blue", "--")}
FORCE_LABELS = tuple(f"{tex(n)} [{force_unit(n)}]" for n in force_components(3))


def model_free_keys(summary: dict) -> list[str]:
    """The headline model-free runs, slowest loop first."""
    return sorted((k for k in summary["runs"] if k.startswith("model_free_")),
                  key=lambda k: summary["runs"][k]["control_rate_hz"])


def claim_rate_hz(key: str) -> float:
    """The loop rate of a claim key such as "model_free_worst_error_pct_200hz"."""
    return float(re.search(r"_(\d+)hz$", key).group(1))


def arm_a_error(log: Log, sampling: str) -> np.ndarray:
    """(N, k) predicted minus simulated force of arm a, NaN where the estimate is not ready."""
    d = log.lambda_hat[:, 0, :] - log.force(sampling)[:, 0, :]
    d[~log.valid] = np.nan
    return d


def fig3_tracking(logs: dict, out: Path, dpi: int) -> str:
    fig, axes = subplots(3, 1, figsize=(6, 5.5), sharex=True)
    c1, c2 = logs["case1"], logs["case2"]
    z1, z2, zd = c1.z_o, c2.z_o, c1.z_des
    scale = (1.0, 1.0, 180 / math.pi)
    for i, (ax, label) in enumerate(zip(axes, ("x [m]", "y [m]", "θ [deg]"))):
        ax.plot(c1.t, zd[:, i] * scale[i], "k--", lw=1.6, label="desired")
        ax.plot(c1.t, z1[:, i] * scale[i], color="tab:blue", lw=1.0, label="case 1")
        ax.plot(c2.t, z2[:, i] * scale[i], color="tab:orange", lw=1.0, ls=":", label="case 2")
        ax.set_ylabel(label)
    axes[0].legend(loc="best", ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Fig. 3: position tracking of the object's CoM")
    return save(fig, out, FIG3, dpi)


def fig_torques(log: Log, case: int, out: Path, dpi: int) -> str:
    fig, ax = subplots(figsize=(6, 3.2))
    for j in range(3):
        ax.plot(log.t, log.tau[:, j], drawstyle="steps-post", color=COLORS[j], label=f"$\\tau_{j + 1}$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.legend(loc="best", ncol=3)
    what = "min ½τᵀτ" if case == 1 else "min ½λᵀλ"
    ax.set_title(f"Fig. {3 + case}: right arm (arm a) torques, case {case} ({what})")
    return save(fig, out, FIG4 if case == 1 else FIG5, dpi)


def fig_force_rms(summary: dict, which: str, out: Path, dpi: int) -> str:
    """Fig. 6 (``which`` = "motion") or Fig. 7 ("squeeze"): the RMS of the split (16) of the
    plant's force at the variant's sampling instant, both cases."""
    key, no, name, title = {"motion": ("motion_force_rms", 6, FIG6, "motion-inducing force λ_m"),
                            "squeeze": ("squeeze_force_rms", 7, FIG7, "squeeze force λ_s")}[which]
    runs = summary["runs"]
    sampling = runs["case1"]["force_sampling"]
    fig, ax = subplots(figsize=(6, 3.4))
    x = np.arange(len(runs["case1"][key]))
    w = 0.38
    for j, (case, color) in enumerate((("case1", "tab:blue"), ("case2", "tab:orange"))):
        vals = np.asarray(runs[case][key])
        bars = ax.bar(x + (j - 0.5) * w, vals, w, color=color, label=f"case {j + 1}")
        ax.bar_label(bars, labels=[num(v) if abs(v) >= 1e-3 else "≈0" for v in vals],
                     fontsize=6.5, padding=1)
    ax.set_xticks(x, [tex(n) for n in force_names(("a", "b"), 3)], fontsize=8)
    ax.set_ylabel("RMS [N] or [N m]")
    ax.margins(y=0.12)
    ax.legend(loc="best")
    ax.set_title(f"Fig. {no}: RMS of the {title}\nplant's force sampled {SAMPLING_TEXT[sampling]}",
                 fontsize=9)
    return save(fig, out, name, dpi)


def fig8_tracking(summary: dict, logs: dict, out: Path, dpi: int) -> str:
    fig, axes = subplots(3, 1, figsize=(6, 5.5), sharex=True)
    scale = (1000.0, 1000.0, 180 / math.pi)
    for key, color in zip(model_free_keys(summary), RATE_COLORS):
        log = logs[key]
        for i, ax in enumerate(axes):
            ax.plot(log.t, log.pose_error[:, i] * scale[i], color=color, lw=1.0,
                    label=rate_label(log.control_rate_hz))
    for ax, label in zip(axes, ("$e_x$ [mm]", "$e_y$ [mm]", "$e_θ$ [deg]")):
        ax.set_ylabel(label)
    axes[0].legend(loc="best", ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Fig. 8: model-free tracking error of the object's CoM, $z_{o,des} - z_o$")
    return save(fig, out, FIG8, dpi)


def fig9_prediction(summary: dict, logs: dict, out: Path, dpi: int) -> str:
    own = summary["runs"]["case1"]["force_sampling"]
    fig, axes = subplots(3, 2, figsize=(8, 5.8), sharex=True, sharey="row")
    for col, sampling in enumerate(SAMPLING_TEXT):
        for key, color in zip(model_free_keys(summary), RATE_COLORS):
            log = logs[key]
            d = arm_a_error(log, sampling)
            for i in range(3):
                axes[i, col].plot(log.t, d[:, i], color=color, lw=0.9,
                                  label=rate_label(log.control_rate_hz))
        used = " (this variant's)" if sampling == own else ""
        axes[0, col].set_title(f"λ sampled {SAMPLING_TEXT[sampling]}{used}", fontsize=9)
        axes[-1, col].set_xlabel("time [s]")
    for i in range(3):
        axes[i, 0].set_ylabel("$\\hat\\lambda_a - \\lambda_a$: " + FORCE_LABELS[i])
    axes[0, 0].legend(loc="best", ncol=2)
    fig.suptitle("Fig. 9: model-free force prediction error, right arm (arm a)")
    return save(fig, out, FIG9, dpi)


def fig_error_vs_rate(summary: dict, out: Path, dpi: int) -> str:
    sweep = summary["rate_sweep"]
    claims = summary["paper_claims"]
    rates = np.array([s["control_rate_hz"] for s in sweep])
    fig, axes = subplots(1, 2, figsize=(8.5, 4.2), sharey=True)
    metrics = (("force_prediction_error_pct", "100 RMS(λ̂−λ) / RMS(λ)"),
               ("force_prediction_error_max_pct", "100 max|λ̂−λ| / max|λ|"))
    paper = sorted((claim_rate_hz(k), v) for k, v in claims.items()
                   if k.startswith("model_free_worst_error_pct_"))
    for ax, (metric, title) in zip(axes, metrics):
        for sampling, ls, marker in (("after_update", "-", "o"), ("end_of_hold", "--", "s")):
            vals = np.array([s[f"{metric}_{sampling}"] for s in sweep])
            for i in range(3):
                ax.plot(rates, vals[:, i], ls=ls, marker=marker, ms=3, color=COLORS[i],
                        label=f"{COMPONENTS[i]}, {SAMPLING_TEXT[sampling]}")
        ax.plot([r for r, _ in paper], [v for _, v in paper], "k*", ms=10,
                label=f"paper, worst component ({claims['model_free_worst_component']})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("control loop rate [Hz]")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("arm a force prediction error [%]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7)
    delay = summary["settings"]["delay_steps"]
    fig.suptitle(f"Model-free force prediction error vs loop rate (L = {delay} period)")
    return save(fig, out, RATE, dpi)


def startup_logs(logs: dict) -> dict[float, dict[str, Log]]:
    """{rate: {first estimate: log}} from the logs keyed ("initial_estimate", rate, choice)."""
    found: dict[float, dict[str, Log]] = {}
    for key, log in logs.items():
        if isinstance(key, tuple) and key[0] == "initial_estimate":
            found.setdefault(float(key[1]), {})[key[2]] = log
    return dict(sorted(found.items()))


def fig_startup(summary: dict, logs: dict, out: Path, dpi: int) -> str:
    """The model-free start-up with each first estimate: arm a's force prediction error at the
    variant's sampling (rows 1-3) and the CoM's position error (row 4), first STARTUP_WINDOW_S."""
    sampling = summary["runs"]["case1"]["force_sampling"]
    default = summary["settings"]["model_free_initial_estimate"]
    by_rate = startup_logs(logs)
    ncol = max(len(by_rate), 1)
    fig, axes = subplots(4, ncol, figsize=(4.2 * ncol, 6.6), sharex=True, sharey="row",
                             squeeze=False)
    for col, (rate, runs) in enumerate(by_rate.items()):
        for choice in (c for c in INITIAL_ESTIMATES if c in runs):
            log = runs[choice]
            keep = log.t <= STARTUP_WINDOW_S + 1e-12
            color, ls = ESTIMATE_STYLE.get(choice, ("k", ":"))
            label = choice + (" (default)" if choice == default else "")
            d = arm_a_error(log, sampling)
            for i in range(3):
                axes[i, col].plot(log.t[keep], d[keep, i], color=color, ls=ls, lw=1.0,
                                  drawstyle="steps-post", label=label)
            e = 1000 * np.linalg.norm(log.pose_error[keep, :2], axis=1)
            axes[3, col].plot(log.t[keep], e, color=color, ls=ls, lw=1.0, label=label)
        for ax in axes[:, col]:
            ax.axvspan(0.0, STARTUP_S, color="0.9", zorder=0)
        axes[0, col].set_title(f"{rate_label(rate)}", fontsize=9)
        axes[-1, col].set_xlabel("time [s]")
    for i in range(3):
        axes[i, 0].set_ylabel("$\\hat\\lambda_a - \\lambda_a$: " + FORCE_LABELS[i], fontsize=8)
    axes[3, 0].set_ylabel("$|p_{des} - p|$ [mm]", fontsize=8)
    axes[0, 0].legend(loc="best", title="first estimate", fontsize=7, title_fontsize=7)
    fig.suptitle(f"Model-free start-up with each first estimate H before eq. (19) has one: arm a, "
                 f"λ sampled {SAMPLING_TEXT[sampling]}\n(shaded: the first {num(STARTUP_S)} s, where "
                 "startup_force_error_max is taken)", fontsize=9)
    return save(fig, out, STARTUP, dpi)


def write(summary: dict, logs: dict, out: Path, dpi: int, tick=None) -> list[str]:
    """Every figure of ``FIGURES``; ``tick(name)`` after each."""
    steps = (
        (FIG3, lambda: fig3_tracking(logs, out, dpi)),
        (FIG4, lambda: fig_torques(logs["case1"], 1, out, dpi)),
        (FIG5, lambda: fig_torques(logs["case2"], 2, out, dpi)),
        (FIG6, lambda: fig_force_rms(summary, "motion", out, dpi)),
        (FIG7, lambda: fig_force_rms(summary, "squeeze", out, dpi)),
        (FIG8, lambda: fig8_tracking(summary, logs, out, dpi)),
        (FIG9, lambda: fig9_prediction(summary, logs, out, dpi)),
        (RATE, lambda: fig_error_vs_rate(summary, out, dpi)),
        (STARTUP, lambda: fig_startup(summary, logs, out, dpi)),
    )
    files = []
    for name, make in steps:
        files.append(make())
        if tick is not None:
            tick(name)
    return files
