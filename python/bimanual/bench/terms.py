"""The Pinocchio terms by algorithm: runs bimanual_terms_bench (installed next to the step's
benchmark binary) and reads its JSON, for the table that ``bimanual bench`` prints."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

TERMS_SYSTEMS = ("planar", "baxter", "talos")  #: the systems bimanual_terms_bench knows


def run_terms_binary(binary: Path, robots: list[str], folder: Path, repeats: int,
                     skipped: list) -> dict | None:
    """Times Pinocchio's ways to compute the terms (bimanual_terms_bench, next to the step's
    binary) on the robots it knows; None when it is not there, there is none to time, or it
    fails (then the reason is in ``skipped``: the rest of the run stands)."""
    terms = binary.with_name("bimanual_terms_bench")
    systems = [r for r in robots if r in TERMS_SYSTEMS]
    if not systems or not (terms.is_file() and os.access(terms, os.X_OK)):
        return None
    out = folder / "terms.json"
    cmd = [str(terms), "--systems", ",".join(systems), "--repeats", str(max(5, 5 * repeats)),
           "--json", str(out)]
    if any(r != "planar" for r in systems):
        from bimanual import BimanualError, example_robot_data_dir

        try:
            cmd += ["--robots", str(example_robot_data_dir())]
        except BimanualError as e:
            skipped.append({"method": "terms algorithms", "robot": "*", "reason": str(e)})
            return None
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0 or not out.is_file():
        skipped.append({"method": "terms algorithms", "robot": "*", "reason":
                        f"bimanual_terms_bench failed ({r.returncode}): {r.stderr.strip()[-300:]}"})
        return None
    return json.loads(out.read_text())
