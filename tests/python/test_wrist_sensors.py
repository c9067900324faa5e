"""Simulated sensors and plant imperfections: the MuJoCo plant's wrist force/torque sensors and
their compensation into lambda_i (against the weld wrench, an independent route), the drivers'
errors (``bimanual.sim.sensors``), the encoders, joint friction, torque delay and noise, the push
and the mass change, and the [sensors] / [plant] keys of the scenario file."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from bimanual.sim.mujoco_model import mujoco
from bimanual.sim.mujoco_plant import MujocoPlant
from bimanual.sim.run import run
from bimanual.sim.sensors import Encoders, WristSensors
from bimanual.sim.settings import PlantSettings, SensorSettings
from bimanual.sim.spatial import rotation_from_wxyz
from bimanual.study.reader import ScenarioError
from bimanual.study.scenario import build, load_scenario
from conftest import assert_close

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
MUJOCO = ["plant.type=mujoco"]
AT_REST = ["trajectory.waypoints=[{duration_s = 5.0}]"]  # the box held where it starts
RATE = 200.0  # [Hz] the scenarios' control rate
G = 9.81


def setup_of(name: str = "baxter_box", *overrides):
    extra = AT_REST if name != "planar_paper" else []
    return build(load_scenario(SCENARIOS / f"{name}.toml", MUJOCO + extra + list(overrides)),
                 check_reach=False)


class StaticHold:
    """The full-model controller holding the object at its initial pose (torque cost)."""

    def __init__(self, setup):
        self.ctrl = bimanual.Controller(setup.system, cost=bimanual.CostKind.TORQUE)
        self.pose0, self.zero = setup.reference.sample(0.0)[0], np.zeros(setup.k)

    def __call__(self, state) -> np.ndarray:
        return np.asarray(self.ctrl.step(state.q, state.v, self.pose0, self.zero, self.zero))


def hold(plant, torque, seconds: float) -> list:
    n_sub = round(1.0 / (RATE * plant.step_s))
    return [plant.hold(torque(plant.state()), n_sub) for _ in range(round(seconds * RATE))]


def weight(setup) -> np.ndarray:
    """(3) the object's weight [N], world axes."""
    return setup.system.object.mass * np.asarray(setup.system.gravity, dtype=float)


# --- the sensors in the model ------------------------------------------------------------------
def test_each_wrist_sensor_sits_between_the_wrist_and_the_hand():
    plant = MujocoPlant(setup_of("baxter_box"))
    m = plant.model
    names = [[m.body(b).name for b in S] for S in plant._ft_subtrees]
    for tag, side, S in (("a", "right", names[0]), ("b", "left", names[1])):
        B = m.body(f"{side}_hand_link")
        assert plant.ft_bodies["ab".index(tag)] == B.id
        assert m.body(B.parentid[0]).name == f"{side}_wrist" and m.body_jntnum[B.parentid[0]] == 1
        assert {f"{side}_gripper_base_link", f"{side}_gripper"} <= set(S)  # what touches the box
        assert f"{side}_wrist" not in S
        site = m.site(f"ft_{tag}")
        assert site.bodyid[0] == B.id and np.all(site.pos == 0)  # at the joint to the wrist
    # the planar system: the hand's own body (its last link)
    planar = MujocoPlant(setup_of("planar_paper"))
    hands = [planar.model.site_bodyid[s] for s in planar._hand_sites]
    assert list(planar.ft_bodies) == list(hands)
    # surface grasps: the pads are beyond the sensor
    surface = MujocoPlant(setup_of("baxter_box", "grasp.contact=surface"))
    for i, tag in enumerate("ab"):
        assert surface.model.body(f"pad_{tag}").id in surface._ft_subtrees[i]


def test_the_sensor_body_is_a_setting_and_a_wrong_one_is_named():
    plant = MujocoPlant(setup_of("baxter_box", "sensors.ft_link_a=right_gripper_base_link"))
    assert plant.model.body(plant.ft_bodies[0]).name == "right_gripper_base_link"
    with pytest.raises(bimanual.InvalidArgumentError, match=r"\[sensors\] ft_link_b: expected a "
                       r"body on the path from hand b's body.*got 'right_wrist'"):
        MujocoPlant(setup_of("baxter_box", "sensors.ft_link_b=right_wrist"))


@pytest.mark.parametrize("name", ["baxter_box", "centauro_box", "planar_paper"])
def test_static_hold_compensated_reading_is_the_weld_wrench(name):
    """Two routes to lambda_i on a static hold: the wrist sensor's reading compensated for the
    hand beyond it, and the welds' constraint force on the object (efc_J^T efc_force). The raw
    reading differs from it by the hand's weight, which fixes MuJoCo's sign."""
    setup = setup_of(name)
    plant = MujocoPlant(setup)
    rec = hold(plant, StaticHold(setup), 0.5)[-1]
    lam, ft = rec.lambda_end, rec.extras["ft_ideal"]
    assert ft.shape == (2, setup.k)
    assert_close(ft, lam, 1e-9 * np.max(np.abs(lam)), "compensated reading vs weld wrench")
    force = slice(0, 2) if setup.planar else slice(0, 3)
    w = weight(setup)[:3] if not setup.planar else weight(setup)[:2]
    assert_close(ft[:, force].sum(axis=0), w, 1e-6 * np.linalg.norm(w), "the hands carry it")
    d, m = plant.data, plant.model
    for i in range(2):  # R_s f_s = -lambda_f - m_S g: the wrist holds the hand and the object
        R_s = d.site_xmat[plant._ft_sites[i]].reshape(3, 3)
        f_world = R_s @ plant.ft_readings()[i, :3]
        m_S = float(m.body_subtreemass[plant.ft_bodies[i]])
        lam6 = np.zeros(6)
        lam6[[0, 1, 5] if setup.planar else slice(None)] = lam[i]
        g = np.asarray(setup.system.gravity, dtype=float)
        rows = [0, 1] if setup.planar else [0, 1, 2]
        assert_close(f_world[rows], (-lam6[:3] - m_S * g)[rows], 1e-6, f"raw reading of sensor {i}")
        assert m_S > 0.05 if name != "planar_paper" else m_S == pytest.approx(1.0)


def test_surface_grasp_compensated_reading_is_the_pad_and_weld_wrench():
    """The box held by two pads (baxter_box_friction): the reading is what pad i and, until the
    release at 0.25 s, the temporary weld of hand i apply on the hand."""
    setup = build(load_scenario(SCENARIOS / "baxter_box_friction.toml", AT_REST),
                  check_reach=False)
    log = run(setup, horizon_s=0.4)
    released = np.asarray(log.extras["released"])
    assert released[-1] and not released[0]
    ft = np.asarray(log.extras["ft_ideal"])
    assert_close(ft, log.lambda_end, 1e-8 * np.max(np.abs(log.lambda_end)), "pads + welds")


def test_during_motion_the_inertia_compensation_keeps_the_reading_exact():
    """The box lifted: the hands accelerate, and the compensated reading still is the weld
    wrench: the forces to rounding; the moments to the weld's violation, |m_ft - m_weld| <=
    closure |f| (a soft weld applies its force at each side's own site, which are that far apart:
    the hand takes it at its site, the object at its own)."""
    setup = build(load_scenario(SCENARIOS / "baxter_box.toml", MUJOCO), check_reach=False)
    log = run(setup, horizon_s=1.0)
    ft = np.asarray(log.extras["ft_ideal"])  # (N, 2, 6)
    scale = np.max(np.abs(log.lambda_end))
    assert np.max(np.abs(ft - log.lambda_end)[..., :3]) < 1e-12 * scale
    lever = log.closure_position[:, None] * np.linalg.norm(log.lambda_end[..., :3], axis=2)
    moment = np.max(np.abs(ft - log.lambda_end)[..., 3:], axis=2)  # (N, 2) [N m]
    assert np.all(moment <= lever + 1e-12 * scale), np.max(moment - lever)
    assert np.max(moment) < 1e-6  # [N m] the welds close to < 1e-7 m
    # a fast state (0.5 rad/s at every joint): the hand's weight alone no longer compensates
    plant = MujocoPlant(setup)
    d, m = plant.data, plant.model
    d.qvel[plant._dadr] = 0.5
    mujoco.mj_forward(m, d)
    lam, ft = plant._hand_wrenches(), plant.ft_ideal()
    assert_close(ft[:, :3], lam[:, :3], 1e-12 * np.max(np.abs(lam)), "forces, moving")
    g = np.asarray(setup.system.gravity)
    for i in range(2):
        R_s = d.site_xmat[plant._ft_sites[i]].reshape(3, 3)
        weight_only = -R_s @ plant.ft_readings()[i, :3] - m.body_subtreemass[plant.ft_bodies[i]] * g
        assert np.linalg.norm(weight_only - lam[i, :3]) > 0.05  # [N] the inertia terms' share


# --- the drivers --------------------------------------------------------------------------------
def sensors(k: int = 6, **settings) -> WristSensors:
    return WristSensors(SensorSettings(**{"wrists": "both", **settings}), k, RATE)


def readings(model: WristSensors, n: int, ideal=None, t0: float = 0.0) -> dict:
    """n samples at the control rate; ``ideal(t)`` (2, k) or a ramp of known values."""
    k = model.k
    ideal = ideal or (lambda t: np.array([np.arange(k) + t, -np.arange(k) - 2 * t]))
    out = {}
    for i in range(n):
        t = t0 + i / RATE
        for key, value in {**model.read(t, ideal(t)), "ideal": ideal(t), "t": t}.items():
            out.setdefault(key, []).append(value)
    return {key: np.array(v) for key, v in out.items()}


def test_noise_has_its_std_on_each_axis_and_is_reproducible():
    r = readings(sensors(noise_force=0.5, noise_moment=0.02, seed=3), 20000)
    e = r["ft_measured"] - r["ideal"]  # (n, 2, 6)
    std = e.std(axis=0)
    assert_close(std[:, :3], np.full((2, 3), 0.5), 0.5 * 0.03, "force noise std")
    assert_close(std[:, 3:], np.full((2, 3), 0.02), 0.02 * 0.03, "moment noise std")
    assert_close(e.mean(axis=0), np.zeros((2, 6)), 4 * 0.5 / np.sqrt(20000), "noise mean")
    again = readings(sensors(noise_force=0.5, noise_moment=0.02, seed=3), 100)["ft_measured"]
    assert np.array_equal(again, r["ft_measured"][:100])
    other = readings(sensors(noise_force=0.5, noise_moment=0.02, seed=4), 100)["ft_measured"]
    assert not np.allclose(other, again)


def test_bias_and_drift_add_a_constant_and_a_linear_growth():
    r = readings(sensors(bias=[1.0, 2.0, 3.0], drift=0.5, k=3), 50)
    e = r["ft_measured"] - r["ideal"]  # (n, 2, 3)
    expect = np.array([1.0, 2.0, 3.0]) + 0.5 * r["t"][:, None, None]
    assert_close(e, np.broadcast_to(expect, e.shape), 1e-12, "bias + drift t")


def test_latency_shifts_by_whole_control_periods():
    for latency, periods in ((0.0, 0), (0.015, 3), (0.0124, 2)):  # rounded to control periods
        r = readings(sensors(latency_s=latency), 30)
        y = r["ft_measured"]
        assert np.all(np.isnan(y[:periods])) and np.all(r["ft_dropped"][:periods])
        assert_close(y[periods:], r["ideal"][:len(y) - periods], 1e-12, f"delayed {periods}")
        assert not np.any(r["ft_dropped"][periods:])


def test_saturation_clips_and_flags():
    ramp = lambda t: np.array([[10.0 * t, 0, 0, 0, 0, -2.0 * t], [0.0] * 6])  # noqa: E731
    r = readings(sensors(range_force=3.0, range_moment=0.4), 100, ramp)
    y, t = r["ft_measured"], r["t"]
    assert_close(y[:, 0, 0], np.minimum(10.0 * t, 3.0), 1e-12, "clipped force")
    assert_close(y[:, 0, 5], np.maximum(-2.0 * t, -0.4), 1e-12, "clipped moment")
    assert np.array_equal(r["ft_saturated"][:, 0], (10.0 * t > 3.0) | (2.0 * t > 0.4))
    assert not np.any(r["ft_saturated"][:, 1])


def test_dropout_gives_nan_and_a_flag():
    r = readings(sensors(dropout_probability=0.2, seed=1), 20000)
    lost = r["ft_dropped"]  # (n, 2)
    assert np.array_equal(np.isnan(r["ft_measured"]).all(axis=2), lost)
    assert not np.any(np.isnan(r["ft_measured"][~lost]))
    assert abs(lost.mean() - 0.2) < 4 * np.sqrt(0.2 * 0.8 / lost.size)
    r = readings(sensors(dropout_start_s=0.1, dropout_end_s=0.2), 60)
    inside = (r["t"] >= 0.1 - 1e-12) & (r["t"] < 0.2 - 1e-12)
    assert np.array_equal(r["ft_dropped"], np.stack([inside, inside], axis=1))


def test_a_wrist_without_a_sensor_is_nan_and_not_flagged():
    r = readings(sensors(wrists="b"), 5)
    assert np.all(np.isnan(r["ft_measured"][:, 0])) and not np.any(r["ft_dropped"][:, 0])
    assert_close(r["ft_measured"][:, 1], r["ideal"][:, 1], 0.0, "sensor b")


@pytest.mark.parametrize("kind", ["bias_jump", "drift", "dropout", "saturation", "stuck"])
def test_the_fault_starts_at_its_time_on_its_sensor(kind):
    t_f = 0.1
    size = {"bias_jump": [5.0], "drift": [2.0], "saturation": [0.5]}.get(kind, ())
    r = readings(sensors(fault_kind=kind, fault_sensor="b", fault_time_s=t_f, fault_size=size), 60)
    t, y, ideal = r["t"], r["ft_measured"], r["ideal"]
    after = t >= t_f - 1e-12
    assert np.array_equal(r["ft_fault_active"], after)
    assert_close(y[:, 0], ideal[:, 0], 0.0, "the other sensor")
    assert_close(y[~after, 1], ideal[~after, 1], 0.0, "before the fault")
    b = y[after, 1]
    if kind == "bias_jump":
        assert_close(b - ideal[after, 1], np.full_like(b, 5.0), 1e-12, "jump")
    elif kind == "drift":
        assert_close(b - ideal[after, 1], np.broadcast_to(2.0 * (t[after] - t_f)[:, None], b.shape),
                     1e-12, "drift from the fault's time")
    elif kind == "dropout":
        assert np.all(np.isnan(b)) and np.all(r["ft_dropped"][after, 1])
    elif kind == "saturation":
        assert_close(b, np.clip(ideal[after, 1], -0.5, 0.5), 0.0, "the range dropped")
        assert np.all(r["ft_saturated"][after, 1])
    else:
        last = y[~after, 1][-1]
        assert_close(b, np.broadcast_to(last, b.shape), 0.0, "stuck at the last sample")


def test_encoders_quantise_and_add_noise():
    res = 2 * np.pi / 2 ** 14  # a 14-bit encoder [rad / count]
    q = np.linspace(-1.0, 1.0, 1001)
    y = Encoders(SensorSettings(encoder_resolution=res)).read(q)
    assert_close(y / res, np.round(y / res), 1e-9, "whole counts")
    assert np.max(np.abs(y - q)) <= 0.5 * res * (1 + 1e-12)
    ramp = np.linspace(0.0, 10 * res, 1001)  # ten counts: eleven readings one count apart
    steps = np.diff(np.unique(Encoders(SensorSettings(encoder_resolution=res)).read(ramp)))
    assert len(steps) == 10
    assert_close(steps, np.full(10, res), 1e-15, "one count per step")
    enc = Encoders(SensorSettings(encoder_noise=1e-3, seed=5))
    e = np.array([enc.read(q) - q for _ in range(20)])
    assert abs(e.std() - 1e-3) < 0.03e-3
    assert np.array_equal(Encoders(SensorSettings()).read(q), q)  # the ideal encoder


def test_the_run_logs_readings_beside_the_truth():
    setup = setup_of("baxter_box", "sensors.wrists=both", "sensors.noise_force=0.1",
                     "sensors.encoder_resolution=1e-4", "sensors.latency_s=0.01")
    log = run(setup, horizon_s=0.1)
    ex, n = log.extras, len(log.t)
    assert np.asarray(ex["ft_measured"]).shape == (n, 2, 6)
    assert np.asarray(ex["ft_ideal"]).shape == (n, 2, 6)
    assert np.asarray(ex["ft_dropped"]).shape == np.asarray(ex["ft_saturated"]).shape == (n, 2)
    assert np.asarray(ex["q_measured"]).shape == log.q.shape
    assert np.max(np.abs(np.asarray(ex["q_measured"]) - log.q)) <= 0.5e-4 * (1 + 1e-9)
    y = np.asarray(ex["ft_measured"])
    assert np.all(np.isnan(y[:2])) and not np.any(np.isnan(y[2:]))
    e = y[2:] - np.asarray(ex["ft_ideal"])[:-2]  # two periods of latency
    assert 0.03 < np.std(e[..., :3]) < 0.3 and np.max(np.abs(e[..., 3:])) == 0.0
    # the Pinocchio plant: an ideal sensor at the grasp point reads lambda_end
    plog = run(replace(setup, plant=replace(setup.plant, type="pinocchio")), horizon_s=0.05)
    assert_close(np.asarray(plog.extras["ft_ideal"]), plog.lambda_end, 0.0, "ideal = lambda_end")
    # sensors off (the default): no readings in the log
    assert "ft_measured" not in run(setup_of("baxter_box"), horizon_s=0.02).extras


# --- the plant's imperfections ------------------------------------------------------------------
def test_joint_friction_reaches_the_model_and_changes_the_motion():
    setup = setup_of("baxter_box", "plant.joint_friction_coulomb=0.8",
                     "plant.joint_friction_viscous=0.3")
    plant, ideal = MujocoPlant(setup), MujocoPlant(setup_of("baxter_box"))
    assert_close(plant.model.dof_frictionloss[plant._dadr], np.full(14, 0.8), 0.0, "Coulomb")
    assert_close(plant.model.dof_damping[plant._dadr], np.full(14, 0.3), 0.0, "viscous")
    assert np.all(ideal.model.dof_frictionloss == 0) and np.all(ideal.model.dof_damping == 0)
    # the same torques (the ideal plant's static hold) on both: the friction resists the motion
    torque = StaticHold(setup)
    tau = torque(ideal.state()) + 3.0  # a torque that moves the arms
    n = round(1.0 / (RATE * plant.step_s))
    for _ in range(20):
        plant.hold(tau, n), ideal.hold(tau, n)
    moved, moved_ideal = (np.linalg.norm(p.state().q - setup.q0) for p in (plant, ideal))
    assert moved < 0.9 * moved_ideal, (moved, moved_ideal)


def test_the_torque_reaches_the_joints_late_by_the_delay():
    setup = setup_of("baxter_box", "plant.torque_delay_s=0.0015")  # 3 plant steps of 0.5 ms
    plant = MujocoPlant(setup)
    tau1, tau2 = np.full(14, 1.0), np.full(14, 2.0)
    plant.hold(tau1, 10)
    applied = []
    for _ in range(5):
        plant.hold(tau2, 1)
        applied.append(plant.data.ctrl[plant._act[0]])
    assert applied == [1.0, 1.0, 1.0, 2.0, 2.0]
    plant.reset(setup.q0)
    plant.hold(tau2, 1)  # before the first command has arrived, the first command acts
    assert plant.data.ctrl[plant._act[0]] == 2.0


def test_torque_noise_is_drawn_once_per_period():
    setup = setup_of("baxter_box", "plant.torque_noise=0.2", "plant.seed=7")
    plant = MujocoPlant(setup)
    tau = np.zeros(14)

    def applied(periods: int, steps: int) -> np.ndarray:  # (periods, steps, 14)
        out = np.empty((periods, steps, 14))
        for i in range(periods):
            for j in range(steps):  # one hold per period; the plant steps of it one by one
                if j == 0:
                    plant.hold(tau, 1)
                    noise = plant.data.ctrl[plant._act].copy()
                out[i, j] = noise
        return out

    noise = applied(500, 1)[:, 0]  # (500, 14)
    assert abs(noise.std() - 0.2) < 4 * 0.2 / np.sqrt(2 * noise.size)
    plant.reset(setup.q0)  # the reset seeds it again: reproducible
    assert np.array_equal(applied(20, 1)[:, 0], noise[:20])
    plant.reset(setup.q0)
    n_sub = 10
    for i in range(5):  # within a hold every plant step gets the same draw
        plant.hold(tau, n_sub)
        assert np.array_equal(plant.data.ctrl[plant._act], noise[i])


def test_the_push_adds_its_force_to_what_the_hands_carry():
    """Newton for the object: sum_i lambda_i = m g + F_push - m a_o at any instant (exact), and
    m g + F_push once the controller holds it still again."""
    F = np.array([0.0, 4.0, 6.0])
    setup = setup_of("baxter_box", "plant.push_time_s=0.1", "plant.push_duration_s=2.0",
                     f"plant.push_force={F.tolist()}")
    plant = MujocoPlant(setup)
    records = hold(plant, StaticHold(setup), 1.0)  # records[i] ends at (i + 1) / RATE
    assert_close(records[19].extras["push_force"], F, 0.0, "push at 0.1 s")
    assert_close(records[18].extras["push_force"], np.zeros(3), 0.0, "before")
    rec = records[-1]
    a_o = plant.data.qacc[plant._od:plant._od + 3]
    m = setup.system.object.mass
    net = rec.lambda_end[:, :3].sum(axis=0)
    assert_close(net, weight(setup) + F - m * a_o, 1e-6 * np.linalg.norm(weight(setup)), "Newton")
    assert_close(net, weight(setup) + F, 0.01 * np.linalg.norm(F), "quasi-static")
    # a half sine: F sin(pi s / duration)
    half = MujocoPlant(setup_of("baxter_box", "plant.push_time_s=0.1", "plant.push_duration_s=0.2",
                                f"plant.push_force={F.tolist()}", "plant.push_profile=half_sine"))
    assert_close(half.push_force(0.15), F * np.sin(np.pi * 0.25), 1e-15, "half sine")
    assert_close(half.push_force(0.31), np.zeros(3), 0.0, "after")


def test_the_mass_change_adds_its_weight_and_moves_the_com():
    dm, r = 0.5, np.array([0.05, -0.1, 0.02])
    setup = setup_of("baxter_box", "plant.mass_change_time_s=0.1", f"plant.mass_change_kg={dm}",
                     f"plant.mass_change_offset={r.tolist()}")
    plant = MujocoPlant(setup)
    records = hold(plant, StaticHold(setup), 1.5)
    m0 = setup.system.object.mass
    assert records[18].extras["object_mass"] == m0 and records[-1].extras["object_mass"] == m0 + dm
    # the body's inertial against Pinocchio's sum of two inertias
    total = pin.Inertia(m0, np.zeros(3), np.asarray(setup.system.object.inertia)) + \
        pin.Inertia(dm, r, np.zeros((3, 3)))
    md, ob = plant.model, plant._obody
    assert_close(md.body_ipos[ob], total.lever, 1e-14, "new CoM")
    R = rotation_from_wxyz(md.body_iquat[ob])
    assert_close(R @ np.diag(md.body_inertia[ob]) @ R.T, total.inertia, 1e-14, "new inertia")
    # Newton for the new body: sum_i lambda_i = (m + dm) (g - a_c), a_c its CoM's acceleration
    d, g = plant.data, np.asarray(setup.system.gravity)
    R_o = d.xmat[ob].reshape(3, 3)
    w, alpha = R_o @ d.qvel[plant._od + 3:plant._od + 6], R_o @ d.qacc[plant._od + 3:plant._od + 6]
    c = d.xipos[ob] - d.xpos[ob]
    a_c = d.qacc[plant._od:plant._od + 3] + np.cross(alpha, c) + np.cross(w, np.cross(w, c))
    net = records[-1].lambda_end[:, :3].sum(axis=0)
    assert_close(net, (m0 + dm) * (g - a_c), 1e-6 * (m0 + dm) * G, "Newton with the new mass")
    assert_close(net, (m0 + dm) * g, 0.01 * dm * G, "the hands carry the new weight")
    assert_close(net - records[15].lambda_end[:, :3].sum(axis=0), dm * g, 0.01 * dm * G, "dm g")
    plant.reset(setup.q0)  # the reset brings the object's mass back
    assert plant.model.body_mass[ob] == m0 and np.all(plant.model.body_ipos[ob] == 0)


# --- settings ------------------------------------------------------------------------------------
def test_defaults_are_the_ideal_plant_and_no_sensors():
    assert PlantSettings().imperfections() == [] and not SensorSettings().enabled
    s = load_scenario(SCENARIOS / "baxter_box.toml", MUJOCO + [
        "plant.push_time_s=0.5", "plant.mass_change_time_s=1.0", "plant.mass_change_kg=0.2",
        "sensors.wrists=a", "sensors.fault_kind=bias_jump", "sensors.fault_time_s=0.3",
        "sensors.fault_size=2.0",
        # --set switches each event off again
        "plant.push_time_s=inf", "plant.mass_change_time_s=inf", "sensors.fault_kind=none",
        "sensors.fault_size=[]"])
    assert s.plant.imperfections() == [] and s.sensors.fault_kind == "none"


@pytest.mark.parametrize("overrides, key, message", [
    (["sensors.latency_s=-0.1"], r"\[sensors\] latency_s", "expected a number in"),
    (["sensors.wrists=left"], r"\[sensors\] wrists", "expected one of"),
    (["sensors.bias=[1.0, 2.0]"], r"\[sensors\] bias", "expected one number or k = 6"),
    (["sensors.dropout_probability=1.5"], r"\[sensors\] dropout_probability", "in \\[0, 1\\]"),
    (["sensors.dropout_start_s=0.5", "sensors.dropout_end_s=0.2"], r"\[sensors\] dropout_end_s",
     "expected at least dropout_start_s"),
    (["sensors.wrists=a", "sensors.fault_kind=stuck", "sensors.fault_sensor=b",
      "sensors.fault_time_s=1.0"], r"\[sensors\] fault_sensor", "expected a wrist with a sensor"),
    (["sensors.wrists=a", "sensors.fault_kind=bias_jump"], r"\[sensors\] fault_size", "missing"),
    (["plant.type=pinocchio", "plant.torque_noise=0.1"], r"\[plant\] torque_noise",
     "no effect with \\[plant\\] type = 'pinocchio'"),
    (["plant.joint_friction_viscous=[1.0, 2.0]"], r"\[plant\] joint_friction_viscous",
     "expected one number or 14"),
    (["plant.mass_change_time_s=1.0", "plant.mass_change_kg=-3.0"], r"\[plant\] mass_change_kg",
     "expected more than -2 kg"),
    (["plant.push_force=[1.0, 2.0]"], r"\[plant\] push_force", "expected a list of 3"),
    (["plant.torque_delay_s=5.0"], r"\[plant\] torque_delay_s", "expected a number in"),
])
def test_bad_settings_name_their_key(overrides, key, message):
    extra = [] if any(o.startswith("plant.type") for o in overrides) else MUJOCO
    with pytest.raises(ScenarioError, match=f"{key}: .*{message}"):
        build(load_scenario(SCENARIOS / "baxter_box.toml", extra + overrides), check_reach=False)


def test_the_pinocchio_plant_refuses_an_imperfection():
    from bimanual.sim.pinocchio_plant import PinocchioPlant

    setup = setup_of("planar_paper")
    with pytest.raises(bimanual.InvalidArgumentError, match="joint_friction_coulomb: the Pinoc"):
        PinocchioPlant(setup.system, replace(setup.plant, type="pinocchio",
                                             joint_friction_coulomb=(0.5,)))


def test_the_cli_exits_with_status_2_naming_the_key(tmp_path):
    cmd = [sys.executable, "-m", "bimanual", "simulate", str(SCENARIOS / "planar_paper.toml"),
           "--short", "--out", str(tmp_path), "--set", "sensors.noise_force=-1.0"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert "[sensors] noise_force: expected a number >= 0, got -1" in out.stderr
    assert "[sensors]" in subprocess.run(cmd[:4] + ["--help"], capture_output=True, text=True,
                                         timeout=120).stdout
