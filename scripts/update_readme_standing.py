#!/usr/bin/env python3
"""Regenerate the README's whole-body section from runs of `bimanual simulate`.

    python scripts/update_readme_standing.py [--readme README.md] [--keep DIR | --runs DIR]

Runs scenarios/talos_box_standing.toml and scenarios/centauro_box_standing.toml on both plants
(Pinocchio with the feet welded, MuJoCo with floor contacts) and, as the fixed-base reference of
the object's tracking, scenarios/baxter_box.toml on MuJoCo; then replaces the text between
<!-- standing:begin --> and <!-- standing:end --> with a table built from their summary.json
files and a frame of TALOS's MuJoCo video (copied to docs/figures/). `--runs DIR` reads the
summaries of an earlier `--keep DIR` instead of running. Nothing in that section is typed by hand.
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

from readme_section import replace_section

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- standing:begin -->", "<!-- standing:end -->"
RUNS = [("talos_box_standing", "pinocchio"), ("talos_box_standing", "mujoco"),
        ("centauro_box_standing", "pinocchio"), ("centauro_box_standing", "mujoco")]
REFERENCE = ("baxter_box", "mujoco")
FRAME_RUN = ("talos_box_standing", "mujoco")
FRAME = "docs/figures/talos_box_standing_mujoco.png"


def simulate(scenario: str, plant: str, out: Path) -> dict:
    cmd = [sys.executable, "-m", "bimanual.cli", "simulate",
           str(ROOT / "scenarios" / f"{scenario}.toml"), "--plant", plant, "--out", str(out),
           "--no-study"]
    if (scenario, plant) != FRAME_RUN:
        cmd += ["--no-video"]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    return json.loads((out / "summary.json").read_text())


def g(x) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def mm(x) -> str:
    return "–" if x is None else f"{g(1e3 * x)} mm"


def section(summaries: dict) -> str:
    lines = [
        "| scenario | plant | simulated | max position error | max orientation error | base drift "
        "| max foot slip | max foot lift | min CoM margin | world forces: predicted vs plant, "
        "max rel. error (after the start) | hands: the same (forces / moments) | min contact "
        "margin | control steps per status | max \\|τ_i\\|/limit_i (URDF effort) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |",
    ]
    for (scenario, plant), s in summaries.items():
        r = s["run"]
        settled = r.get("settled", {})
        counts = r.get("status_counts") or {}
        statuses = ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "–"
        world = r.get("world_force_prediction_rel_max")
        world_s = r.get("world_force_prediction_rel_max_settled")
        margin = r.get("contact_margin_min_n")
        lines.append(
            f"| `{scenario}` | {plant} | {g(r['duration_s'])} s | {mm(r['position_error_max_m'])} "
            f"| {g(math.degrees(r['orientation_error_max_rad']))}° | {mm(r.get('base_drift_m'))} "
            f"| {mm(r.get('foot_slip_max_m'))} | {mm(r.get('foot_lift_max_m'))} "
            f"| {mm(r.get('com_margin_min_m'))} | {g(world)} ({g(world_s)}) "
            f"| {g(settled.get('force_prediction_relative_error_force'))} / "
            f"{g(settled.get('force_prediction_relative_error_moment'))} "
            f"| {'–' if margin is None else g(margin) + ' N'} | {statuses} "
            f"| {g(r.get('torque_limit_ratio_max'))} |")
    ref = summaries.get(REFERENCE)
    notes = [""]
    if ref is not None:
        notes.append(f"The last row is the fixed-base reference of the object's tracking (Baxter, "
                     f"MuJoCo's welds): {mm(ref['run']['position_error_max_m'])}.")
    notes.append("Slip and lift are measured from where the contacts stood at the start (on "
                 "MuJoCo after the robot settled standing still on its soft contacts, so the "
                 "static penetration is not counted); the CoM margin is the distance of its "
                 "ground projection to the support polygon's edge. The hands' wrench errors are "
                 "from t = 0.2 s. Pinocchio's plant welds the feet, so its slip and lift are the "
                 "welds' drift. A constrained step is one where the closed form would break a "
                 "limit (here TALOS's URDF torque efforts) and the QP over the free torques "
                 "keeps it.")
    lines += notes
    lines += ["", f"![TALOS carrying the box on its feet in MuJoCo]({FRAME})"]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--keep", type=Path, default=None, help="keep the runs' outputs here")
    group.add_argument("--runs", type=Path, default=None,
                       help="read the runs kept by an earlier --keep DIR instead of running")
    args = parser.parse_args()
    root = args.runs or args.keep or Path(tempfile.mkdtemp(prefix="bimanual-standing-"))
    summaries = {}
    for scenario, plant in RUNS + [REFERENCE]:
        out = root / f"{scenario}_{plant}"
        summaries[(scenario, plant)] = (json.loads((out / "summary.json").read_text())
                                        if args.runs else simulate(scenario, plant, out))
    frame = root / f"{FRAME_RUN[0]}_{FRAME_RUN[1]}" / "motion_frame.png"
    if frame.is_file():
        shutil.copy(frame, ROOT / FRAME)
    replace_section(args.readme, BEGIN, END, section(summaries))
    print(f"updated {args.readme} from {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
