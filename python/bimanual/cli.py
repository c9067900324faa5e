"""The ``bimanual`` command line."""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _example(args: argparse.Namespace) -> int:
    from bimanual.systems import paper_planar_system
    from bimanual._core import Controller, CostKind

    system = paper_planar_system(args.variant)
    q0 = system.reference_configuration
    v = np.zeros(system.nv)
    z0 = np.array([0.0, 0.9, 0.0])
    np.set_printoptions(precision=4, suppress=True)
    print(f"[Shahbazi] planar system ({args.variant}), q0 = {q0}, object held still at z_o = {z0}")
    for cost in (CostKind.TORQUE, CostKind.CONTACT_FORCE):
        ctrl = Controller(system, cost=cost)
        tau = ctrl.step(q0, v, z0, np.zeros(3), np.zeros(3))
        print(f"\ncost {cost.name.lower()}:")
        print(f"  tau       [N m]        = {tau}")
        print(f"  lambda_a  [N, N, N m]  = {ctrl.lambda_a}")
        print(f"  lambda_b  [N, N, N m]  = {ctrl.lambda_b}")
        print(f"  squeeze   [N, N, N m]  = {ctrl.lambda_s}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    """Simulate the study of [Shahbazi] section IV and write figures, summary.json, report.md."""
    import time
    from pathlib import Path

    from tqdm import tqdm

    from bimanual import experiments, report

    wall0 = time.perf_counter()
    settings = experiments.variant_settings(args.variant, fast=args.fast)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    total = experiments.plant_steps_of(settings)
    with tqdm(total=total, desc=f"simulate ({args.variant})", unit="step", unit_scale=True,
              dynamic_ncols=True) as bar:
        summary, logs = experiments.run_variant(
            settings, progress=bar.update, on_run=lambda key: bar.set_postfix_str(key))
    with tqdm(total=len(report.OUTPUTS), desc="write", unit="file", dynamic_ncols=True) as bar:
        report.write_figures(summary, logs, settings, out,
                             tick=lambda name: (bar.set_postfix_str(name), bar.update(1)))
        summary["wall_time_s"] = time.perf_counter() - wall0
        report.write_summary(summary, out)
        bar.update(1)
        report.write_report(summary, logs, settings, out, wall_time_s=summary["wall_time_s"])
        bar.update(1)
    print(f"wrote {len(report.OUTPUTS)} files to {out}/ in {time.perf_counter() - wall0:.1f} s "
          f"(see {out / 'report.md'})")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="bimanual",
        description="Analytic inverse dynamics and contact forces for two arms holding one object.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("example", help="print tau and lambda for the paper's system at q0")
    ex.add_argument("--variant", choices=("paper", "authors"), default="paper")
    ex.set_defaults(func=_example)
    rp = sub.add_parser(
        "reproduce",
        help="simulate the paper's study (section IV); write figures, summary.json and report.md",
    )
    rp.add_argument("--variant", choices=("paper", "authors"), default="paper",
                    help="paper: the printed text; authors: what appear to be the authors' settings")
    rp.add_argument("--out", default="results", help="output folder (default: results/)")
    rp.add_argument("--fast", action="store_true",
                    help="test mode: shorter horizon, fewer sweep points, smaller GIF")
    rp.set_defaults(func=_reproduce)
    from bimanual import bench, simulate

    simulate.add_parser(sub)
    bench.add_parser(sub)
    args = parser.parse_args(argv)
    from bimanual._core import BimanualError

    try:
        return args.func(args)
    except BimanualError as e:  # a bad input or setting: the message says which; no traceback
        print(f"bimanual {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
