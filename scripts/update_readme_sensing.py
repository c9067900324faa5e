#!/usr/bin/env python3
"""Regenerate the README's sensing section from runs of `bimanual simulate`.

    python scripts/update_readme_sensing.py [--readme README.md] [--keep DIR | --runs DIR]

Runs scenarios/baxter_sensors.toml (with its fusion sweep), the same scenario without its
events, and scenarios/baxter_unknown_box.toml (with its identification study), then replaces
the text between <!-- sensing:begin --> and <!-- sensing:end --> with tables built from their
summary.json files. Nothing in that section is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from readme_section import replace_section

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- sensing:begin -->", "<!-- sensing:end -->"
NO_EVENTS = ["sensors.fault_kind=none", "plant.push_time_s=inf", "plant.mass_change_time_s=inf"]


def simulate(scenario: str, out: Path, overrides=(), study: bool = True) -> dict:
    cmd = [sys.executable, "-m", "bimanual.cli", "simulate", str(ROOT / "scenarios" / f"{scenario}.toml"),
           "--out", str(out), "--no-video"]
    for o in overrides:
        cmd += ["--set", o]
    if not study:
        cmd += ["--no-study"]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    return json.loads((out / "summary.json").read_text())


def g(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def ms(x) -> str:
    return "-" if x is None else f"{1000 * x:.0f} ms"


def section(events: dict, clean: dict, unknown: dict) -> str:
    r = events["run"]
    lines = ["`scenarios/baxter_sensors.toml` on MuJoCo (1 kHz; noisy, latent wrist sensors; "
             "noisy quantised encoders; joint friction, torque noise and delay):", "",
             "| injected | at | detected | latency | isolated source | detected as |",
             "| --- | ---: | ---: | ---: | --- | --- |"]
    for d in r["detections"]:
        what = d["kind"] + (f" ({d['fault']})" if d.get("fault") else "") + f", {d['source']}"
        lines.append(f"| {what} | {g(d['injected_s'])} s | {g(d['detected_s'], 4)} s | "
                     f"{ms(d['latency_s'])} | {d['isolated_source'] or '-'} | "
                     f"{d['detected_kind'] or '-'} |")
    c = clean["run"]
    e = c["fused_force_error_rms"]
    k = c.get("fusion_consistency", {})
    lines += ["", f"False alarms: {r['false_alarms']} with the events, {c['false_alarms']} in the "
              f"same run without them ({c['duration_s']:g} s). Without events, the grasp force's "
              f"error RMS against MuJoCo's contact force: model {g(e['model'][0])} N, sensors "
              f"{g(e['sensor'][0])} N, fused {g(e['fused'][0])} N; the fused estimate's mean NEES "
              f"{g(k.get('nees_mean'))} for {k.get('dof')} degrees of freedom "
              f"({g(100 * k['fraction_within_95'] if k else None)} % of the steps in the "
              f"chi-square 95 % interval)."]
    sweep = events.get("fusion_sweep")
    if sweep:
        lines += ["", "The fusion sweep (the scenario without events, "
                  f"{g(sweep['horizon_s'])} s per run), force error RMS:", "",
                  "| sensor noise | object mass error | model | sensors | fused | mean NEES (dof 12) |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: |"]
        for row in sweep["rows"]:
            lines.append(f"| {g(row['noise_force_n'])} N | {100 * row['mass_error'] + 0:.0f} % | "
                         f"{g(row['model_force_rms_n'])} N | {g(row['sensor_force_rms_n'])} N | "
                         f"{g(row['fused_force_rms_n'])} N | {g(row['nees_mean'])} |")
    i = unknown["run"].get("identification")
    if i:
        lines += ["", "`scenarios/baxter_unknown_box.toml`: the controller starts with half the "
                  "box's mass and its CoM 5 cm off, and identifies them from the wrist sensors "
                  "during a short excitation:", "",
                  "| true mass | estimated | CoM error (excited axes " + "".join(i["com_excited_axes"])
                  + ") | inertia error | within 5 % from | model updated at |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: |",
                  f"| {g(i['mass_true_kg'])} kg | {i['mass_estimated_kg']:.4f} kg "
                  f"({g(i['mass_error_pct'], 2)} %) | "
                  f"{g(1000 * i['com_error_excited_m'] if i['com_error_excited_m'] is not None else None)} mm | "
                  f"{g(100 * i['inertia_error_relative'], 2)} % | "
                  f"{g(i['mass_within_5pct_from_s'])} s | {g(i['model_updated_at_s'])} s |"]
        st = unknown.get("identification_study")
        if st:
            lines += ["", f"Tracking after the update (from {g(st['from_s'])} s), position error RMS: "
                      + ", ".join(f"{row['variant']} {g(1000 * row['position_error_rms_m'])} mm"
                                  for row in st["rows"]) + "."]
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--readme", default=str(ROOT / "README.md"))
    p.add_argument("--keep", help="keep the runs' folders here")
    p.add_argument("--runs", help="the folders of an earlier --keep: no new runs")
    args = p.parse_args()
    work = Path(args.runs or args.keep or tempfile.mkdtemp(prefix="bimanual-sensing-"))
    try:
        if args.runs:
            events, clean, unknown = (json.loads((work / name / "summary.json").read_text())
                                      for name in ("baxter_sensors", "baxter_sensors_clean",
                                                   "baxter_unknown_box"))
        else:
            events = simulate("baxter_sensors", work / "baxter_sensors")
            clean = simulate("baxter_sensors", work / "baxter_sensors_clean", NO_EVENTS, study=False)
            unknown = simulate("baxter_unknown_box", work / "baxter_unknown_box")
        readme = Path(args.readme)
        replace_section(readme, BEGIN, END, section(events, clean, unknown))
        print(f"updated {readme}")
    finally:
        if not (args.keep or args.runs):
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
