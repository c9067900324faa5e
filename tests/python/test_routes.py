"""The two routes from Python: Route.STRUCTURED (default, the k x k route) and Route.PAPER (eqs.
(10)-(12), (15) as printed) give the same tau, forces and a_des; the C++ suite
(tests/cpp/test_structured_route.cpp) holds them to each other on more states and weights."""

import numpy as np
import pytest

import bimanual
from bimanual import CostKind, Route


@pytest.mark.parametrize("cost", [CostKind.TORQUE, CostKind.CONTACT_FORCE])
@pytest.mark.parametrize("name", ["paper", "baxter"])
def test_routes_agree(name, cost):
    system = bimanual.paper_planar_system() if name == "paper" else bimanual.baxter_box_system()
    q = system.reference_configuration
    rng = np.random.default_rng(3)
    v = 0.05 * rng.standard_normal(system.nv)
    ours = bimanual.Controller(system, cost=cost)
    paper = bimanual.Controller(system, cost=cost, route=Route.PAPER)
    assert ours.active_route == Route.STRUCTURED and paper.active_route == Route.PAPER
    ours.compute_terms(q, v)
    t = ours.terms()
    if system.task_space == bimanual.TaskSpace.PLANAR:
        pose = t["z_o"] + np.array([0.01, -0.02, 0.03])
    else:
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"] + np.array([0.01, 0.0, 0.02])
    k = system.k
    args = (q, v, pose, 0.1 * np.ones(k), 0.2 * np.ones(k))
    tau = ours.step(*args)
    np.testing.assert_allclose(tau, paper.step(*args), rtol=0, atol=1e-10 * max(1, abs(tau).max()))
    for field in ("a_des", "lambda_a", "lambda_b", "lambda_m", "lambda_s"):
        a, b = getattr(ours, field), getattr(paper, field)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(1, abs(b).max()), err_msg=field)
    # the paper's inspection terms are formed on request on the structured route
    for key in ("M_hat", "h_hat", "P_qr"):
        np.testing.assert_allclose(ours.terms()[key], paper.terms()[key], atol=1e-10)
    np.testing.assert_allclose(ours.weight, paper.weight, atol=1e-9 * max(1, abs(paper.weight).max()))


def test_underactuated_falls_back_to_the_paper_route():
    system = bimanual.paper_planar_system()
    S = np.eye(system.nv)[1:]  # the first joint unactuated: nu = nv - 1 >= nv - k
    system.actuation = S
    c = bimanual.Controller(system)
    assert c.active_route == Route.PAPER
    with pytest.raises(bimanual.ArgumentTypeError, match="route"):
        bimanual.Controller(system, route="paper")
