"""Figures in the style of [Shahbazi] section IV, motion.gif, summary.json and report.md.

Every number in report.md is formatted from the summary and the logs of the run; nothing is
typed by hand except the paper's own claims (``experiments.PAPER_CLAIMS``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from PIL import Image  # noqa: E402

from bimanual.experiments import (  # noqa: E402
    FORCE_SAMPLING,
    PAPER_CLAIMS,
    RunLog,
    VariantSettings,
    true_force,
)
from bimanual.systems import to_pinocchio  # noqa: E402

FIGURES = (
    "fig3_object_tracking.png",
    "fig4_torques_case1.png",
    "fig5_torques_case2.png",
    "fig6_motion_force_rms.png",
    "fig7_squeeze_force_rms.png",
    "fig8_model_free_tracking_error.png",
    "fig9_force_prediction_error.png",
    "force_error_vs_rate.png",
)
OUTPUTS = FIGURES + ("motion.gif", "summary.json", "report.md")

COMPONENTS = ("x", "y", "θ")
FORCE_LABELS = ("$f_x$ [N]", "$f_y$ [N]", "$m_z$ [N m]")
FORCE_BARS = ("a: $f_x$ [N]", "a: $f_y$ [N]", "a: $m_z$ [N m]",
              "b: $f_x$ [N]", "b: $f_y$ [N]", "b: $m_z$ [N m]")
SAMPLING_TEXT = {"after_update": "right after the torque update",
                 "end_of_hold": "at the end of the hold interval"}
COLORS = ("tab:blue", "tab:orange", "tab:green")

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3,
                     "legend.fontsize": 8, "figure.constrained_layout.use": True})


def _save(fig, out: Path, name: str, dpi: int) -> None:
    fig.savefig(out / name, dpi=dpi)
    plt.close(fig)


def _mf_keys(summary: dict) -> list[str]:
    return sorted((k for k in summary["runs"] if k.startswith("model_free_")),
                  key=lambda k: summary["runs"][k]["control_rate_hz"])


def _rate_label(rate: float) -> str:
    return f"{rate / 1000:g} kHz" if rate >= 1000 else f"{rate:g} Hz"


# --- figures -----------------------------------------------------------------------------------
def fig3_object_tracking(logs, out, dpi):
    fig, axes = plt.subplots(3, 1, figsize=(6, 5.5), sharex=True)
    c1, c2 = logs["case1"], logs["case2"]
    scale = (1.0, 1.0, 180 / math.pi)
    for i, (ax, label) in enumerate(zip(axes, ("x [m]", "y [m]", "θ [deg]"))):
        ax.plot(c1.t, c1.z_des[:, i] * scale[i], "k--", lw=1.6, label="desired")
        ax.plot(c1.t, c1.z_o[:, i] * scale[i], color="tab:blue", lw=1.0, label="case 1")
        ax.plot(c2.t, c2.z_o[:, i] * scale[i], color="tab:orange", lw=1.0, ls=":", label="case 2")
        ax.set_ylabel(label)
    axes[0].legend(loc="best", ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Fig. 3: position tracking of the object's CoM")
    _save(fig, out, "fig3_object_tracking.png", dpi)


def fig_torques(log: RunLog, case: int, out, dpi):
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for j in range(3):
        ax.plot(log.t, log.tau[:, j], drawstyle="steps-post", color=COLORS[j], label=f"$\\tau_{j + 1}$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.legend(loc="best", ncol=3)
    what = "min ½τᵀτ" if case == 1 else "min ½λᵀλ"
    ax.set_title(f"Fig. {3 + case}: right arm (arm a) torques, case {case} ({what})")
    _save(fig, out, f"fig{3 + case}_torques_case{case}.png", dpi)


def fig_force_rms(summary, key: str, fig_no: int, title: str, name: str, out, dpi):
    fig, ax = plt.subplots(figsize=(6, 3.2))
    x = np.arange(6)
    w = 0.38
    for j, (case, color) in enumerate((("case1", "tab:blue"), ("case2", "tab:orange"))):
        vals = np.asarray(summary["runs"][case][key])
        bars = ax.bar(x + (j - 0.5) * w, vals, w, color=color, label=f"case {j + 1}")
        ax.bar_label(bars, labels=[_f(v, 2) if abs(v) >= 1e-3 else "≈0" for v in vals],
                     fontsize=6.5, padding=1)
    ax.set_xticks(x, FORCE_BARS, fontsize=8)
    ax.set_ylabel("RMS [N] or [N m]")
    ax.margins(y=0.12)
    ax.legend(loc="best")
    ax.set_title(f"Fig. {fig_no}: RMS of the {title}")
    _save(fig, out, name, dpi)


def fig8_tracking(summary, logs, out, dpi):
    fig, axes = plt.subplots(3, 1, figsize=(6, 5.5), sharex=True)
    scale = (1000.0, 1000.0, 180 / math.pi)
    for key, color in zip(_mf_keys(summary), ("tab:red", "tab:purple")):
        log = logs[key]
        for i, ax in enumerate(axes):
            ax.plot(log.t, log.error[:, i] * scale[i], color=color, lw=1.0,
                    label=_rate_label(log.control_rate_hz))
    for ax, label in zip(axes, ("$e_x$ [mm]", "$e_y$ [mm]", "$e_θ$ [deg]")):
        ax.set_ylabel(label)
    axes[0].legend(loc="best", ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Fig. 8: model-free tracking error of the object's CoM, $z_{o,des} - z_o$")
    _save(fig, out, "fig8_model_free_tracking_error.png", dpi)


def fig9_prediction(summary, logs, settings: VariantSettings, out, dpi):
    fig, axes = plt.subplots(3, 2, figsize=(8, 5.8), sharex=True, sharey="row")
    for col, sampling in enumerate(FORCE_SAMPLING):
        for key, color in zip(_mf_keys(summary), ("tab:red", "tab:purple")):
            log = logs[key]
            d = log.lambda_hat - true_force(log, sampling)
            d[~log.valid] = np.nan
            for i in range(3):
                axes[i, col].plot(log.t, d[:, i], color=color, lw=0.9,
                                  label=_rate_label(log.control_rate_hz))
        used = " (this variant's)" if sampling == settings.force_sampling else ""
        axes[0, col].set_title(f"λ sampled {SAMPLING_TEXT[sampling]}{used}", fontsize=9)
        axes[-1, col].set_xlabel("time [s]")
    for i in range(3):
        axes[i, 0].set_ylabel("$\\hat\\lambda_a - \\lambda_a$: " + FORCE_LABELS[i])
    axes[0, 0].legend(loc="best", ncol=2)
    fig.suptitle("Fig. 9: model-free force prediction error, right arm (arm a)")
    _save(fig, out, "fig9_force_prediction_error.png", dpi)


def fig_error_vs_rate(summary, settings: VariantSettings, out, dpi):
    sweep = summary["rate_sweep"]
    rates = np.array([s["control_rate_hz"] for s in sweep])
    fig, axes = plt.subplots(1, 2, figsize=(8.5, 4.2), sharey=True)
    metrics = (("force_prediction_error_pct", "100 RMS(λ̂−λ) / RMS(λ)"),
               ("force_prediction_error_max_pct", "100 max|λ̂−λ| / max|λ|"))
    for ax, (metric, title) in zip(axes, metrics):
        for sampling, ls, marker in (("after_update", "-", "o"), ("end_of_hold", "--", "s")):
            vals = np.array([s[f"{metric}_{sampling}"] for s in sweep])
            for i in range(3):
                ax.plot(rates, vals[:, i], ls=ls, marker=marker, ms=3, color=COLORS[i],
                        label=f"{COMPONENTS[i]}, {SAMPLING_TEXT[sampling]}")
        ax.plot([200, 1000], [PAPER_CLAIMS["model_free_worst_error_pct_200hz"],
                              PAPER_CLAIMS["model_free_worst_error_pct_1000hz"]],
                "k*", ms=10, label="paper, worst component (y)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("control loop rate [Hz]")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("arm a force prediction error [%]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7)
    fig.suptitle(f"Model-free force prediction error vs loop rate (L = {settings.delay_steps} period)")
    _save(fig, out, "force_error_vs_rate.png", dpi)


# --- motion.gif --------------------------------------------------------------------------------
def motion_gif(log: RunLog, settings: VariantSettings, out: Path) -> None:
    """Arms and object following the triangle (case 1)."""
    system = settings.system()
    model = to_pinocchio(system)
    data = model.createData()
    chains = [[model.getFrameId(f"{arm}_link{j}") for j in (1, 2, 3)] + [model.getFrameId(f"{arm}_hand")]
              for arm in ("a", "b")]
    ga, gb = np.asarray(system.object.grasp_a), np.asarray(system.object.grasp_b)
    xs = sorted((ga[0, 3], gb[0, 3]))
    yg = 0.5 * (ga[1, 3] + gb[1, 3])
    h = max(abs(yg), 0.03)
    box = np.array([[xs[0], -h], [xs[1], -h], [xs[1], h], [xs[0], h], [xs[0], -h]])  # object frame

    fig, ax = plt.subplots(figsize=(5, 4.2))
    ref = settings.reference()
    tt = np.linspace(0, ref.duration, 300)
    path = np.array([ref.sample(t)[0] for t in tt])
    ax.plot(path[:, 0], path[:, 1], "k--", lw=0.8, label="reference of the CoM")
    # Moving artists are drawn by blitting over a background rendered once.
    (trace,) = ax.plot([], [], color="tab:red", lw=1.0, label="object CoM", animated=True)
    arm_lines = [ax.plot([], [], "-o", color=c, lw=3, ms=4, label=f"arm {arm}", animated=True)[0]
                 for c, arm in (("tab:blue", "a"), ("tab:green", "b"))]
    (obj_line,) = ax.plot([], [], color="tab:brown", lw=2, label="object", animated=True)
    (com,) = ax.plot([], [], "x", color="tab:red", ms=7, animated=True)
    txt = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", animated=True)
    ax.set_xlim(-1.0, 1.0)
    ax.set_ylim(-0.1, 1.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=6)
    ax.set_title(f"case 1, variant '{settings.name}': the arms carry the object along the triangle",
                 fontsize=8)
    fig.set_dpi(settings.gif_dpi)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    canvas = fig.canvas
    background = canvas.copy_from_bbox(fig.bbox)
    moving = (trace, *arm_lines, obj_line, com, txt)

    n = len(log.t)
    idx = np.unique(np.linspace(0, n - 1, max(settings.gif_frames, 2)).round().astype(int))
    frames = []
    for k in idx:
        pin.framesForwardKinematics(model, data, log.q[k])
        for line, chain in zip(arm_lines, chains):
            pts = np.array([data.oMf[f].translation[:2] for f in chain])
            line.set_data(pts[:, 0], pts[:, 1])
        x, y, th = log.z_o[k]
        c, s = math.cos(th), math.sin(th)
        w = box @ np.array([[c, s], [-s, c]]) + [x, y]
        obj_line.set_data(w[:, 0], w[:, 1])
        com.set_data([x], [y])
        trace.set_data(log.z_o[: k + 1, 0], log.z_o[: k + 1, 1])
        txt.set_text(f"t = {log.t[k]:.2f} s")
        canvas.restore_region(background)
        for artist in moving:
            ax.draw_artist(artist)
        rgb = np.asarray(canvas.buffer_rgba())[..., :3]
        frames.append(Image.fromarray(rgb).convert("P", palette=Image.ADAPTIVE, colors=64))
    plt.close(fig)
    duration_ms = max(int(1000 * log.t[-1] / max(len(frames) - 1, 1)), 20)
    frames[0].save(out / "motion.gif", save_all=True, append_images=frames[1:],
                   duration=duration_ms, loop=0, optimize=False)


def write_figures(summary, logs, settings: VariantSettings, out: Path,
                  tick: Callable[[str], None] | None = None) -> None:
    dpi = settings.figure_dpi
    steps = (
        ("fig3", lambda: fig3_object_tracking(logs, out, dpi)),
        ("fig4", lambda: fig_torques(logs["case1"], 1, out, dpi)),
        ("fig5", lambda: fig_torques(logs["case2"], 2, out, dpi)),
        ("fig6", lambda: fig_force_rms(summary, "motion_force_rms", 6, "motion-inducing force λ_m",
                                       "fig6_motion_force_rms.png", out, dpi)),
        ("fig7", lambda: fig_force_rms(summary, "squeeze_force_rms", 7, "squeeze force λ_s",
                                       "fig7_squeeze_force_rms.png", out, dpi)),
        ("fig8", lambda: fig8_tracking(summary, logs, out, dpi)),
        ("fig9", lambda: fig9_prediction(summary, logs, settings, out, dpi)),
        ("rate sweep", lambda: fig_error_vs_rate(summary, settings, out, dpi)),
        ("motion.gif", lambda: motion_gif(logs["case1"], settings, out)),
    )
    for name, make in steps:
        make()
        if tick is not None:
            tick(name)


def write_summary(summary: dict, out: Path) -> None:
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


# --- report.md ---------------------------------------------------------------------------------
def _f(x: float, digits: int = 3) -> str:
    """A number with `digits` significant digits, no exponent for everyday magnitudes."""
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    if 1e-3 <= abs(x) < 1e5:
        decimals = max(digits - 1 - int(math.floor(math.log10(abs(x)))), 0)
        return f"{x:.{decimals}f}"
    return f"{x:.{digits - 1}e}"


def _vec(v, digits: int = 3, scale: float = 1.0) -> str:
    return "(" + ", ".join(_f(scale * x, digits) for x in v) + ")"


def _err_text(v) -> str:
    """A planar error (x, y, theta) in mm, mm, deg."""
    return f"{_f(1000 * v[0])} mm, {_f(1000 * v[1])} mm, {_f(math.degrees(v[2]))}°"


def _worst(v) -> tuple[float, str]:
    i = int(np.argmax(v))
    return float(v[i]), COMPONENTS[i]


def _settings_rows(settings: VariantSettings) -> list[str]:
    p = settings.plant
    deg = lambda xs: "(" + ", ".join(f"{math.degrees(x):g}°" for x in xs) + ")"  # noqa: E731
    corners = " → ".join(f"({c[0]:g} m, {c[1]:g} m, {math.degrees(c[2]):g}°)"
                         for c in (*settings.corners, settings.corners[0]))
    rows = [
        ("arm bases (a, b)", f"({_f(settings.base_x_a)}, 0) m, ({_f(settings.base_x_b)}, 0) m"),
        ("q0 (arm a, then b)", deg(settings.q0)),
        ("link masses / masses used for I_zz", f"{settings.link_mass} kg / {settings.link_inertia_mass} kg"),
        ("link lengths, width", f"{settings.link_length} m, w = {settings.link_width} m"),
        ("object", f"m_o = {settings.object_mass} kg, I_zz,o = {settings.object_izz} kg m²"),
        ("gravity (along −y)", f"{settings.gravity} m/s²"),
        ("joint damping (model and plant)", f"{settings.damping} N m s/rad"),
        ("reference corners", corners),
        ("reference duration (three equal sides)", f"{settings.duration_s} s, quintic segments"),
        ("simulated horizon", f"{settings.horizon} s"),
        ("object PD gains of eq. (21)", f"k_p = {settings.kp} 1/s², k_d = {settings.kd} 1/s"),
        ("control rate of cases 1 and 2", f"{settings.control_rate_hz:g} Hz, zero-order hold"),
        ("model-free: M̄_o, CoM", f"diag({settings.model_free_mass} kg, {settings.model_free_mass} kg, "
                                 f"{settings.model_free_inertia[2]} kg m²), midway between the grasp points"),
        ("model-free: delay L", f"{settings.delay_steps} control period(s)"),
        ("model-free: q̈(t − L) in eq. (19)", TDE_TEXT[settings.tde_acceleration]),
        ("true force compared", SAMPLING_TEXT[settings.force_sampling]),
        ("rate sweep", ", ".join(f"{r:g}" for r in settings.sweep_rates_hz) + " Hz"),
        ("plant", f"{p.integrator}, step {p.step_s * 1e3:g} ms ({1 / p.step_s:g} Hz); Baumgarte "
                  f"K_p = {p.baumgarte_kp:g} 1/s², K_d = {p.baumgarte_kd:g} 1/s; "
                  f"proximal μ = {p.proximal_mu:g}"),
    ]
    return [f"| {a} | {b} |" for a, b in rows]


#: What "holds" means in the claims table: a position error below this [m]...
TRACKING_OK_M = 1e-3
#: ... and "the same" motion-inducing force: RMS values within this [%] of the largest.
SAME_OK_PCT = 1.0

TDE_TEXT = {
    "start_of_hold": "the plant's q̈ right after the torque update at t − L (eq. (19) read literally)",
    "end_of_hold": "the plant's q̈ at the end of the hold interval that started at t − L",
    "mean": "the mean q̈ over the last period, (v(t) − v(t − T)) / T",
}


def build_report(summary: dict, logs: dict, settings: VariantSettings, wall_time_s: float | None) -> str:
    runs = summary["runs"]
    c1, c2 = runs["case1"], runs["case2"]
    mf_keys = _mf_keys(summary)
    mf_lo, mf_hi = runs[mf_keys[0]], runs[mf_keys[-1]]
    sampling = settings.force_sampling
    other = [s for s in FORCE_SAMPLING if s != sampling][0]
    claims = PAPER_CLAIMS
    L = []
    add = L.append

    add(f"# Reproduction of [Shahbazi] section IV — variant `{settings.name}`")
    add("")
    mode = " --fast" if summary["fast"] else ""
    timing = f" in {_f(wall_time_s)} s" if wall_time_s is not None else ""
    add(f"Generated by `bimanual reproduce --variant {settings.name}{mode}`{timing} "
        f"(simulation {_f(summary['simulation_wall_time_s'])} s). Every number below comes from this "
        "run's `summary.json` and logs; only the paper's own claims are quoted. "
        + ("**Fast mode: a shorter horizon and fewer sweep points; the numbers are not the study's.**"
           if summary["fast"] else ""))
    add("")
    add("## Setup")
    add("")
    add(VARIANT_TEXT[settings.name])
    add("")
    add("| setting | value |")
    add("| --- | --- |")
    L.extend(_settings_rows(settings))
    add("")
    add("The plant does not reuse the controller's formulation: it is Pinocchio's constrained forward "
        "dynamics (`constraintDynamics`, proximal KKT solve) of a larger model — the two arms plus the "
        "object as a body of its own on a planar joint, with its mass and I_zz at its origin — welded to "
        "both hands by two 6D rigid constraints placed by the grasp frames. The joint damping acts in "
        "the plant, the controller's torque is held between its updates, and the plant reports the true "
        "contact forces (force of the object on each hand, world-aligned at the grasp point) and the "
        "closure error of the welds.")
    add("")
    add("## Definitions")
    add("")
    r_mf = np.asarray(runs[mf_keys[0]]["controlled_point_tracking_error_max"])
    system = settings.system()
    midway = 0.5 * (np.asarray(system.object.grasp_a)[:2, 3] + np.asarray(system.object.grasp_b)[:2, 3])
    midway = np.where(np.abs(midway) < 1e-12, 0.0, midway)  # exact zeros print as 0
    add("- **Tracking error**: z_o,des(t_k) − z_o(t_k) at the control instants t_k, with z_o the pose of "
        "the plant's object body (its CoM frame) and the angle difference wrapped to (−π, π]. "
        "`tracking_error_max` is the largest absolute value over time, `tracking_error_rms` the RMS.")
    add(f"- **Model-free tracking**: the model-free controller tracks the CoM it assumes (midway between "
        f"the grasp points, {_vec(1000 * midway)} mm from the true "
        "CoM in the object frame). It receives the triangle carried rigidly onto that point (pose "
        "composed with the fixed offset, velocity v + ω × r, acceleration v̇ + ω̇ × r − ω² r), so "
        "both points follow the same rigid motion when it tracks perfectly. The reported error is that "
        "of the true CoM against the triangle, the same quantity as for cases 1 and 2; the assumed "
        f"point's own error against its reference peaks at {_err_text(r_mf)} at "
        f"{_rate_label(runs[mf_keys[0]]['control_rate_hz'])}.")
    add("- **Force prediction error** (arm a, the right arm of Figs. 4, 5, 9; per component x, y, θ): "
        "`force_prediction_error_pct` = 100·RMS(λ̂ − λ)/RMS(λ) and `force_prediction_error_max_pct` = "
        "100·max|λ̂ − λ|/max|λ| over the control steps. λ̂ is the controller's force at t_k (full model: "
        "eqs. (12) and (2); model-free: eq. (14)); λ is the plant's true force, sampled either **right "
        "after the torque update** (the constrained dynamics at the state of t_k under the new torque) "
        "or **at the end of the hold interval** (the state of t_(k+1), still under the torque of t_k). "
        f"This variant's headline keys use the sampling {SAMPLING_TEXT[sampling]}; both are given. "
        f"For the model-free runs {_steps(mf_lo['prediction_steps_excluded'])}, before the "
        "delayed estimate exists (H = 0), left out.")
    add("- **Torque**: `torque_sq_mean` is the mean over control steps of τᵀτ [N² m²]. "
        "**Force split**: λ_m, λ_s of eq. (16) with the unweighted pseudo-inverse, RMS over time per "
        "component of λ = [λ_a; λ_b]: the controller's own split for cases 1 and 2, the split of λ̂ "
        "for the model-free runs (the projector does not depend on where the CoM is assumed).")
    add("")

    # --- claims ---
    add("## The paper's claims and ours")
    add("")
    add("| [Shahbazi] section IV | ours | holds |")
    add("| --- | --- | --- |")
    e1, e2 = np.asarray(c1["tracking_error_max"]), np.asarray(c2["tracking_error_max"])
    add(f"| Fig. 3: the desired position is precisely tracked, alike in cases 1 and 2 | max error case 1: "
        f"{_err_text(e1)}; case 2: {_err_text(e2)} | "
        f"{_yes(max(e1[0], e1[1], e2[0], e2[1]) < TRACKING_OK_M)} (< {_f(1000 * TRACKING_OK_M)} mm) |")
    lm1, lm2 = np.asarray(c1["motion_force_rms"]), np.asarray(c2["motion_force_rms"])
    dm = 100 * np.max(np.abs(lm1 - lm2)) / np.max(np.abs(lm1))
    add(f"| Fig. 6: the motion-inducing force is the same in both cases | largest difference of the RMS "
        f"values: {_f(dm)} % of the largest | {_yes(dm < SAME_OK_PCT)} (< {_f(SAME_OK_PCT)} %) |")
    ls1, ls2 = np.linalg.norm(c1["squeeze_force_rms"]), np.linalg.norm(c2["squeeze_force_rms"])
    add(f"| Fig. 7: case 2 reduces the squeeze force dramatically | ‖RMS λ_s‖: case 1 {_f(ls1)}, case 2 "
        f"{_f(ls2)} (N and N m together) | {_yes(ls2 < ls1)} |")
    t1 = np.sum(logs["case1"].tau ** 2, axis=1)
    t2 = np.sum(logs["case2"].tau ** 2, axis=1)
    frac = 100 * np.mean(t1 <= t2)
    add(f"| τᵀτ slightly smaller in case 1 than in case 2, at each time step | mean τᵀτ: case 1 "
        f"{_f(c1['torque_sq_mean'])}, case 2 {_f(c2['torque_sq_mean'])} N² m² "
        f"({_f(100 * (c2['torque_sq_mean'] / c1['torque_sq_mean'] - 1))} % more); case 1 smaller or equal "
        f"at {_f(frac)} % of the steps | {_yes(c1['torque_sq_mean'] < c2['torque_sq_mean'])} |")
    add(f"| Fig. 8: model-free tracking error remarkably small | max error at "
        f"{_rate_label(mf_lo['control_rate_hz'])}: {_err_text(mf_lo['tracking_error_max'])}; at "
        f"{_rate_label(mf_hi['control_rate_hz'])}: {_err_text(mf_hi['tracking_error_max'])} | "
        f"{_yes(max(mf_lo['tracking_error_max'][:2]) < TRACKING_OK_M)} (< {_f(1000 * TRACKING_OK_M)} mm) |")
    for key, claim in ((mf_keys[0], claims["model_free_worst_error_pct_200hz"]),
                       (mf_keys[-1], claims["model_free_worst_error_pct_1000hz"])):
        r = runs[key]
        parts = []
        for s in (sampling, other):
            w_rms, c_rms = _worst(r[f"force_prediction_error_pct_{s}"])
            w_max, c_max = _worst(r[f"force_prediction_error_max_pct_{s}"])
            parts.append(f"{SAMPLING_TEXT[s]}: {_f(w_rms)} % ({c_rms}, RMS-based), {_f(w_max)} % "
                         f"({c_max}, max-based)")
        add(f"| Fig. 9: worst force prediction error {claim} % (y) at {_rate_label(r['control_rate_hz'])} | "
            f"{'; '.join(parts)} | metric not stated, not tuned |")
    ratio_ours = (_worst(mf_lo["force_prediction_error_pct"])[0]
                  / _worst(mf_hi["force_prediction_error_pct"])[0])
    ratio_paper = claims["model_free_worst_error_pct_200hz"] / claims["model_free_worst_error_pct_1000hz"]
    add(f"| the error falls with a faster loop ({_f(ratio_paper)}× from 200 Hz to 1 kHz) | "
        f"{_f(ratio_ours)}× (worst component, RMS-based, {SAMPLING_TEXT[sampling]}) | "
        f"{_yes(ratio_ours > 1)} |")
    add("")

    # --- figures ---
    add("## Figures")
    add("")
    captions = {
        "fig3_object_tracking.png": "Fig. 3 — the object's CoM and its reference, cases 1 and 2.",
        "fig4_torques_case1.png": "Fig. 4 — right arm (arm a) torques, case 1.",
        "fig5_torques_case2.png": "Fig. 5 — right arm torques, case 2.",
        "fig6_motion_force_rms.png": "Fig. 6 — RMS of the motion-inducing force, both cases.",
        "fig7_squeeze_force_rms.png": "Fig. 7 — RMS of the squeeze force, both cases.",
        "fig8_model_free_tracking_error.png": "Fig. 8 — model-free tracking error of the true CoM.",
        "fig9_force_prediction_error.png": "Fig. 9 — model-free force prediction error of arm a, both "
                                           "sampling instants.",
        "force_error_vs_rate.png": "Model-free force prediction error against the loop rate; the stars "
                                   "are the paper's two numbers (its metric is not stated).",
    }
    for name in FIGURES:
        add(f"![{captions[name]}]({name})")
        add("")
        add(f"*{captions[name]}*")
        add("")
    add("![the arms carrying the object along the triangle (case 1)](motion.gif)")
    add("")

    # --- sweep ---
    add("## Force prediction error against the loop rate (model-free, arm a)")
    add("")
    add("| rate | RMS-based, after update [%] (x, y, θ) | RMS-based, end of hold [%] | max-based, after "
        "update [%] | max-based, end of hold [%] | max tracking error |")
    add("| --- | --- | --- | --- | --- | --- |")
    for s in summary["rate_sweep"]:
        add(f"| {_rate_label(s['control_rate_hz'])} | {_vec(s['force_prediction_error_pct_after_update'])} | "
            f"{_vec(s['force_prediction_error_pct_end_of_hold'])} | "
            f"{_vec(s['force_prediction_error_max_pct_after_update'])} | "
            f"{_vec(s['force_prediction_error_max_pct_end_of_hold'])} | "
            f"{_err_text(s['tracking_error_max'])} |")
    add("")
    slopes = {}
    rates = np.array([s["control_rate_hz"] for s in summary["rate_sweep"]])
    for s_ in FORCE_SAMPLING:
        worst = np.array([max(s["force_prediction_error_pct_" + s_]) for s in summary["rate_sweep"]])
        slopes[s_] = float(np.polyfit(np.log(rates), np.log(worst), 1)[0]) if len(rates) > 1 else float("nan")
    add("A power law fitted to the worst component (RMS-based) gives error ∝ "
        f"rate^{_f(slopes['after_update'], 2)} "
        f"right after the update and ∝ rate^{_f(slopes['end_of_hold'], 2)} at the end of the hold: the "
        "error is first order in the period T = 1/rate.")
    add("")

    # --- sampling instants ---
    add("## What the sampling instant changes, and why")
    add("")
    c1_after = _worst(c1["force_prediction_error_max_pct_after_update"])[0]
    c1_end_rms = _worst(c1["force_prediction_error_pct_end_of_hold"])
    c1_end_max = _worst(c1["force_prediction_error_max_pct_end_of_hold"])
    add(f"- **Right after the update** the plant's force and the prediction belong to the same state and "
        f"the same torque; they can differ only through the acceleration, λ̂ − λ = C M (q̈_des − q̈) "
        f"(eq. (14) applied to both). With the object's model the plant realises q̈_des: the full-model "
        f"controller's prediction matches the plant to {_f(c1_after)} % (worst component, max-based, "
        "case 1) — the analytic force of eqs. (12), (2) *is* the force of an independent constrained "
        "simulation. For the model-free controller the whole error right after the update comes from the "
        "time-delay estimate, from the change of H over one delay, H(t) − H(t − L) ≈ Ḣ L: first order "
        "in the period, and largest where "
        "the reference's jerk jumps (the triangle's corners), see Fig. 9.")
    add(f"- **At the end of the hold** the state has moved for one period under a torque that no longer "
        f"changes, and the true force drifts with it (≈ λ̇ T), which a prediction made at t_k cannot "
        f"see. This part exists even with the exact model: case 1 shows {_f(c1_end_rms[0])} % "
        f"({c1_end_rms[1]}, RMS-based) and {_f(c1_end_max[0])} % ({c1_end_max[1]}, max-based) at "
        f"{_rate_label(c1['control_rate_hz'])}. It also scales with T.")
    for key in mf_keys:
        r = runs[key]
        a_rms, a_c = _worst(r["force_prediction_error_pct_after_update"])
        b_rms, b_c = _worst(r["force_prediction_error_pct_end_of_hold"])
        add(f"- Model-free at {_rate_label(r['control_rate_hz'])}: {_f(a_rms)} % ({a_c}) right after the "
            f"update against {_f(b_rms)} % ({b_c}) at the end of the hold (RMS-based, worst component).")
    rms_a = np.asarray(mf_lo["force_rms_arm_a"])
    add(f"- **The denominator**: the relative error divides by the size of the force. Here RMS(λ_a) = "
        f"({_f(rms_a[0])} N, {_f(rms_a[1])} N, {_f(rms_a[2])} N m) at {_rate_label(mf_lo['control_rate_hz'])}"
        + (f"; with gravity on, the object's weight alone puts m_o g / 2 = "
           f"{_f(settings.object_mass * settings.gravity / 2)} N on each hand's f_y, which keeps the "
           "relative y error small." if settings.gravity > 0 else
           "; with gravity off only the dynamic forces remain, so the same absolute error is a larger "
           "percentage.")
        + (f" The joint damping ({settings.damping} N m s/rad) changes the applied joint torque as the "
           "velocity changes during the hold, another drift that only the end-of-hold sample sees."
           if settings.damping > 0 else ""))
    add(f"- **Which q̈ enters eq. (19)**: this variant uses {TDE_TEXT[settings.tde_acceleration]}. "
        "Eq. (19) gives H(t − L) exactly when q̈ is the acceleration that τ(t − L) produced at t − L; any "
        "other sample of q̈ (the end of the hold, a finite difference over the period) mixes in the "
        "drift of the hold and adds an error of order T to H. The model-free runs repeated with each "
        "choice (worst component, RMS-based / max-based, arm a):")
    add("")
    add("| rate | q̈ for eq. (19) | λ sampled right after the update [%] | λ sampled at the end of the "
        "hold [%] | max tracking error |")
    add("| --- | --- | --- | --- | --- |")
    for rec in summary["tde_comparison"]:
        cells = []
        for s_ in FORCE_SAMPLING:
            a, ca = _worst(rec[f"force_prediction_error_pct_{s_}"])
            b, cb = _worst(rec[f"force_prediction_error_max_pct_{s_}"])
            cells.append(f"{_f(a)} ({ca}) / {_f(b)} ({cb})")
        mark = " (this variant)" if rec["tde_acceleration"] == settings.tde_acceleration else ""
        add(f"| {_rate_label(rec['control_rate_hz'])} | {rec['tde_acceleration']}{mark} | {cells[0]} | "
            f"{cells[1]} | {_err_text(rec['tracking_error_max'])} |")
    add("")
    period = 1.0 / mf_lo["control_rate_hz"]
    t_max = np.asarray(mf_lo["force_prediction_error_max_time_s"])
    early = t_max <= 5 * period + 1e-12
    startup = ("so at this variant's sampling the max-based number of "
               + ", ".join(c for c, e in zip(COMPONENTS, early) if e)
               + " is set by this start-up transient, which hardly shrinks with the rate"
               if early.any() else
               "away from the start, so the start-up transient does not set the max-based number here")
    add(f"- **Start-up**: at t = 0 there is no estimate yet (H = 0), so the first accelerations are off, "
        "and eq. (19), evaluated with the actual q̈, carries that into the next estimates; the mismatch "
        "decays by a fixed factor per period set by the mass mismatch, not by T. At "
        f"{_rate_label(mf_lo['control_rate_hz'])} the largest |λ̂ − λ| of (x, y, θ) occurs at t = "
        f"{_vec(t_max)} s, {startup}.")
    add("")

    # --- plant ---
    add("## The plant")
    add("")
    closure = max(r["closure_error_max"] for r in runs.values())
    closure_o = max(r["closure_orientation_error_max"] for r in runs.values())
    dsq = max(float(np.max(np.abs(np.asarray(runs[c]["true_squeeze_force_rms"]) -
                                  np.asarray(runs[c]["squeeze_force_rms"])))) for c in ("case1", "case2"))
    add(f"- Largest weld closure error over all runs: {_f(closure)} m in position, {_f(closure_o)} rad "
        "in orientation.")
    add(f"- The split (16) of the plant's true forces reproduces the controller's RMS squeeze values to "
        f"{_f(dsq)} N (cases 1 and 2).")
    add(f"- Plant step {settings.plant.step_s * 1e3:g} ms ({settings.plant.integrator}); a 200 Hz run "
        f"of the {_f(c1['duration_s'])} s horizon took {_f(c1['wall_time_s'])} s.")
    add("")

    # --- all runs ---
    add("## All runs")
    add("")
    add("| run | rate | max tracking error | RMS tracking error | mean τᵀτ [N² m²] | force prediction "
        f"error [%] ({SAMPLING_TEXT[sampling]}, RMS / max) | closure [m] | wall [s] |")
    add("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for key, r in runs.items():
        add(f"| {key} | {_rate_label(r['control_rate_hz'])} | {_err_text(r['tracking_error_max'])} | "
            f"{_err_text(r['tracking_error_rms'])} | {_f(r['torque_sq_mean'])} | "
            f"{_vec(r['force_prediction_error_pct'])} / {_vec(r['force_prediction_error_max_pct'])} | "
            f"{_f(r['closure_error_max'])} | {_f(r['wall_time_s'])} |")
    add("")
    add("| run | RMS λ_m (a: f_x, f_y, m_z; b: f_x, f_y, m_z) | RMS λ_s |")
    add("| --- | --- | --- |")
    for key, r in runs.items():
        add(f"| {key} | {_vec(r['motion_force_rms'])} | {_vec(r['squeeze_force_rms'])} |")
    add("")
    return "\n".join(L)


def _steps(n: int) -> str:
    return "the first step is" if n == 1 else f"the first {n} steps are"


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"


VARIANT_TEXT = {
    "paper": "Variant `paper`: the printed text — q0 as printed, gravity on, no joint damping. What the "
             "text does not give (the arm bases, the triangle's corners: Fig. 2 shows no numbers, the PD "
             "gains) takes the values of the authors' variant. The values are in the table.",
    "authors": "Variant `authors`: what appear to be the authors' original settings — the third joints of "
               "q0, the mass the third link's inertia is computed with, gravity off, a viscous joint "
               "damping in model and plant, forces logged and the model-free previous q̈ taken at the "
               "end of each hold interval. The values are in the table.",
}


def write_report(summary: dict, logs: dict, settings: VariantSettings, out: Path,
                 wall_time_s: float | None = None) -> None:
    (out / "report.md").write_text(build_report(summary, logs, settings, wall_time_s) + "\n")
