"""The non-throwing step from Python: try_step returns a Status, last_report says why (the C++
tryStep and lastReport, status.hpp), and step raises the same message."""

import numpy as np
import pytest

import bimanual
from bimanual import Check, Status

Z = np.array([0.0, 0.9, 0.0])
SINGULAR_Q = np.array([np.pi / 2, 0.0, 0.0, 2 * np.pi / 3, -np.pi / 3, np.pi / 3])  # arm a stretched


@pytest.fixture
def paper():
    return bimanual.paper_planar_system("paper")


@pytest.mark.parametrize("cost", [bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE])
def test_ok_step_equals_step(paper, cost):
    q, v = paper.reference_configuration, np.zeros(paper.nv)
    a, b = bimanual.Controller(paper, cost=cost), bimanual.Controller(paper, cost=cost)
    assert a.try_step(q, v, Z, np.zeros(3), np.zeros(3)) == Status.OK
    assert a.last_report.ok and a.last_report.check == Check.NONE
    np.testing.assert_array_equal(a.tau, b.step(q, v, Z, np.zeros(3), np.zeros(3)))
    np.testing.assert_array_equal(a.lambda_c, b.lambda_c)


def test_singular_state_is_a_status_with_its_pivot(paper):
    c = bimanual.Controller(paper)
    v = np.zeros(paper.nv)
    assert c.try_step(SINGULAR_Q, v, Z, np.zeros(3), np.zeros(3)) == Status.SINGULAR
    r = c.last_report
    assert r.check in (Check.GRASP_JACOBIAN_RANK, Check.TASK_RANK, Check.CLOSURE)
    assert r.received < r.expected and 0 <= r.value <= r.bound
    assert np.isnan(c.tau).all() and np.isnan(c.lambda_c).all() and np.isnan(c.a_des).all()
    with pytest.raises(bimanual.SingularConfigurationError) as e:
        c.step(SINGULAR_Q, v, Z, np.zeros(3), np.zeros(3))
    assert str(e.value) == r.message


def test_invalid_input_names_the_argument_and_entry(paper):
    c = bimanual.Controller(paper)
    q, v = paper.reference_configuration, np.zeros(paper.nv)
    v[2] = np.nan
    assert c.try_step(q, v, Z, np.zeros(3), np.zeros(3)) == Status.INVALID_INPUT
    r = c.last_report
    assert (r.check, r.what, r.index) == (Check.NON_FINITE_VALUE, "v", 2)
    assert r.message == "v: expected finite values, got nan at index 2"
    v[2] = 2 * bimanual._core.INPUT_BOUND
    assert c.try_step(q, v, Z, np.zeros(3), np.zeros(3)) == Status.INVALID_INPUT
    assert c.last_report.check == Check.OVERFLOW and c.last_report.bound == bimanual._core.INPUT_BOUND
    assert c.try_step(q[:5], np.zeros(paper.nv), Z, np.zeros(3), np.zeros(3)) == Status.INVALID_INPUT
    assert (c.last_report.check, c.last_report.expected, c.last_report.received) == (Check.SIZE, 6, 5)
    # a good step afterwards clears the report
    assert c.try_step(q, np.zeros(paper.nv), Z, np.zeros(3), np.zeros(3)) == Status.OK
    assert c.last_report.ok


def test_model_free_try_step(paper):
    q, v = paper.reference_configuration, np.zeros(paper.nv)
    rough = bimanual.paper_planar_system("paper")
    rough.object = bimanual.rough_object_midway(rough, q, 1.0, np.full(3, 0.1))
    mf = bimanual.ModelFreeController(rough)
    a = np.zeros(paper.nv)
    assert mf.try_step(q, v, Z, np.zeros(3), np.zeros(3), a) == Status.OK
    a[0] = np.inf
    assert mf.try_step(q, v, Z, np.zeros(3), np.zeros(3), a) == Status.INVALID_INPUT
    assert mf.last_report.what == "a_measured" and np.isnan(mf.tau).all()


def test_torque_of_an_inconsistent_acceleration_is_refused(paper):
    """torque(a_des) is eq. (10) for the caller's a_des: one that violates the closure of the
    chain (J_g a + Jdot_g v = 0) has no torque that realises it."""
    c = bimanual.Controller(paper)
    q, v = paper.reference_configuration, np.zeros(paper.nv)
    c.compute_terms(q, v)
    J_g = c.terms()["J_g"]
    consistent = np.linalg.svd(J_g)[2][-1]  # in null(J_g)
    np.testing.assert_allclose(J_g @ consistent, 0, atol=1e-12)
    assert np.all(np.isfinite(c.torque(consistent)))
    bad = consistent + J_g[0]  # leaves null(J_g)
    with pytest.raises(bimanual.InvalidArgumentError,
                       match=r"^a_des: expected a constraint-consistent acceleration"):
        c.torque(bad)
