"""Generated inputs (hypothesis) at the entry points this layer added: the bound grasp matrix and
force split, scenario overrides, and the one closed loop's bounds. Each input either gives a
finite answer or a library error that names the argument; nothing else may happen."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import bimanual
from bimanual.study import scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, 1e300, -1e300]),
                    st.integers(-10, 10))
vectors = st.one_of(st.lists(numbers, min_size=0, max_size=7),
                    st.lists(numbers, min_size=0, max_size=7).map(np.array),
                    st.sampled_from(["abc", None, [1j, 2, 3], [[1.0, 2.0, 3.0]]]))


@SETTINGS
@given(space=st.sampled_from([bimanual.TaskSpace.PLANAR, bimanual.TaskSpace.SPATIAL]),
       p_oa=vectors, p_ob=vectors)
def test_grasp_matrix_is_finite_or_names_the_argument(space, p_oa, p_ob):
    try:
        G = np.asarray(bimanual.grasp_matrix(space, p_oa, p_ob))
    except bimanual.InvalidArgumentError as e:
        assert str(e).startswith(("p_oa", "p_ob")), str(e)
        return
    k = 3 if space == bimanual.TaskSpace.PLANAR else 6
    assert G.shape == (2 * k, k) and np.all(np.isfinite(G))


@SETTINGS
@given(G=st.one_of(st.lists(st.lists(numbers, min_size=3, max_size=3), min_size=0, max_size=7),
                   st.sampled_from([np.zeros((6, 3)), np.zeros((0, 0)), "G"])),
       lam=vectors)
def test_force_split_is_finite_or_names_the_argument(G, lam):
    try:
        lm, ls = bimanual.force_split(G, lam)
    except bimanual.InvalidArgumentError as e:
        assert str(e).startswith(("G_o", "lambda_c")), str(e)
        return
    assert np.all(np.isfinite(lm)) and np.all(np.isfinite(ls))


KEYS = ["controller.rate_hz", "controller.kp", "controller.type", "plant.step_s", "plant.type",
        "plant.mujoco.weld_solref", "run.short_horizon_s", "controller.model_free.delay_steps",
        "object.mass", "contoller.kp", "plant.stepp", ""]
VALUES = st.one_of(st.sampled_from(["nan", "inf", "1e300", "-1", "0", "[]", "[1, 2]", '"x"', "mujoco",
                                    "true", "{a = 1}", "", "1e-9", "10000000"]),
                   st.text(max_size=12))


@SETTINGS
@given(key=st.sampled_from(KEYS), value=VALUES, eq=st.booleans())
def test_overrides_give_a_scenario_or_a_scenario_error(key, value, eq):
    text = f"{key}={value}" if eq else f"{key}{value}"
    try:
        s = scenario.load_scenario(SCENARIOS / "baxter_box.toml", [text])
    except scenario.ScenarioError as e:
        assert "override" in str(e), str(e)
        return
    assert s.controller.rate_hz > 0 and math.isfinite(s.plant.step_s)


@SETTINGS
@given(horizon=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                         st.sampled_from([0.0, -1.0, 1e300, 1e9])),
       step=st.sampled_from([2.5e-4, 5e-4, 1e-9, 3e-4, 0.0]))
def test_the_loop_rejects_bad_horizons_and_steps_before_running(horizon, step):
    from dataclasses import replace

    from bimanual.sim import run
    from test_sim import planar_setup

    setup = planar_setup()
    setup.plant = replace(setup.plant, step_s=step)
    product = horizon * 200 if math.isfinite(horizon) and horizon > 0 else 0.0
    periods = round(product) if math.isfinite(product) else 0
    valid = step in (2.5e-4, 5e-4) and periods >= 1 and periods * 0.005 / step <= 10_000_000
    assume(not valid or periods <= 4)  # a valid run long enough to matter is not run here
    if valid:
        assert len(run(setup, horizon_s=horizon).t) == periods
        return
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^(step_s|horizon_s)"):
        run(setup, horizon_s=horizon)
