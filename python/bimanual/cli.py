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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="bimanual",
        description="Analytic inverse dynamics and contact forces for two arms holding one object.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("example", help="print tau and lambda for the paper's system at q0")
    ex.add_argument("--variant", choices=("paper", "authors"), default="paper")
    ex.set_defaults(func=_example)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
