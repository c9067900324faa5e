"""The MuJoCo plant with surface grasps ([grasp] contact = "surface"): pads on the hands press the
box's faces, friction alone holds it once the temporary welds are released; what the plant measures
(pad wrenches in the controller's sign, normal forces, slip, dropped), the grasp metrics, the
static-hold creep study, and the [grasp] keys of the scenario file."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from bimanual.sim import metrics, run
from bimanual.sim.log import Log
from bimanual.sim.mujoco_model import mujoco
from bimanual.sim.mujoco_plant import MujocoPlant
from bimanual.study import creep_study
from bimanual.study.reader import ScenarioError
from bimanual.study.scenario import build, load_scenario, read_document, read_scenario
from conftest import assert_close

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
BAXTER, PLANAR = SCENARIOS / "baxter_box.toml", SCENARIOS / "planar_paper.toml"
SURFACE = ["plant.type=mujoco", "grasp.contact=surface"]
RATE = 200.0  # [Hz] baxter_box's control rate


def surface_setup(*overrides):
    return build(load_scenario(BAXTER, SURFACE + list(overrides)), check_reach=False)


def squeeze_direction(setup) -> np.ndarray:
    T_a, T_b = (np.asarray(T) for T in setup.system.hand_poses(setup.q0))
    e = T_b[:3, 3] - T_a[:3, 3]
    return e / np.linalg.norm(e)


class SqueezeHold:
    """Torques of a static hold: the contact-force-minimising controller (each hand carries half
    the weight, no grasp moment) plus J_a^T (F e) - J_b^T (F e), an internal force that presses
    both pads with F [N] and moves nothing."""

    def __init__(self, setup, squeeze_n: float):
        self.setup, self.F = setup, squeeze_n
        self.ctrl = bimanual.Controller(setup.system, cost=bimanual.CostKind.CONTACT_FORCE)
        self.model = bimanual.to_pinocchio(setup.system)
        self.data = self.model.createData()
        self.frames = [self.model.getFrameId(n) for n in (setup.system.frame_a, setup.system.frame_b)]

    def __call__(self, state) -> np.ndarray:
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, state.q)
        pin.framesForwardKinematics(m, d, state.q)
        p = [d.oMf[f].translation for f in self.frames]
        e = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
        J = [pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f in self.frames]
        k = self.setup.k
        tau = self.ctrl.step(state.q, state.v, self.setup.T_o0, np.zeros(k), np.zeros(k))
        return np.asarray(tau) + self.F * (J[0].T @ e - J[1].T @ e)


def hold(plant, torque, seconds: float) -> list:
    n_sub = round(1.0 / (RATE * plant.step_s))
    return [plant.hold(torque(plant.state()), n_sub) for _ in range(round(seconds * RATE))]


# --- the model ------------------------------------------------------------------------------------
def test_the_surface_model_of_baxter_box():
    setup = surface_setup()
    plant = MujocoPlant(setup)
    m, d = plant.model, plant.data
    name = lambda kind, i: mujoco.mj_id2name(m, kind, int(i))  # noqa: E731
    GEOM, BODY, EQ = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_EQUALITY
    # contacts are on, and only two explicit pairs can make any: every geom's contype and
    # conaffinity are 0, so MuJoCo's broad phase pairs nothing else (no self-collisions, no floor)
    assert not m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    pairs = {(name(GEOM, m.pair_geom1[i]), name(GEOM, m.pair_geom2[i])) for i in range(m.npair)}
    assert pairs == {("pad_a", "object_box"), ("pad_b", "object_box")}
    assert_close(m.pair_friction[:, 0], [0.6, 0.6], 0.0, "mu of the pairs")
    assert m.opt.cone == int(mujoco.mjtCone.mjCONE_ELLIPTIC) and m.opt.impratio == 100.0
    # each pad a body of its own, fixed to its hand (no joint); the object a free box of its size
    for tag, hand in (("a", "right_gripper"), ("b", "left_gripper")):
        body = m.body(f"pad_{tag}")
        assert name(BODY, body.parentid[0]) == hand and body.jntnum[0] == 0
    assert_close(m.geom("object_box").size, 0.5 * np.array(setup.object_size), 1e-12, "box")
    # no weld but the temporary ones, and those active until the release
    assert sorted(name(EQ, i) for i in range(m.neq)) == ["weld_a", "weld_b"]
    assert np.all(d.eq_active == 1) and not plant.released
    # the pads press the faces: pad a along +e, pad b along -e, overlapping by pad_penetration
    e = squeeze_direction(setup)
    T_a, T_b = plant.pad_poses()
    assert_close(T_a[:3, 2], e, 1e-12, "n_a") and assert_close(T_b[:3, 2], -e, 1e-12, "n_b")
    assert_close(plant.pad_face_distance, [0.5 * (0.47417 - 0.45)] * 2, 1e-5, "face distance")
    assert list(plant._pad_contacts()) == [4, 4]  # a box on a box: the pad's four corners
    assert_close(d.contact.dist, np.full(8, -1e-4), 1e-9, "initial overlap")
    assert len(plant.contact_names) == 2


def test_the_object_welded_to_the_world_or_to_the_hands_does_not_move():
    """Until the release the temporary welds hold the object: relative to the pads (welded to the
    hands) or in the world (a fixture), even with zero torque on falling arms."""
    for weld in ("hands", "world"):
        setup = surface_setup("grasp.weld_release_s=1.0", f"plant.mujoco.temporary_weld={weld}")
        plant = MujocoPlant(setup)
        T_o0 = plant.state().T_o
        X0 = [np.linalg.inv(T) @ T_o0 for T in plant.pad_poses()]
        records = hold(plant, lambda s: np.zeros(setup.system.nu), 0.3)
        T_o = plant.state().T_o
        assert not any(r.extras["released"] for r in records)
        assert np.all(np.isnan(records[-1].extras["slip_position_m"]))
        if weld == "world":
            assert_close(T_o, T_o0, 1e-4, "the object on its fixture")
            assert np.linalg.norm(plant.state().q - setup.q0) > 0.05  # while the arms fall
        else:
            for X, T_p in zip(X0, plant.pad_poses()):  # to the welds' compliance under the
                # falling arms' load (about 0.2 mm, 0.3 mrad here)
                assert_close(np.linalg.inv(T_p) @ T_o, X, 1e-3, "the object in a pad's frame")
            assert T_o[2, 3] < T_o0[2, 3] - 0.01  # carried down by the falling arms


# --- what the plant measures ---------------------------------------------------------------------------
def test_a_squeezing_hold_presses_the_pads_in_the_controllers_sign():
    """After the release, a squeeze of 20 N presses each pad with 20 N along its normal. In the
    controller's convention (the object's force on hand i) the pad force points back at the hand:
    lambda_a . e < 0 < lambda_b . e, so the squeeze coordinate (f_a - f_b) . e / 2 with
    f_i = -lambda_i is +20 N; the hands carry the weight, and the box barely slips."""
    setup = surface_setup()
    plant = MujocoPlant(setup)
    records = hold(plant, SqueezeHold(setup, 20.0), 1.0)
    ex = records[-1].extras
    e = squeeze_direction(setup)
    lam = ex["pad_lambda"]  # (2, 6)
    assert ex["released"] and not ex["dropped"] and list(ex["pad_contacts"]) == [4, 4]
    assert lam[0, :3] @ e < 0.0 < lam[1, :3] @ e
    assert_close(ex["normal_force"], [20.0, 20.0], 0.5, "normal forces [N]")
    assert_close(0.5 * (-lam[0, :3] + lam[1, :3]) @ e, 20.0, 0.5, "squeeze coordinate [N]")
    weight = setup.system.object.mass * np.asarray(setup.system.gravity)
    assert_close(lam[:, :3].sum(axis=0), weight, 0.05 * np.linalg.norm(weight), "weight")
    # after the release lambda is the pads' wrench alone
    assert_close(records[-1].lambda_end, lam, 1e-12, "lambda = the pads' wrench")
    assert np.max(ex["slip_position_m"]) < 1e-3 and np.max(ex["slip_angle_rad"]) < 5e-3
    # a second route to the pads' wrench: MuJoCo's contact forces in the contact frames
    m, d = plant.model, plant.data
    other = np.zeros((2, 6))
    f6 = np.zeros(6)
    for c in range(d.ncon):
        mujoco.mj_contactForce(m, d, c, f6)
        frame = d.contact.frame[c].reshape(3, 3)  # rows: normal, tangents (world)
        i = int(np.flatnonzero(plant._pad_geoms == d.contact.geom[c][0])[0])
        sign = 1.0 if d.contact.geom[c][1] == m.geom("object_box").id else -1.0
        F = sign * frame.T @ f6[:3]  # on geom2 = the object
        p_i = d.site_xpos[plant._hand_sites[i]]
        other[i] -= np.concatenate([F, np.cross(d.contact.pos[c] - p_i, F)])
    assert_close(lam, other, 1e-9, "pad wrench: constraint rows vs mj_contactForce")


def test_contacts_only_between_pads_and_object_through_the_release():
    setup = surface_setup()
    plant = MujocoPlant(setup)
    box = plant.model.geom("object_box").id
    n_sub = round(1.0 / (RATE * plant.step_s))
    squeeze = SqueezeHold(setup, 20.0)
    for _ in range(int(0.5 * RATE)):
        plant.hold(squeeze(plant.state()), n_sub)
        g = plant.data.contact.geom
        assert np.all(g[:, 1] == box) and np.all(np.isin(g[:, 0], plant._pad_geoms)), g


def test_without_a_squeeze_the_box_drops_and_the_run_stops():
    """The torque-minimising controller pulls the hands apart (its optimum has tension and grasp
    moments, which pads cannot give): the box falls after the release, the run stops there and its
    summary says so."""
    setup = surface_setup()
    log = run(setup, horizon_s=1.0)
    assert log.stopped.startswith("the object was dropped at t = ")
    assert len(log.t) < RATE * 1.0 and all(len(v) == len(log.t) for v in log.extras.values())
    s = metrics.run_summary(log)
    assert s["dropped"] is True and s["object_held"] is False
    assert s["released_at_s"] == pytest.approx(0.25) and s["dropped_at_s"] > 0.25
    assert len(s["normal_force_min_n"]) == 2 and min(s["normal_force_min_n"]) == 0.0
    rigid = metrics.run_summary(run(build(load_scenario(BAXTER, ["plant.type=mujoco"]),
                                          check_reach=False), horizon_s=0.05))
    assert "object_held" not in rigid  # welded grasps report no slip


def test_grasp_metrics_from_the_extras():
    def log_of(released, slip, dropped, normal):
        n = len(released)
        log = Log.empty(n, 14, 14, 14, 6, ("a", "b"), name="x", plant="mujoco", controller="c",
                        cost="torque", control_rate_hz=100.0, plant_step_s=1e-3, planar=False)
        log.t = np.arange(n) / 100.0
        log.extras = {"released": released, "dropped": dropped,
                      "slip_position_m": [np.array([s, s / 2]) for s in slip],
                      "slip_angle_rad": [np.array([s, s]) for s in slip],
                      "normal_force": [np.array(f) for f in normal]}
        return log

    normal = [(5.0, 6.0), (20.0, 19.0), (18.0, 21.0)]
    g = metrics.grasp_metrics(log_of([False, True, True], [math.nan, 0.002, 0.004],
                                     [False] * 3, normal))
    assert g["object_held"] is True and g["released_at_s"] == pytest.approx(0.01)
    assert g["slip_max_m"] == 0.004 and g["slip_max_rad"] == 0.004
    assert g["normal_force_min_n"] == [18.0, 19.0]  # from the release on
    g = metrics.grasp_metrics(log_of([False, True, True], [math.nan, 0.002, 0.011], [False] * 3,
                                     normal))
    assert g["object_held"] is False  # slid 1.1 cm
    g = metrics.grasp_metrics(log_of([False, True, True], [math.nan, 0.0, 0.001],
                                     [False, False, True], normal))
    assert g["object_held"] is False and g["dropped_at_s"] == pytest.approx(0.03)
    g = metrics.grasp_metrics(log_of([False, False], [math.nan] * 2, [False] * 2, normal[:2]))
    assert g["object_held"] is None and g["slip_max_m"] is None


# --- the creep study ---------------------------------------------------------------------------------
def test_the_creep_table_has_a_row_per_combination_and_creep_falls_with_impratio():
    rig = creep_study.CreepRig(hold_s=1.0)
    rows = creep_study.creep_table(rig)
    assert [(r["cone"], r["impratio"]) for r in rows] == [
        (c["contact_cone"], c["contact_impratio"]) for c in creep_study.COMBINATIONS]
    assert all(not r["dropped"] and abs(r["normal_force_n"] - 20.0) < 0.2 for r in rows)
    elliptic = [r["slip_m"] for r in rows if r["cone"] == "elliptic"]  # impratio 1, 10, 100
    assert elliptic[0] > 5 * elliptic[1] > 25 * elliptic[2] > 0.0
    assert rows[0]["slip_m"] > elliptic[0]  # pyramidal creeps faster than elliptic at 1
    text = creep_study.creep_markdown(rows)
    assert text.count("\n| pyramidal |") + text.count("\n| elliptic |") == len(rows)
    with pytest.raises(bimanual.InvalidArgumentError, match="combinations"):
        creep_study.creep_table(rig, combinations=[{"cone": "elliptic"}])


def test_a_scenarios_creep_uses_its_contact_settings():
    setup = surface_setup("plant.mujoco.contact_impratio=10", "grasp.mu=0.8")
    row = creep_study.scenario_creep(setup, squeeze_n=15.0, hold_s=0.5)
    assert (row["cone"], row["impratio"], row["mu"], row["squeeze_n"]) == ("elliptic", 10.0, 0.8, 15.0)
    assert row["step_s"] == setup.plant.step_s and row["mass_kg"] == 2.0
    masses = creep_study.pad_masses(setup)
    assert row["pad_mass_kg"] == list(masses) and all(0.1 < m < 10.0 for m in masses)


def test_the_rig_predicts_the_creep_of_the_plants_static_hold():
    """Two routes to one creep: Baxter's squeezing hold in the plant, and the rig with the same
    contact settings and pad mobilities (elliptic cone, impratio 1: the creep dwarfs the
    release's transient)."""
    setup = surface_setup("plant.mujoco.contact_impratio=1")
    plant = MujocoPlant(setup)
    seconds = 2.0
    records = hold(plant, SqueezeHold(setup, 20.0), setup.grasp.weld_release_s + seconds)
    slip = float(np.max(records[-1].extras["slip_position_m"]))
    row = creep_study.scenario_creep(setup, squeeze_n=20.0, hold_s=seconds)
    assert 1e-3 < slip and abs(slip - row["slip_m"]) < 0.05 * row["slip_m"], (slip, row["slip_m"])


# --- the scenario keys -------------------------------------------------------------------------------
def test_an_override_of_grasp_contact_is_checked_like_the_file():
    doc = read_document(BAXTER)
    doc["grasp"] = {"contact": "surface"}
    assert read_scenario(doc, BAXTER).grasp == load_scenario(BAXTER, ["grasp.contact=surface"]).grasp
    assert surface_setup().grasp.contact == "surface"
    doc["grasp"] = {"contact": "soft"}
    with pytest.raises(ScenarioError) as from_file:
        read_scenario(doc, BAXTER)
    with pytest.raises(ScenarioError) as from_override:
        load_scenario(BAXTER, ["grasp.contact=soft"])
    assert str(from_file.value) == (f"{BAXTER}: [grasp] contact: expected one of ['rigid', "
                                    f"'surface'], got 'soft'")
    assert str(from_override.value) == str(from_file.value).replace(
        f"{BAXTER}: ", f"{BAXTER}: override 'grasp.contact=soft': ")
    assert load_scenario(BAXTER, SURFACE + ["grasp.f_max=inf"]).grasp.f_max == math.inf


@pytest.mark.parametrize("path, overrides, pattern", [
    (BAXTER, ["grasp.mu=0.5"], r"override 'grasp.mu=0.5': \[grasp\] mu: has no effect with "
                               r"contact = 'rigid'"),
    (BAXTER, ["grasp.friction_cones=true"], r"\[grasp\] friction_cones: has no effect"),
    (BAXTER, ["plant.mujoco.contact_cone=pyramidal"],
     r"\[plant.mujoco\] contact_cone: has no effect with \[grasp\] contact = 'rigid'"),
    (PLANAR, ["grasp.contact=surface"], r"\[grasp\] contact: expected 'rigid' with builtin"),
    (BAXTER, SURFACE + ["grasp.pad_half_size=[0.12, 0.03]"],
     r"\[grasp\] pad_half_size: pad a \(\[0.12, 0.03\] m\) reaches over the edge"),
    (BAXTER, SURFACE + ["plant.mujoco.contact_rolling_friction=0.01"],
     r"\[plant.mujoco\] contact_rolling_friction: has no effect with contact_condim = 3"),
    (BAXTER, SURFACE + ["plant.mujoco.contact_solref=[0.0005, 1.0]"],
     r"\[plant.mujoco\] contact_solref: expected a time constant >= 2 step_s"),
    (BAXTER, SURFACE + ["plant.mujoco.pad_penetration=0.02"],
     r"\[plant.mujoco\] pad_penetration: expected less than \[grasp\] pad_thickness"),
    (BAXTER, ["grasp.f_min=30", "grasp.f_max=20"], r"\[grasp\] f_min: expected at most f_max"),
    (BAXTER, SURFACE + ["plant.mujoco.contact_condim=5"],
     r"\[plant.mujoco\] contact_condim: expected one of \[3, 4, 6\], got 5"),
])
def test_bad_grasp_keys_name_the_key(path, overrides, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        build(load_scenario(path, overrides), check_reach=False)


def test_a_rigid_grasp_tolerates_the_defaults_of_surface_keys():
    """--set grasp.contact=rigid on a friction scenario that writes default values out works."""
    doc = read_document(BAXTER)
    doc["grasp"] = {"contact": "surface", "mu": 0.6, "friction_cones": False}
    doc["plant"]["mujoco"]["contact_cone"] = "elliptic"
    s = read_scenario(copy.deepcopy(doc), BAXTER, ["grasp.contact=rigid"])
    assert s.grasp.contact == "rigid"
