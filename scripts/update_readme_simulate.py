#!/usr/bin/env python3
"""Regenerate the README's validation section from runs of `bimanual simulate`.

    python scripts/update_readme_simulate.py [--readme README.md] [--keep DIR]

Runs the Baxter and CENTAURO scenarios on both plants (Pinocchio's closed-chain dynamics and
MuJoCo's welds), then replaces the text between <!-- simulate:begin --> and <!-- simulate:end -->
with a table built from their summary.json files, the MuJoCo weld study of the Baxter run, and a
frame of its video (copied to docs/figures/); and the text between <!-- limits:begin --> and
<!-- limits:end --> with the limits scenarios' statuses, torque ratios and grasps, beside the
variants their reports run (without friction cones and squeeze, without torque limits). Nothing
in those sections is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- simulate:begin -->", "<!-- simulate:end -->"
LIMITS_BEGIN, LIMITS_END = "<!-- limits:begin -->", "<!-- limits:end -->"
#: The runs of the limits table: (scenario, plant, with the studies beside the run).
LIMITS_RUNS = [("baxter_box_friction", "mujoco", True), ("baxter_heavy_box", "pinocchio", True),
               ("baxter_heavy_box", "mujoco", False)]
RUNS = [("baxter_box", "pinocchio"), ("baxter_box", "mujoco"),
        ("centauro_box", "pinocchio"), ("centauro_box", "mujoco")]


def simulate(scenario: str, plant: str, out: Path, study: bool | None = None) -> dict:
    cmd = [sys.executable, "-m", "bimanual.cli", "simulate", str(ROOT / "scenarios" / f"{scenario}.toml"),
           "--plant", plant, "--out", str(out)]
    if study is None:
        study = (scenario, plant) == ("baxter_box", "mujoco")
    if not study:
        cmd += ["--no-study"]
    if (scenario, plant) != ("baxter_box", "mujoco"):
        cmd += ["--no-video"]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    return json.loads((out / "summary.json").read_text())


def g(x: float) -> str:
    return f"{x:.3g}"


def section(summaries: dict, frame: str) -> str:
    lines = [
        "| scenario | plant | max position error | max orientation error | predicted vs simulated "
        "wrench, max relative error (forces / moments) | the same from t = 0.2 s | max closure error |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for (scenario, plant), s in summaries.items():
        r = s["run"]
        settled = r.get("settled", {})
        lines.append(
            f"| `{scenario}` | {plant} | {g(1e3 * r['position_error_max_m'])} mm "
            f"| {g(math.degrees(r['orientation_error_max_rad']))}° "
            f"| {g(r['force_prediction_relative_error_force'])} / "
            f"{g(r['force_prediction_relative_error_moment'])} "
            f"| {g(settled.get('force_prediction_relative_error_force', float('nan')))} / "
            f"{g(settled.get('force_prediction_relative_error_moment', float('nan')))} "
            f"| {g(r['closure_error_max'])} m |")
    study = summaries[("baxter_box", "mujoco")].get("agreement_study", {})
    rows = [row for row in study.get("rows", []) if not row.get("diverged")]
    if rows:
        lines += ["", f"MuJoCo's welds are soft. Agreement on `baxter_box` over "
                  f"{g(study['horizon_s'])} s against the weld's time constant (solref[0]), its "
                  "impedance (solimp d) and the time step (relative error of the forces from "
                  "t = 0.2 s; closure error of the welds):", "",
                  "| solimp d | step [ms] | solref[0] [ms] | force error, whole run | force error from 0.2 s | closure [m] |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: |"]
        for row in rows:
            lines.append(
                f"| {row['solimp_dmax']:.6g} | {g(1e3 * row['step_s'])} | "
                f"{g(1e3 * row['time_constant_s'])} | "
                f"{g(row['force_prediction_relative_error_force'])} | "
                f"{g(row['settled_relative_error_force'])} | {g(row['closure_error_max'])} |")
        stiff = [row for row in rows if row["solimp_dmax"] > 0.999]
        soft = [row for row in rows if row["solimp_dmax"] <= 0.999]
        if stiff and soft:
            lines += ["", (
                f"Which regime to trust: with solimp d = {stiff[0]['solimp_dmax']:.6g} the "
                f"simulated forces agree with the prediction to "
                f"{g(max(r['settled_relative_error_force'] for r in stiff))} from t = 0.2 s at every "
                f"time step and time constant tried (closure error up to "
                f"{g(max(r['closure_error_max'] for r in stiff))} m); the first 0.2 s, while the "
                f"welds load, differ by up to "
                f"{g(max(r['force_prediction_relative_error_force'] for r in stiff))}. With "
                f"d = {soft[0]['solimp_dmax']:.6g} the welds stay soft and the forces differ by up "
                f"to {g(max(r['force_prediction_relative_error_force'] for r in soft))} over the run: "
                "that regime validates tracking, not forces.")]
    lines += ["", f"![Baxter carrying the box in MuJoCo]({frame})"]
    return "\n".join(lines)


def _limits_row(scenario: str, plant: str, overrides: str, r: dict) -> str:
    counts = r.get("status_counts") or {}
    statuses = ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "-"
    ratio = r.get("torque_limit_ratio_max")
    held = r.get("object_held")
    slip = r.get("slip_max_m")
    return (f"| `{scenario}` | {plant} | {overrides or '-'} | {g(r['duration_s'])} s | {statuses} | "
            f"{'-' if ratio is None else f'{ratio:.10g}'} | "
            f"{'-' if held is None else ('yes' if held else 'no')} | "
            f"{'-' if slip is None else g(1e3 * slip) + ' mm'} | {r.get('stopped') or '-'} |")


def limits_section(summaries: dict) -> str:
    lines = ["| scenario | plant | overrides | simulated | control steps per status | max \\|τ_i\\|/limit_i "
             "(URDF effort) | box held | max slip at a pad | stopped |",
             "| --- | --- | --- | ---: | --- | ---: | :---: | ---: | --- |"]
    for (scenario, plant), s in summaries.items():
        lines.append(_limits_row(scenario, plant, "", s["run"]))
        for v in (s.get("limits_studies") or {}).values():
            if isinstance(v, dict) and "overrides" in v:
                lines.append(_limits_row(scenario, plant, " ".join(f"`--set {o}`" for o in
                                                                   v["overrides"]), v))
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    parser.add_argument("--keep", type=Path, default=None, help="keep the runs' outputs here")
    args = parser.parse_args()
    out_root = args.keep or Path(tempfile.mkdtemp(prefix="bimanual-simulate-"))
    summaries = {}
    for scenario, plant in RUNS:
        summaries[(scenario, plant)] = simulate(scenario, plant, out_root / f"{scenario}_{plant}")
    frame = "docs/figures/baxter_box_mujoco.png"
    shutil.copy(out_root / "baxter_box_mujoco" / "motion_frame.png", ROOT / frame)
    text = args.readme.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{args.readme}: expected the markers {BEGIN} and {END}")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    text = head + BEGIN + "\n" + section(summaries, frame) + "\n" + END + tail
    limits = {}
    for scenario, plant, study in LIMITS_RUNS:
        limits[(scenario, plant)] = simulate(scenario, plant, out_root / f"{scenario}_{plant}", study)
    if LIMITS_BEGIN in text and LIMITS_END in text:
        head, rest = text.split(LIMITS_BEGIN, 1)
        _, tail = rest.split(LIMITS_END, 1)
        text = head + LIMITS_BEGIN + "\n" + limits_section(limits) + "\n" + LIMITS_END + tail
    args.readme.write_text(text)
    print(f"updated {args.readme} and {frame} from {out_root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
