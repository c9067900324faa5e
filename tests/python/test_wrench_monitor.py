"""Wrench fusion and the residual monitor (issue 12) through the binding: the chi-square functions
against scipy, the Kalman filter's bias removal and bandwidth, and the monitor's decisions on
constructed data whose object regressor is Pinocchio's own (pin.bodyRegressor), so the monitor's
sign and parameter conventions are checked against an independent code."""

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.stats import chi2

import bimanual
from conftest import assert_close

DT = 1e-3  # [s] control period
G = 9.81  # [m/s^2]


# --- chi-square ------------------------------------------------------------------------------------


def test_chi_square_tabulated():
    assert_close(bimanual.chi_square_quantile(1, 0.95), 3.841458820694124, 1e-12, "chi2_1(0.95)")
    assert_close(bimanual.chi_square_quantile(6, 0.999), 22.45774448, 1e-8, "chi2_6(0.999)")
    assert_close(bimanual.chi_square_quantile(12, 0.99), 26.21696731, 1e-8, "chi2_12(0.99)")


@pytest.mark.parametrize("dof", [1, 2, 3, 4, 5, 6, 7, 10, 12, 25, 100, 1000])
def test_chi_square_against_scipy(dof):
    for p in [1e-12, 1e-6, 0.01, 0.2, 0.5, 0.8, 0.95, 0.999999]:
        x = bimanual.chi_square_quantile(dof, p)
        assert_close(x, chi2.ppf(p, dof), 0.0, f"quantile dof {dof} p {p}", rtol=1e-11)
        assert_close(bimanual.chi_square_cdf(dof, x), chi2.cdf(x, dof), 0.0, "cdf", rtol=1e-12)
    for q in [1e-15, 1e-9, 1e-7, 1e-3]:
        x = bimanual.chi_square_upper_quantile(dof, q)
        assert_close(x, chi2.isf(q, dof), 0.0, f"upper quantile dof {dof} q {q}", rtol=1e-11)
        assert_close(bimanual.chi_square_survival(dof, x), q, 0.0, "survival", rtol=1e-10)


def test_chi_square_bad_arguments():
    with pytest.raises(bimanual.InvalidArgumentError, match=r"dof: expected an integer in \[1, 1000000\]"):
        bimanual.chi_square_quantile(0, 0.5)
    with pytest.raises(bimanual.ArgumentTypeError, match=r"dof: expected an integer"):
        bimanual.chi_square_quantile(2.5, 0.5)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"p: expected a probability in \(0, 1\), got 1.5"):
        bimanual.chi_square_quantile(3, 1.5)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"p: expected a probability"):
        bimanual.chi_square_quantile(3, float("nan"))
    with pytest.raises(bimanual.ArgumentTypeError, match=r"p: expected a real number, got 'x'"):
        bimanual.chi_square_quantile(3, "x")
    with pytest.raises(bimanual.InvalidArgumentError, match=r"x: expected a number >= 0"):
        bimanual.chi_square_cdf(3, -1.0)


# --- fusion ----------------------------------------------------------------------------------------


def axes(k, f, m):
    """Per-axis values of the stacked (2k) wrenches: force axes f, moment axes m."""
    one = [f, f, f, m, m, m] if k == 6 else [f, f, m]
    return np.array(one * 2)


def test_fusion_removes_model_bias_and_beats_both():
    rng = np.random.default_rng(3)
    k, sf, sm = 3, 0.5, 0.05
    fusion = bimanual.WrenchFusion(k, force_noise=sf, moment_noise=sm, q_abs=(0.02, 0.002), q_rel=0.05)
    steps = 6000
    truth = np.tile(np.array([2.0, -9.8, 0.1, -2.0, -9.8, -0.1]), (steps, 1))  # (steps, 2k)
    truth[2000:, :2] += [3.0, -1.0]  # a step in hand a's force
    bias = np.array([0.0, -1.5, 0.05, 0.0, -1.5, -0.05])  # a model with the wrong mass
    y = truth + rng.normal(size=truth.shape) * axes(k, sf, sm)
    fusion.reset(truth[0] + bias, 4.0)
    errors = []
    for t in range(steps):
        fusion.predict(truth[t] + bias)
        fusion.update(y[t], (True, True))
        errors.append(fusion.state - truth[t])
    errors = np.array(errors[1000:])
    assert np.all(np.abs(errors.mean(axis=0)) < 0.1 * np.abs(bias) + 0.05 * axes(k, sf, sm))
    rms = np.sqrt((errors[:, 1] ** 2).mean())
    assert rms < 0.5 * sf, "fused error below the sensor's"
    assert rms < 0.5 * abs(bias[1]), "fused error below the model's"
    # The steady state the filter's own bandwidth predicts: for a truth that follows the model's
    # increments exactly, the error is the sensor noise through the low-pass K / (1 - (1 - K)
    # z^-1), variance K r / (2 - K); P_post = K r also carries the random walk the filter assumes.
    b = fusion.bandwidth(True)
    K = b["gain"]
    assert_close(rms, math.sqrt(K * sf**2 / (2 - K)), 0.0, "rms vs the low-pass", rtol=0.1)
    assert rms < math.sqrt(b["posterior_variance"])
    assert_close(b["gain"], math.sqrt(0.02**2 / sf**2), 0.0, "K ~ sqrt(q / r)", rtol=0.03)


def test_fusion_nees_consistent_on_its_own_model():
    """Data drawn with the filter's own Q and R: the NEES summed over independent runs and over
    time samples 20 steps apart (several filter time constants) lies within the two-sided 95 %
    chi-square bounds."""
    rng = np.random.default_rng(0)
    k, n, runs, steps = 3, 6, 30, 200
    sf, sm, qf, qm = 0.3, 0.03, 0.05, 0.005
    r_std, q_std = axes(k, sf, sm), axes(k, qf, qm)
    nees, count = 0.0, 0
    for _ in range(runs):
        fusion = bimanual.WrenchFusion(k, force_noise=sf, moment_noise=sm, q_abs=(qf, qm), q_rel=0.0)
        x = rng.normal(size=n)
        fusion.reset(np.zeros(n), np.eye(n))
        for t in range(steps):
            lambda_hat = np.sin(0.02 * t + np.arange(n))
            if t > 0:
                x = x + lambda_hat - previous + rng.normal(size=n) * q_std
            previous = lambda_hat
            fusion.predict(lambda_hat)
            fusion.update(x + rng.normal(size=n) * r_std)
            if t >= 100 and t % 20 == 0:
                nees += fusion.nees(x)
                count += 1
    assert chi2.ppf(0.025, count * n) < nees < chi2.ppf(0.975, count * n)


def test_fusion_bandwidth_formula():
    b = bimanual.fusion_bandwidth(1e-4, 0.25, 1e-3)
    P = b["prior_variance"]
    assert_close(P * P - 1e-4 * P - 1e-4 * 0.25, 0.0, 1e-18, "Riccati residual")
    K, a = b["gain"], 1.0 - b["gain"]
    w = 2 * math.pi * b["cutoff_hz"] * 1e-3
    gain = abs(K / (1 - a * np.exp(-1j * w)))
    assert_close(gain, 1 / math.sqrt(2), 1e-12, "|H| at the cutoff")


def test_fusion_coasts_without_sensors():
    fusion = bimanual.WrenchFusion(3, force_noise=0.5, moment_noise=0.05, q_abs=0.01)
    fusion.reset(np.zeros(6), np.eye(6))
    fusion.predict(np.ones(6))
    P = fusion.covariance
    fusion.predict(2 * np.ones(6))
    fusion.update(np.full(6, np.nan), (False, False))
    assert_close(fusion.state, np.ones(6), 1e-15, "x follows the model")
    assert_close(fusion.covariance, P + fusion.process_noise, 1e-15, "P grows by Q")
    assert fusion.nis == 0.0 and fusion.innovation_dof == 0


def test_fusion_bad_arguments():
    with pytest.raises(bimanual.InvalidArgumentError, match=r"k: expected 3 \(planar\) or 6 \(spatial\), got 4"):
        bimanual.WrenchFusion(4, force_noise=1, moment_noise=1, q_abs=0.1)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"moment_noise: expected a finite positive number, got -1"):
        bimanual.WrenchFusion(6, force_noise=1, moment_noise=-1, q_abs=0.1)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"q_abs: expected a vector of size 2"):
        bimanual.WrenchFusion(6, force_noise=1, moment_noise=1, q_abs=[0.1, 0.1, 0.1])
    fusion = bimanual.WrenchFusion(6, force_noise=1, moment_noise=1, q_abs=0.1)
    with pytest.raises(bimanual.CallOrderError, match="before reset"):
        fusion.predict(np.zeros(12))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"P0: expected a positive definite"):
        fusion.reset(np.zeros(12), -np.eye(12))
    fusion.reset(np.zeros(12), np.eye(12))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"lambda_hat: expected a vector of size 12"):
        fusion.predict(np.zeros(6))
    y = np.zeros(12)
    y[3] = np.nan
    with pytest.raises(bimanual.InvalidArgumentError, match=r"y: expected finite values.* at index 3"):
        fusion.update(y, (True, True))
    with pytest.raises(bimanual.ArgumentTypeError, match=r"valid: expected a pair of bools"):
        fusion.update(np.zeros(12), (1, 0))


# --- monitor ---------------------------------------------------------------------------------------


def box_parameters(mass, com):
    """(10) Pinocchio's dynamic parameters of a box of `mass` [kg] with CoM `com` [m]."""
    return pin.Inertia(mass, np.asarray(com, float), np.diag([0.02, 0.03, 0.04])).toDynamicParameters()


class Data:
    """Constructed data at 1 kHz: true grasp wrenches through the caller's first-order filter
    (coefficient g per step) into y_filtered and lambda_j; the object's w = Y pi - w_ext + noise,
    Y = pin.bodyRegressor at a static hold (gravity as an upward acceleration)."""

    def __init__(self, k=6, g=0.1, seed=5):
        self.k, self.g = k, g
        self.rng = np.random.default_rng(seed)
        self.sy, self.sj = axes(k, 1.0, 0.1), axes(k, 1.0, 0.1)  # raw noise std [N], [N m]
        self.sw = np.array([0.5, 0.5, 0.5, 0.05, 0.05, 0.05])  # noise of w
        c = g / (2 - g)  # stationary variance of filtered white noise / raw variance
        self.Sigma_y = np.diag(c * self.sy**2)
        self.Sigma_j = np.diag(c * self.sj**2)
        self.Sigma_w = np.diag(self.sw**2)
        self.pi = box_parameters(2.0, [0.02, 0.01, -0.03])
        self.Y = pin.bodyRegressor(pin.Motion.Zero(), pin.Motion(np.array([0, 0, G]), np.zeros(3)))
        self.yf = self.jf = None

    def lam(self, t):
        n = 2 * self.k
        return 10 * np.sin(0.7 * t + np.arange(n)) + 10 * (np.arange(n) % 3 == 2)

    def sample(self, t, bias=0.0, extra=0.0, w_ext=np.zeros(6), pi=None, missing=(False, False)):
        lam = self.lam(t) + extra
        y = lam + bias + self.rng.normal(size=lam.shape) * self.sy
        j = lam + self.rng.normal(size=lam.shape) * self.sj
        if self.yf is None:
            self.yf, self.jf = lam.copy(), lam.copy()
        self.yf = self.yf + self.g * (y - self.yf)
        self.jf = self.jf + self.g * (j - self.jf)
        w = self.Y @ (self.pi if pi is None else pi) - w_ext + self.rng.normal(size=6) * self.sw
        y = y.copy()
        for i in (0, 1):
            if missing[i]:
                y[i * self.k : (i + 1) * self.k] = np.nan
        return dict(t=t, y=y, y_filtered=self.yf, Sigma_y=self.Sigma_y, lambda_j=self.jf,
                    Sigma_j=self.Sigma_j, missing=missing, Y=self.Y, w=w, Sigma_w=self.Sigma_w)


def test_monitor_no_false_alarm_and_rate_matches_alpha():
    data = Data()
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi)
    for t in range(20000):  # 20 s fault-free
        state = monitor.update(**data.sample(t * DT))
    assert state["event_count"] == 0, state
    assert not state["sensors"][0]["faulty"] and state["sensors"][0]["detected_time"] is None
    assert state["object"]["kind"] == "none"
    assert_close(state["threshold_sensor"], chi2.isf(1e-7, 6), 0.0, "threshold", rtol=1e-12)
    # With alpha = 1e-2 and white residuals, the fraction over the threshold is alpha.
    data = Data(g=1.0, seed=8)
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi, alpha=1e-2, persistence=1000000)
    N, over = 20000, np.zeros(3)
    for t in range(N):
        s = monitor.update(**data.sample(t * DT))
        over += [s["d_a"] > s["threshold_sensor"], s["d_b"] > s["threshold_sensor"],
                 s["d_o"] > s["threshold_object"]]
    assert np.all(np.abs(over - 1e-2 * N) < 5 * math.sqrt(N * 1e-2))


def test_monitor_bias_on_b_is_isolated():
    data = Data()
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi)
    sigma_e = math.sqrt(data.Sigma_y[6, 6] + data.Sigma_j[6, 6])
    bias = np.zeros(12)
    for t in range(3000):
        if t >= 1500:
            bias[6] = 10 * sigma_e  # hand b's force x
        inputs = data.sample(t * DT, bias=bias)
        if not monitor.state["sensors"][1]["faulty"]:
            inputs["w"][0] -= bias[6]  # w from the sensors, b included until it is flagged
        state = monitor.update(**inputs)
    b = state["sensors"][1]
    assert b["faulty"] and b["kind"] == "offset"
    assert 1.5 <= b["detected_time"] <= 1.55
    assert not state["sensors"][0]["faulty"]
    assert state["object"]["kind"] == "none"  # never declared or withdrawn


def test_monitor_external_push():
    data = Data()
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi)
    f = np.array([-12.0, 9.0, 0.0])  # 15 N horizontal, world = reference axes
    first = None
    for t in range(2000):
        push = 1000 <= t < 1200
        w_ext = np.concatenate([f, np.cross([0.0, 0.1, 0.0], f)]) if push else np.zeros(6)
        extra = np.concatenate([f / 2, np.zeros(3), f / 2, np.zeros(3)]) if push else 0.0
        state = monitor.update(**data.sample(t * DT, extra=extra, w_ext=w_ext))
        if state["object"]["active"] and first is None:
            first = state["object"]
    o = state["object"]
    assert o["kind"] == "external_wrench" and not o["active"]
    assert abs(o["start_time"] - 1.0) < 1e-9 and o["detected_time"] - 1.0 <= 0.05
    assert abs(o["end_time"] - 1.2) <= 2e-3
    assert_close(first["force"], f, 4 * 0.5, "force estimate within noise")
    assert np.degrees(np.arccos(first["direction"] @ f / 15.0)) < 8.0
    assert state["event_count"] == 1
    assert not state["sensors"][0]["faulty"] and not state["sensors"][1]["faulty"]


@pytest.mark.parametrize("dm", [0.4, -0.4])
def test_monitor_mass_added_or_removed_is_absorbed(dm):
    data = Data()
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi)
    p = np.array([0.08, -0.06, 0.05])
    added = pin.Inertia(abs(dm), p, np.zeros((3, 3))).toDynamicParameters()
    pi_new = data.pi + np.sign(dm) * added  # a point mass set down at p, or taken away from p
    for t in range(2000):
        state = monitor.update(**data.sample(t * DT, pi=pi_new if t >= 800 else None))
    o = state["object"]
    assert o["kind"] == "object_change" and not o["active"] and not o["withdrawn"]
    assert o["detected_time"] - 0.8 <= 0.05
    assert abs(o["dm"] - dm) < 4 * o["dm_std"], o
    assert_close(o["point"][:2], p[:2], 0.05, "where the mass sits (horizontal)")
    assert state["event_count"] == 1
    assert state["d_o"] < state["threshold_object"]
    assert_close(monitor.parameters[0], data.pi[0] + dm, 4 * o["dm_std"], "absorbed mass")
    assert_close(monitor.object_residual[2], 0.0, 4 * 0.5, "residual back to noise")


def test_monitor_dropout_and_saturation():
    data = Data()
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi, force_range=60.0, dropout_samples=2)
    for t in range(1500):
        missing = (600 <= t < 610, False)
        extra = np.zeros(12)
        if t >= 1000:
            extra[8] = 80.0  # hand b's z force beyond the range
        inputs = data.sample(t * DT, extra=extra, missing=missing)
        state = monitor.update(**inputs)
    a, b = state["sensors"]
    assert a["faulty"] and a["kind"] == "dropout" and abs(a["detected_time"] - 0.601) < 1e-9
    assert b["faulty"] and b["kind"] == "saturation" and b["detected_time"] - 1.0 <= 0.05


def test_monitor_bad_arguments():
    pi = box_parameters(1.0, [0, 0, 0])
    with pytest.raises(bimanual.InvalidArgumentError, match=r"alpha: expected a probability in \(0, 1\), got 0"):
        bimanual.WrenchMonitor(6, DT, pi=pi, alpha=0.0)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"pi: expected 10 inertial parameters, got None"):
        bimanual.WrenchMonitor(6, DT, pi=None)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"Sigma_pi: expected"):
        bimanual.WrenchMonitor(6, DT, pi=pi, Sigma_pi=np.eye(3))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"period: expected a finite positive number"):
        bimanual.WrenchMonitor(6, -1.0, pi=pi)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"isolation_window: expected a finite number >= 0"):
        bimanual.WrenchMonitor(6, DT, pi=pi, isolation_window=-1.0)
    monitor = bimanual.WrenchMonitor(6, DT, pi=pi)
    good = dict(t=0.0, y=np.zeros(12), y_filtered=np.zeros(12), Sigma_y=np.eye(12),
                lambda_j=np.zeros(12), Sigma_j=np.eye(12))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"y_filtered: expected a vector of size 12"):
        monitor.update(**{**good, "y_filtered": np.zeros(6)})
    with pytest.raises(bimanual.InvalidArgumentError, match=r"Sigma_j: expected a symmetric matrix"):
        monitor.update(**{**good, "Sigma_j": np.triu(np.ones((12, 12)))})
    with pytest.raises(bimanual.InvalidArgumentError, match=r"w: expected Y, w and Sigma_w together"):
        monitor.update(**good, Y=np.zeros((6, 10)))
    with pytest.raises(bimanual.ArgumentTypeError, match=r"missing: expected a pair of bools"):
        monitor.update(**good, missing="no")
    with pytest.raises(bimanual.InvalidArgumentError, match=r"b_j: expected bounds >= 0"):
        monitor.update(**good, b_j=-np.ones(12))
    state = monitor.update(**{**good, "y": np.full(12, np.nan)}, missing=(True, True))
    assert state["samples"] == 1 and state["sensors"][0]["kind"] == "dropout"
    with pytest.raises(bimanual.InvalidArgumentError, match=r"t: expected a time after"):
        monitor.update(**good)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"sensor: expected an integer in \[0, 1\]"):
        monitor.clear_sensor_fault(2)
    monitor.clear_sensor_fault(0)
    assert not monitor.state["sensors"][0]["faulty"]


def test_monitor_push_while_turning_is_not_a_change_of_the_object():
    """While the object turns, the column of m c_z (along gravity) sees the angular acceleration
    only: without the object-change fit's prior a large delta(m c_z) explained a horizontal push
    as a change of the object. The push must read as an external wrench."""
    data = Data()
    alpha = np.array([0.85, 0.0, 0.2])  # rad/s^2, about the object's axes
    data.Y = pin.bodyRegressor(pin.Motion.Zero(), pin.Motion(np.array([0, 0, G]), alpha))
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi, change_radius=0.5)
    f = np.array([0.0, 10.0, 0.0])
    for t in range(1400):
        push = 1000 <= t < 1200
        w_ext = np.concatenate([f, np.zeros(3)]) if push else np.zeros(6)
        state = monitor.update(**data.sample(t * DT, w_ext=w_ext))
    o = state["object"]
    assert o["kind"] == "external_wrench" and state["event_count"] == 1
    # without the prior (a radius of a kilometre) the same data read as a change of the object
    data = Data()
    data.Y = pin.bodyRegressor(pin.Motion.Zero(), pin.Motion(np.array([0, 0, G]), alpha))
    monitor = bimanual.WrenchMonitor(6, DT, pi=data.pi, change_radius=1e3)
    for t in range(1100):
        w_ext = np.concatenate([f, np.zeros(3)]) if t >= 1000 else np.zeros(6)
        state = monitor.update(**data.sample(t * DT, w_ext=w_ext))
    assert state["object"]["kind"] == "object_change"


def test_fusion_axis_noise():
    fusion = bimanual.WrenchFusion(6, force_noise=1.0, moment_noise=0.1, q_abs=0.1)
    q, r = np.linspace(0.01, 0.12, 12), np.linspace(0.1, 1.2, 12)
    fusion.set_axis_noise(q, r)
    fusion.reset(np.zeros(12), np.diag(r**2))
    fusion.predict(np.zeros(12))
    assert_close(np.diag(fusion.process_noise), q**2, 1e-15, "per-axis Q")
    P_prior = r**2 + q**2
    fusion.update(np.ones(12), (True, True))
    assert_close(fusion.state, P_prior / (P_prior + r**2), 1e-12, "per-axis gain")
    with pytest.raises(bimanual.InvalidArgumentError, match=r"q_abs: expected finite numbers > 0"):
        fusion.set_axis_noise(np.zeros(12), r)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"sensor_noise: expected 12"):
        fusion.set_axis_noise(q, r[:6])
