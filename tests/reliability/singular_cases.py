"""Cases at and near the exact singularity of the paper's system: arm a stretched
([Shahbazi] section IV, q0 = [pi/2, 0, 0, 2pi/3, -pi/3, pi/3], v = 0), arm b or both stretched,
for both costs, both variants and the model-free controller.

At the singularity the step must be refused (the message says "singular"); approaching it along
null(J_g) (so the chain stays closed to first order) at distances 1 ... 1e-15, the step may be
refused or answered, but an answer must close the chain (``fixtures.closure_checked``): a rank test
that is not monotone in the distance shows up as accepted answers that violate eq. (6).
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

import fixtures as fx
from bimanual import Controller, CostKind, ModelFreeController
from cases import Case

TORQUE, CONTACT = CostKind.TORQUE, CostKind.CONTACT_FORCE


def _singular() -> Iterator[Case]:
    """The paper's exact singularity (arm a stretched) and points approaching it on the
    constraint manifold (along null(J_g)): rejected by a test monotone in the distance, or a
    correct answer."""
    target = "singular configurations"
    s = fx.system("paper")
    ctrl = Controller(s)
    ctrl.compute_terms(fx.PAPER_SINGULAR_Q, np.zeros(s.nv))
    direction = np.linalg.svd(ctrl.terms()["J_g"])[2][-1]  # (nv) in null(J_g)
    expect = ("singular",)
    stretched_b = np.array([np.pi / 3, np.pi / 3, -np.pi / 3, np.pi / 2, 0.0, 0.0])
    both = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, 0.0, 0.0])
    for cost in (TORQUE, CONTACT):
        for name in ("paper", "authors"):
            for label, q in (("arm a stretched", fx.PAPER_SINGULAR_Q), ("arm b stretched", stretched_b),
                             ("both stretched", both)):
                yield Case("singular configuration", target, f"Controller({name}, {cost.name.lower()})"
                           f".step(q={label}, v=0)", False, expect,
                           run=lambda name=name, cost=cost, q=q: fx.hold_step(
                               Controller(fx.system(name), cost=cost), q, np.zeros(6)))
        for e in range(0, 16):
            q = fx.PAPER_SINGULAR_Q + 10.0**-e * direction
            yield Case("singular configuration", target, f"Controller(paper, {cost.name.lower()})"
                       f".step(q=arm a stretched + 1e-{e:02d} null(J_g), v=0)", None, expect,
                       run=lambda cost=cost, q=q: fx.hold_step(Controller(s, cost=cost), q, np.zeros(6)))
    rough = fx.rough_system("paper")
    for e in (None, 12, 8, 4, 0):
        q = fx.PAPER_SINGULAR_Q + (0.0 if e is None else 10.0**-e * direction)
        text = "arm a stretched" + ("" if e is None else f" + 1e-{e:02d} null(J_g)")

        def model_free(q=q):
            c = Controller(rough)
            c.compute_terms(q, np.zeros(6))
            mf = ModelFreeController(rough)
            mf.step(q, np.zeros(6), c.terms()["z_o"], np.zeros(3), np.zeros(3), np.zeros(6))
            return fx.closure_checked(mf, "lambda_predicted")

        yield Case("singular configuration", target, f"ModelFreeController(paper).step(q={text})",
                   False if e is None else None, expect, run=model_free)


def cases(rng: np.random.Generator) -> list:
    del rng
    return list(_singular())
