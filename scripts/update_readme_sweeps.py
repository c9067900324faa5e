#!/usr/bin/env python3
"""Regenerate the README's sweep section from runs of `bimanual sweep` and `bimanual reproduce`.

    python scripts/update_readme_sweeps.py [--readme README.md] [--keep DIR | --runs DIR]

Runs `bimanual reproduce` (its rate sweep), `bimanual sweep sweeps/rate.toml` and
`bimanual sweep sweeps/robustness.toml --scaling 40` (about 50 minutes on two cores), then
replaces the text between <!-- sweeps:begin --> and <!-- sweeps:end --> with tables built from
their summary.json files, and copies the campaign's success map to docs/figures. With --runs DIR,
DIR holds the folders reproduce/, rate/ and robustness/ of an earlier --keep. Nothing in that
section is typed by hand.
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
BEGIN, END = "<!-- sweeps:begin -->", "<!-- sweeps:end -->"
FIGURE = ROOT / "docs" / "figures" / "robustness_success_map.png"
MASS_ERROR = "model's mass error"  # the campaign's axis labels (sweeps/robustness.toml)


def run(cmd) -> None:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=ROOT)


def g(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def minutes(s: float) -> str:
    return f"{s / 60:.0f} min" if s >= 120 else f"{s:.0f} s"


def section(reproduce: dict, rate: dict, rob: dict) -> str:
    lines = ["`bimanual sweep sweeps/rate.toml`, the paper's rate study as a sweep (the "
             "model-free controller's worst force prediction error of arm a, y component, over "
             "the triangle), against `bimanual reproduce`'s rate sweep:", "",
             "| rate | sweep | reproduce | equal |", "| ---: | ---: | ---: | :---: |"]
    study = {row["control_rate_hz"]: row["force_prediction_error_max_pct"][1]
             for row in reproduce["rate_sweep"]}
    for row in rate["grid"]:
        r = row["control rate [Hz]"]
        a, b = row["force error max, y"], study.get(r)
        lines.append(f"| {g(r, 4)} Hz | {g(a, 4)} % | {g(b, 4)} % | "
                     f"{'yes' if a is not None and a == b else 'no'} |")
    ex = rob["execution"]
    st = rob["statuses"]
    lines += ["", f"`bimanual sweep sweeps/robustness.toml`: {rob['recorded']} random scenarios "
              f"on the MuJoCo plant ({', '.join(f'{k} {v}' for k, v in st.items() if v)}; "
              f"{rob['ended_abnormally']} crashed, timed out or returned NaN) in "
              f"{minutes(ex['busy_wall_time_s'])} of wall time (the time runs were going, over "
              f"every invocation of an interrupted and resumed sweep"
              + "".join(f"; {n} runs on {c}" for c, n in ex.get("clusters", {}).items())
              + "). A run succeeds when it ends and "
              + ", ".join(f"{c['metric']} ≤ {g(c['max'])}" for c in rob["success"]["criteria"])
              + ":", "",
              "| robot | runs | succeeded | rate |", "| --- | ---: | ---: | ---: |"]
    for name, v in rob["success"]["by_group"].items():
        lines.append(f"| {name} | {v['runs']} | {v['succeeded']} | {100 * v['rate']:.1f} % |")
    s = rob["success"]
    lines.append(f"| **all** | {s['runs']} | {s['succeeded']} | {100 * s['rate']:.1f} % |")
    lines += ["", "![success rate over object mass and control rate](docs/figures/"
              f"{FIGURE.name})", ""]
    bad = rob["recorded"] - st["ok"]
    if bad:
        kinds: dict = {}
        for f in rob["failures"]:
            key = (f["group"], f["status"], f["axes"].get("controller", "–"))
            kinds.setdefault(key, []).append(f["axes"].get("object mass [kg]"))
        listed = len(rob["failures"])
        lines += [f"The {bad} runs that did not end" + (f" (the first {listed} listed)"
                                                       if listed < bad else "") + ": " + "; ".join(
            f"{len(m)} {status} on {group} with the {ctrl} controller, object mass "
            f"{g(min(x for x in m if x is not None))}–{g(max(x for x in m if x is not None))} kg"
            for (group, status, ctrl), m in sorted(kinds.items())) + ".", ""]
    lines += [f"The runs that ended with the largest {rob['worst_by']} (each written as a scenario "
              "file that `bimanual simulate` runs as the sweep did, in the output's `worst/`):", "",
              "| run | controller | mass | rate | model's mass error | position error max | "
              "orientation error max |", "| --- | --- | ---: | ---: | ---: | ---: | ---: |"]
    for w in rob["worst"][:8]:
        a, m = w["axes"], w["metrics"]
        lines.append(f"| {w['run_id']} | {a.get('controller', '–')} | "
                     f"{g(a.get('object mass [kg]'))} kg | {g(a.get('control rate [Hz]'), 4)} Hz | "
                     f"{g(100 * a[MASS_ERROR]) if a.get(MASS_ERROR) is not None else '–'} % | "
                     f"{g(m.get('position error max'))} mm | {g(m.get('orientation error max'))} deg |")
    met = rob["metrics"]
    lines += ["", "Over the runs that ended (median, 90th percentile, max): " + "; ".join(
        f"{name} {g(v.get('median'))}, {g(v.get('p90'))}, {g(v.get('max'))}"
        + (f" {v['unit']}" if v["unit"] else "")
        for name, v in met.items() if v.get("n")) + "."]
    sc = rob.get("scaling")
    if sc:
        base = sc["rows"][0]["wall_time_s"]
        lines += ["", f"Scaling (`--scaling {sc['runs']}`: the campaign's first {sc['runs']} runs, "
                  "cluster start included):", "", "| cluster | workers | wall time | speed-up |",
                  "| --- | ---: | ---: | ---: |"]
        for r in sc["rows"]:
            lines.append(f"| {r['cluster']} | {r['workers']} | {g(r['wall_time_s'])} s | "
                         f"{base / r['wall_time_s']:.2f}x |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--readme", default=str(ROOT / "README.md"))
    p.add_argument("--keep", help="keep the runs' folders here")
    p.add_argument("--runs", help="the folders of an earlier --keep: no new runs")
    args = p.parse_args()
    work = Path(args.runs or args.keep or tempfile.mkdtemp(prefix="bimanual-sweeps-"))
    try:
        if not args.runs:
            bm = [sys.executable, "-m", "bimanual.cli"]
            run(bm + ["reproduce", "--out", work / "reproduce"])
            run(bm + ["sweep", ROOT / "sweeps" / "rate.toml", "--out", work / "rate"])
            run(bm + ["sweep", ROOT / "sweeps" / "robustness.toml", "--out", work / "robustness",
                      "--scaling", "40"])
        reproduce, rate, rob = (json.loads((work / name / "summary.json").read_text())
                                for name in ("reproduce", "rate", "robustness"))
        shutil.copyfile(work / "robustness" / "success_map.png", FIGURE)
        readme = Path(args.readme)
        replace_section(readme, BEGIN, END, section(reproduce, rate, rob))
        print(f"updated {readme} and {FIGURE.relative_to(ROOT)}")
    finally:
        if not (args.keep or args.runs):
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
