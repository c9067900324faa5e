"""Joint-side estimators through the binding: the momentum observer against a plant simulated here
with Pinocchio's ABA under a constant wrench at the grasp frames, the first-order filter, the
encoder Kalman filter; and their argument errors. The C++ suite (test_joint_estimation.cpp) holds
the longer runs (Baxter, order of convergence, Monte Carlo of the Riccati covariance)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import PLANAR_ROWS, assert_close

import bimanual


# --- the plant: the arms alone under tau, damping and a constant wrench at the hands --------------


class Plant:
    """M a + C v + g + D v = S^T tau + J_a^T lambda_a + J_b^T lambda_b by pin.aba with fext."""

    def __init__(self, system, lambda_c):
        self.system = system
        self.model = bimanual.to_pinocchio(system)
        self.data = self.model.createData()
        self.k = system.k
        self.rows = PLANAR_ROWS if self.k == 3 else list(range(6))
        self.frames = [self.model.getFrameId(system.frame_a), self.model.getFrameId(system.frame_b)]
        self.lambda_c = np.asarray(lambda_c, dtype=float)  # (2k)
        self.S = np.asarray(system.actuation)
        self.D = np.asarray(system.damping)

    def acceleration(self, q, v, tau):
        pin.forwardKinematics(self.model, self.data, q)
        fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            fext.append(pin.Force.Zero())
        for hand, fid in enumerate(self.frames):
            frame = self.model.frames[fid]
            oMf = self.data.oMi[frame.parentJoint] * frame.placement
            w = np.zeros(6)
            w[self.rows] = self.lambda_c[hand * self.k:(hand + 1) * self.k]
            R = oMf.rotation
            local = pin.Force(R.T @ w[:3], R.T @ w[3:])  # world-aligned at the frame -> frame axes
            fext[frame.parentJoint] = fext[frame.parentJoint] + frame.placement.act(local)
        return pin.aba(self.model, self.data, q, v, self.S.T @ tau - self.D * v, fext)

    def step(self, q, v, tau, dt, substeps=4):
        """One period under the held tau: RK4 substeps."""
        h = dt / substeps
        for _ in range(substeps):
            a1 = self.acceleration(q, v, tau)
            v2 = v + 0.5 * h * a1
            a2 = self.acceleration(pin.integrate(self.model, q, 0.5 * h * v), v2, tau)
            v3 = v + 0.5 * h * a2
            a3 = self.acceleration(pin.integrate(self.model, q, 0.5 * h * v2), v3, tau)
            v4 = v + h * a3
            a4 = self.acceleration(pin.integrate(self.model, q, h * v3), v4, tau)
            q = pin.integrate(self.model, q, h / 6.0 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        return q, v

    def jacobian(self, q):
        """(2k, nv) [J_a; J_b], world-aligned at the grasp points, task rows."""
        rows = []
        for fid in self.frames:
            J6 = pin.computeFrameJacobian(self.model, self.data, q, fid,
                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            rows.append(J6[self.rows])
        return np.vstack(rows)

    def external_torque(self, q):
        return self.jacobian(q).T @ self.lambda_c

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def inertia(self, q):
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T


def run_hold(system, lambda_c, gain=50.0, dt=1e-3, duration=1.5, offset=0.1):
    """The arms start `offset` away from the reference configuration and are pulled back by a
    computed-torque PD, g + M (kp e - kd v) (each joint at 10 rad/s, critically damped; held over
    each period). Returns the observer, the plant, the last q and max |r - y|, y the
    FirstOrderFilter fed with the trapezoid mean of the sampled tau_ext."""
    plant = Plant(system, lambda_c)
    q_ref = np.asarray(system.reference_configuration)
    q = q_ref + offset * np.cos(np.arange(system.nv))
    v = np.zeros(system.nv)
    observer = bimanual.MomentumObserver(system, gain, dt)
    reference = bimanual.FirstOrderFilter(gain, dt, system.nv)
    observer.reset(q, v)
    tau_ext = plant.external_torque(q)
    worst = 0.0
    for _ in range(int(round(duration / dt))):
        tau = plant.gravity(q) + plant.inertia(q) @ (100.0 * (q_ref - q) - 20.0 * v)
        q, v = plant.step(q, v, tau, dt)
        observer.update(q, v, tau)
        tau_ext_new = plant.external_torque(q)
        reference.update(0.5 * (tau_ext + tau_ext_new))
        tau_ext = tau_ext_new
        worst = max(worst, np.max(np.abs(observer.residual - reference.value)))
    return observer, plant, q, worst


@pytest.fixture(scope="module")
def planar():
    system = bimanual.paper_planar_system()
    system.damping = np.full(system.nv, 0.2)
    return system


# (f_x, f_y, m_z) per hand [N, N m]: small against the planar arms' light links (the smallest
# eigenvalue of M is 0.006 kg m^2), so that the PD holds them near the reference configuration.
LAMBDA_PLANAR = np.array([0.3, -0.2, 0.04, -0.15, 0.4, -0.03])


def test_residual_is_the_filtered_external_torque_and_the_wrench_follows(planar):
    observer, plant, q, worst = run_hold(planar, LAMBDA_PLANAR)
    tau_ext = plant.external_torque(q)
    # O(dt^2) quadrature error of the observer's integral against the filtered tau_ext.
    assert worst < 1e-4 * np.max(np.abs(tau_ext)), worst
    # The arms have settled (PD): r -> tau_ext, lambda -> lambda within the lag of what is left.
    assert_close(observer.residual, tau_ext, 1e-4 * np.max(np.abs(tau_ext)), "r vs J^T lambda")
    assert_close(observer.lambda_estimate, LAMBDA_PLANAR, 1e-3 * np.max(np.abs(LAMBDA_PLANAR)),
                 "lambda_estimate")
    assert observer.lambda_identifiable
    assert observer.steps == 1500
    # lambda_map is (J^T)^+ of the plant's own Jacobian.
    pinv = np.linalg.pinv(plant.jacobian(q).T)
    assert_close(observer.lambda_map, pinv, 1e-9 * np.max(np.abs(pinv)), "(J^T)^+")
    assert_close(observer.lambda_estimate, pinv @ observer.residual, 1e-9, "lambda = (J^T)^+ r")
    Sigma = np.diag(np.linspace(0.1, 1.0, planar.nv))
    assert_close(observer.lambda_covariance(Sigma), pinv @ Sigma @ pinv.T, 1e-9,
                 "lambda covariance")


def test_zero_external_force_leaves_the_residual_near_zero(planar):
    observer, _, _, worst = run_hold(planar, np.zeros(6), duration=0.5, offset=0.3)
    assert worst < 1e-4, worst
    assert np.max(np.abs(observer.residual)) < 1e-4


def test_step_response_time_constant(planar):
    """The controller cancels the wrench (tau = g - J^T lambda): the arms stay at rest and r
    rises as 1 - (1 - K dt)^n, about 1 - 1/e at t = 1/K."""
    K, dt = 25.0, 1e-3
    plant = Plant(planar, LAMBDA_PLANAR)
    q = np.asarray(planar.reference_configuration)
    v = np.zeros(planar.nv)
    observer = bimanual.MomentumObserver(planar, np.full(planar.nv, K), dt)
    observer.reset(q, v)
    tau = plant.gravity(q) - plant.external_torque(q)
    n_tau = int(round(1.0 / (K * dt)))
    for n in range(1, n_tau + 1):
        q, v = plant.step(q, v, tau, dt, substeps=1)
        observer.update(q, v, tau)
        assert_close(observer.residual, (1 - (1 - K * dt) ** n) * plant.external_torque(q),
                     1e-9, f"r after {n} periods")
    # At t = 1/K the discrete rise 1 - (1 - K dt)^(1/(K dt)) is 1 - 1/e to O(K dt).
    assert 1 - (1 - K * dt) ** n_tau == pytest.approx(1 - math.exp(-1.0), abs=K * dt)


def test_actuation_enters_as_s_transpose_tau():
    """A non-identity S (nu = nv, invertible): the observer integrates S^T tau, so with
    tau = S^-T (g - J^T lambda) the arms stay at rest and r is the same step response."""
    system = bimanual.paper_planar_system()
    S = np.eye(system.nv) + 0.3 * np.diag(np.ones(system.nv - 1), 1)  # (nu, nv)
    system.actuation = S
    K, dt = 25.0, 1e-3
    plant = Plant(system, LAMBDA_PLANAR)
    q = np.asarray(system.reference_configuration)
    v = np.zeros(system.nv)
    observer = bimanual.MomentumObserver(system, K, dt)
    observer.reset(q, v)
    tau = np.linalg.solve(S.T, plant.gravity(q) - plant.external_torque(q))
    for n in range(1, 41):
        q, v = plant.step(q, v, tau, dt, substeps=1)
        observer.update(q, v, tau)
    assert_close(observer.residual, (1 - (1 - K * dt) ** 40) * plant.external_torque(q), 1e-9,
                 "r with S != I")
    assert np.max(np.abs(v)) < 1e-9


def test_stationary_variance_formula_and_monte_carlo():
    K, dt, sigma = 100.0, 1e-3, 0.3
    var = bimanual.MomentumObserver.stationary_variance(K, dt, sigma)
    assert isinstance(var, float)
    assert var == pytest.approx(K * dt * sigma**2 / (2 - K * dt), rel=1e-14)
    assert_close(bimanual.MomentumObserver.stationary_variance([K, 2 * K], dt, sigma),
                 [var, 2 * K * dt * sigma**2 / (2 - 2 * K * dt)], 1e-15, "per joint")
    # The observer's recursion is the filter's: r = filter of the torque noise.
    rng = np.random.default_rng(5)
    f = bimanual.FirstOrderFilter(K, dt, 4)
    total, n = np.zeros(4), 40000
    for i in range(1000 + n):
        x = f.update(sigma * rng.standard_normal(4))
        if i >= 1000:
            total += x**2
    assert_close(total / n / var, np.ones(4), 0.15, "Monte Carlo variance / predicted")


def test_first_order_filter_api():
    f = bimanual.FirstOrderFilter([10.0, 20.0], 1e-3)
    assert f.size == 2 and f.period == 1e-3
    for n in range(1, 6):
        f.update([1.0, 2.0])
    assert_close(f.value, [1 - 0.99**5, 2 * (1 - 0.98**5)], 1e-15, "step response")
    f.reset([0.5, 0.5])
    assert_close(f.value, [0.5, 0.5], 0, "reset")


# --- JointStateEstimator --------------------------------------------------------------------------


def test_quadratic_is_tracked_exactly_and_shapes():
    dt = 1e-3
    est = bimanual.JointStateEstimator(2, dt, noise=1e-4, resolution=0.0, jerk_density=1e2)
    b, c = np.array([0.5, -1.0]), np.array([0.3, 0.8])
    est.reset(np.zeros(2))
    for n in range(1, 2001):
        t = n * dt
        assert est.update(b * t + c * t * t) is None
    t = 2000 * dt
    assert_close(est.q, b * t + c * t * t, 1e-12, "q")
    assert_close(est.v, b + 2 * c * t, 1e-9, "v")
    assert_close(est.a, 2 * c, 1e-9, "a")
    assert est.stationary_std.shape == (3, 2)
    assert est.steady_state_std.shape == (3, 2)
    assert est.steady_state_covariance.shape == (3, 3)
    assert_close(est.steady_state_std[:, 0], np.sqrt(np.diag(est.steady_state_covariance)), 1e-15,
                 "sqrt diag P")
    assert est.measurement_variance == pytest.approx(1e-8)
    # omega_c dt = 0.15 here; the continuous limit's -3 dB point is 2.831 omega_c.
    assert est.bandwidth == pytest.approx(2.831 * est.butterworth_cutoff, rel=0.1)


def test_noise_errors_within_three_stationary_std():
    dt, sigma = 1e-3, 1e-4
    est = bimanual.JointStateEstimator(3, dt, noise=sigma, resolution=1e-4, jerk_density=1e2)
    rng = np.random.default_rng(3)
    est.reset(np.zeros(3))
    errors = []
    for n in range(1, 30001):
        t = n * dt
        truth = np.array([0.7 * t - 0.2 * t * t, 0.7 - 0.4 * t, -0.4])
        reading = np.full(3, truth[0]) + sigma * rng.standard_normal(3)
        reading = 1e-4 * np.round(reading / 1e-4)
        est.update(reading)
        if n > 3000:
            errors.append(np.stack([truth[0] - est.q, truth[1] - est.v, truth[2] - est.a]))
    rms = np.sqrt(np.mean(np.square(errors), axis=0))  # (3, nv)
    assert np.all(rms < 3 * est.stationary_std), (rms, est.stationary_std)
    assert np.all(rms > est.stationary_std / 3), (rms, est.stationary_std)


# --- errors ---------------------------------------------------------------------------------------


def test_observer_bad_arguments(planar):
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^gains: expected finite gains K > 0"):
        bimanual.MomentumObserver(planar, -1.0, 1e-3)
    with pytest.raises(bimanual.InvalidArgumentError,
                       match=r"^gains: expected K < 1 / period = 1e\+03 .*K period < 1"):
        bimanual.MomentumObserver(planar, 1500.0, 1e-3)
    with pytest.raises(bimanual.InvalidArgumentError,
                       match=r"^gains: expected a vector of size 6 \(model\.nv"):
        bimanual.MomentumObserver(planar, [1.0, 2.0], 1e-3)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^period: expected a finite"):
        bimanual.MomentumObserver(planar, 10.0, -1e-3)
    with pytest.raises(bimanual.ArgumentTypeError,
                       match=r"^system: expected a bimanual\.SystemModel"):
        bimanual.MomentumObserver(None, 10.0, 1e-3)
    with pytest.raises(bimanual.ArgumentTypeError, match=r"^period: expected a real number"):
        bimanual.MomentumObserver(planar, 10.0, "fast")
    observer = bimanual.MomentumObserver(planar, 10.0, 1e-3)
    q = np.asarray(planar.reference_configuration)
    with pytest.raises(bimanual.CallOrderError, match=r"call reset\(q, v\) first"):
        observer.update(q, np.zeros(6), np.zeros(6))
    with pytest.raises(bimanual.InvalidArgumentError,
                       match=r"^v: expected a vector of size 6 \(model\.nv\), got size 5$"):
        observer.reset(q, np.zeros(5))
    observer.reset(q, np.zeros(6))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^tau: expected finite values, got nan"):
        observer.update(q, np.zeros(6), np.full(6, np.nan))
    with pytest.raises(bimanual.ArgumentTypeError, match=r"^q: expected real numbers of shape"):
        observer.update("q", np.zeros(6), np.zeros(6))
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^Sigma: expected a 6x6 matrix"):
        observer.lambda_covariance(np.eye(5))


def test_unidentifiable_wrench_raises_on_covariance(planar):
    spatial = bimanual.SystemModel.from_serialized_robot(
        planar.serialized_robot(), planar.frame_a, planar.frame_b, bimanual.TaskSpace.SPATIAL,
        planar.object)
    observer = bimanual.MomentumObserver(spatial, 10.0, 1e-3)
    observer.reset(np.asarray(planar.reference_configuration), np.zeros(6))
    assert not observer.lambda_identifiable
    assert observer.jacobian_rank == 6
    assert np.all(observer.lambda_estimate == 0.0) and observer.lambda_estimate.shape == (12,)
    with pytest.raises(bimanual.SingularConfigurationError, match=r"rank 6 < 2k = 12"):
        observer.lambda_covariance(np.eye(6))


def test_filter_and_estimator_bad_arguments():
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^size: expected the number of entries"):
        bimanual.FirstOrderFilter(10.0, 1e-3)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^gains: expected K < 1 / period"):
        bimanual.FirstOrderFilter([10.0, 5000.0], 1e-3)
    f = bimanual.FirstOrderFilter(10.0, 1e-3, 2)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^u: expected a vector of size 2"):
        f.update([1.0, 2.0, 3.0])
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^noise, resolution: expected a "
                                                            r"measurement variance"):
        bimanual.JointStateEstimator(2, 1e-3, jerk_density=1.0)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^jerk_density: expected a finite"):
        bimanual.JointStateEstimator(2, 1e-3, noise=1e-3, jerk_density=-1.0)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^resolution: expected a finite value"):
        bimanual.JointStateEstimator(2, 1e-3, resolution=float("nan"), jerk_density=1.0)
    with pytest.raises(bimanual.InvalidArgumentError, match=r"^nv: expected an integer in \[1, "):
        bimanual.JointStateEstimator(0, 1e-3, noise=1e-3, jerk_density=1.0)
    with pytest.raises(TypeError):
        bimanual.JointStateEstimator(2, 1e-3, noise=1e-3)  # jerk_density is required
    est = bimanual.JointStateEstimator(2, 1e-3, noise=1e-3, jerk_density=1.0)
    with pytest.raises(bimanual.CallOrderError, match=r"call reset\(q\) first"):
        est.update([0.0, 0.0])
    est.reset([0.0, 0.0])
    with pytest.raises(bimanual.InvalidArgumentError,
                       match=r"^q_measured: expected a vector of size 2 \(the estimator's number "
                             r"of joints\), got size 3$"):
        est.update([0.0, 0.0, 0.0])
