"""A floating base standing on its contacts while the hands carry the box: the shipped scenarios
on both plants, the MuJoCo free joint's conventions, and the scenario file's checks.

Measured on the short horizon (0.3 s): on the Pinocchio plant (feet welded) the world-contact
forces match the prediction to 3e-11 relative (TALOS) and 4e-12 (CENTAURO), the hands' to 2e-10;
on MuJoCo (floor contacts) the feet slip 0.11 mm (TALOS) and 0.002 mm (CENTAURO) and lift 0.05 mm
and 0.0003 mm, the object's position error stays below 0.3 mm, and TALOS's world-contact forces
match the prediction to 5e-7 relative once the start's transient is over (t >= 0.2 s).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from bimanual.cli import main
from bimanual.sim import metrics, run
from bimanual.sim.run import make_plant
from bimanual.study import scenario
from bimanual.study.reader import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
STANDING = ("talos_box_standing", "centauro_box_standing")

mujoco = pytest.importorskip("mujoco")


def setup_of(name, *overrides, short=True):
    return scenario.build(scenario.load_scenario(SCENARIOS / f"{name}.toml", list(overrides)),
                          short=short)


@pytest.fixture(scope="module", params=STANDING)
def standing(request):
    return request.param


def test_pinocchio_plant_forces_equal_the_prediction(standing):
    r = metrics.run_summary(run(setup_of(standing, "plant.type=pinocchio")))
    assert r["world_force_prediction_rel_max"] <= 1e-6, r["world_force_prediction_rel_max"]
    assert r["force_prediction_relative_error_force"] <= 1e-6
    assert r["force_prediction_relative_error_moment"] <= 1e-6
    assert r["foot_slip_max_m"] <= 1e-9 and r["foot_lift_max_m"] <= 1e-9  # welded
    assert r["position_error_max_m"] < 1e-4
    assert r["contact_margin_min_n"] > 0 and r["com_margin_min_m"] > 0.05
    assert 0 < r["base_drift_m"] < 0.01


def test_mujoco_floor_feet_stay_and_the_box_is_tracked(standing):
    r = metrics.run_summary(run(setup_of(standing, "plant.type=mujoco")))
    assert r["foot_slip_max_m"] < 1e-3 and r["foot_lift_max_m"] < 1e-3, r
    assert r["position_error_max_m"] < 1e-3 and r["orientation_error_max_rad"] < 1e-3
    assert r["contact_margin_min_n"] > 0 and r["com_margin_min_m"] > 0.05
    assert r["world_force_prediction_rel_max_settled"] < 1e-2


def test_mujoco_settles_standing_still():
    """After the reset the robot stands on its soles: at rest, the floor carries its weight."""
    setup = setup_of("talos_box_standing", "plant.type=mujoco")
    plant = make_plant(setup)
    s = plant.state()
    assert np.max(np.abs(s.v)) == 0.0
    assert np.max(np.abs(s.q[7:] - setup.q0[7:])) < 1e-4  # the joints were held at q0
    assert abs(s.q[2] - setup.q0[2]) < 1e-3  # the base moved by the contacts' penetration only
    # Held again, the joints still: the contact forces carry robot and box.
    d = plant.data
    d.eq_active[plant._holds] = 1
    for _ in range(200):
        mujoco.mj_step(plant.model, d)
    w = plant._world_wrenches()
    mass = float(np.sum(plant.model.body_mass))
    assert w[2] + w[8] == pytest.approx(9.81 * mass, rel=2e-3)


def test_mujoco_free_joint_in_pinocchio_conventions():
    """MuJoCo's free joint (p, w x y z; world linear, body angular velocity) read as Pinocchio's
    free flyer (p, x y z w; body linear and angular): a small step of MuJoCo moves the base as
    pinocchio.integrate(q, v dt) does."""
    setup = setup_of("talos_box_standing", "plant.type=mujoco")
    plant = make_plant(setup)
    d, m = plant.data, plant.model
    b = plant._base
    rng = np.random.default_rng(5)
    q_base = pin.SE3ToXYZQUAT(pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.1, 0.2, 1.0])))
    b.set_q(d, q_base)
    assert np.allclose(b.get_q(d), q_base)
    d.qvel[:] = 0.0
    d.qvel[b.d:b.d + 6] = rng.standard_normal(6)
    v = plant._v()[:6]
    R = b.rotation(d)
    assert np.allclose(R, pin.Quaternion(q_base[6], *q_base[3:6]).matrix())
    assert np.allclose(v[:3], R.T @ d.qvel[b.d:b.d + 3]) and np.allclose(v[3:], d.qvel[b.d + 3:b.d + 6])
    free = pin.Model()
    free.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    h = 1e-6
    expected = pin.integrate(free, q_base, v * h)
    d.qpos[b.q:b.q + 7] = np.r_[q_base[:3], q_base[6], q_base[3:6]]
    qpos = d.qpos.copy()
    mujoco.mj_integratePos(m, qpos, d.qvel, h)
    w, x, y, z = qpos[b.q + 3:b.q + 7]
    assert np.allclose(np.r_[qpos[b.q:b.q + 3], x, y, z, w], expected, atol=1e-11)


def test_simulate_command_writes_the_standing_metrics(tmp_path):
    out = tmp_path / "talos"
    assert main(["simulate", str(SCENARIOS / "talos_box_standing.toml"), "--short", "--out",
                 str(out)]) == 0
    run_ = json.loads((out / "summary.json").read_text())["run"]
    for k in ("base_drift_m", "foot_slip_max_m", "foot_lift_max_m", "com_margin_min_m",
              "world_force_prediction_rel_max", "contact_margin_min_n"):
        assert k in run_, k
    assert "## Standing" in (out / "report.md").read_text()


@pytest.mark.parametrize("overrides, key, words", [
    (["robot.contacts=[]"], "[robot] contacts", "at least one"),
    (["robot.floating_base=false"], "[robot] contacts", "has no effect without floating_base"),
    (["controller.type=model_free"], "[controller] type", "full_model"),
    (["controller.cost=contact_force"], "[controller] cost", "not yet"),
    (["robot.contacts=[{frame = 'nope'}]"], "[robot.contacts[0]] frame", "unknown frame 'nope'"),
    (["robot.contacts=[{frame = 'left_sole_link', type = 'point', half_lengths = [0.1, 0.1]}]"],
     "half_lengths", "has no effect with type = 'point'"),
    (["monitor.enabled=true"], "[monitor] enabled", "not yet"),
])
def test_scenario_errors_name_the_key(overrides, key, words):
    with pytest.raises(ScenarioError) as e:
        scenario.build(scenario.load_scenario(SCENARIOS / "talos_box_standing.toml", overrides),
                       short=True)
    assert key in str(e.value) and words in str(e.value), str(e.value)
