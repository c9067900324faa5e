"""The noise model of a monitored run (``bimanual.sim.monitoring``): what the sensors' datasheet
and the plant's stated imperfections say ([sensors], [plant]), as the covariances and bounds the
core's fusion and residual tests take.

Sensor noise; the encoders' noise and resolution through the state estimator's stationary std;
torque noise; what the friction compensation leaves, as a bound; the torque's change over its
delay; the sensors' latency. No number of a run enters a threshold (docs/sensing.md).
"""

from __future__ import annotations

import numpy as np

from bimanual._core import MomentumObserver, WrenchFusion

#: A noiseless (or absent) sensor still gets a positive std, the rounding of its readings:
#: 1e-5 N (N m), whose variance 1e-10 passes the core's positive-definite test (1e-6 gave 1e-12,
#: which WrenchFusion.reset refuses: [monitor] without wrist sensors).
SENSOR_NOISE_FLOOR = 1e-5


def per_joint(value, nv: int) -> np.ndarray:
    """One number for every joint, one per joint, or none (zeros), as (nv)."""
    v = np.asarray(value, dtype=float).ravel()
    if v.size == 0:
        return np.zeros(nv)
    return np.full(nv, float(v[0])) if v.size == 1 else v


class NoiseModel:
    """The stated noise levels of one run, as covariances (see the module docstring)."""

    def __init__(self, setup, sensors, encoders, period: float, k: int):
        self.setup, self.plant = setup, setup.plant
        self.period, self.k, self.nv = float(period), k, setup.system.nv
        #: (2k) each wrist axis' noise std [N, N m] (sensor a, then b)
        self.sensor = np.maximum(np.tile(np.r_[np.full(3, sensors.noise_force),
                                                np.full(3, sensors.noise_moment)], 2),
                                 SENSOR_NOISE_FLOOR)
        gain = float(setup.monitor.observer_gain)
        #: variance of the observer's first-order filter's output for unit white input
        self.c_filter = float(MomentumObserver.stationary_variance(gain, self.period, 1.0))
        std = np.asarray(encoders.stationary_std)
        self.sigma_v, self.sigma_a = float(std[1, 0]), float(std[2, 0])
        self.v_eps = max(3.0 * self.sigma_v, 0.01)  # [rad/s] where a Coulomb sign is known
        self.coulomb = per_joint(self.plant.joint_friction_coulomb, self.nv)
        self.viscous = per_joint(self.plant.joint_friction_viscous, self.nv)
        self.latency_steps = int(round(sensors.latency_s / self.period))
        self.tau_prev = None

    def friction(self, v: np.ndarray) -> np.ndarray:
        """(nv) the plant's stated joint friction at the estimated velocity, Coulomb smoothed
        over v_eps (three velocity std, at least 0.01 rad/s) plus viscous: what the observer
        subtracts from the commanded torque."""
        return self.coulomb * np.tanh(v / self.v_eps) + self.viscous * v

    def joint_torque(self, M: np.ndarray, v: np.ndarray, tau: np.ndarray):
        """(Sigma (nv, nv) of the observer's residual noise, b (nv) the bound of its model error):
        torque noise and encoder noise through the observer's filter; friction and the torque's
        change over the delay as a bound."""
        K = self.setup.monitor.observer_gain
        var = np.full(self.nv, self.c_filter * self.plant.torque_noise ** 2)
        S_enc = (K * self.sigma_v) ** 2 * (M @ M.T)  # r = K (M v - ...): v's noise enters directly
        # the stated friction is compensated (``friction``); what remains: the Coulomb part
        # where the joint is too slow for its sign to be known, 10 % of the rest, and the
        # viscous part of the velocity's noise
        slow = 1.0 - np.abs(np.tanh(v / self.v_eps))
        bound = self.coulomb * (slow + 0.1) + self.viscous * 3 * self.sigma_v
        if self.plant.torque_delay_s > 0 and self.tau_prev is not None:
            rate = np.abs(np.asarray(tau) - self.tau_prev) / self.period
            bound = bound + rate * self.plant.torque_delay_s
        self.tau_prev = np.array(tau, dtype=float)
        return np.diag(var) + S_enc, bound

    def joint_side(self, observer, M: np.ndarray, v: np.ndarray, tau: np.ndarray):
        """(Sigma_j (2k, 2k), b_j (2k)) of lambda_j: its noise covariance and the bound of its
        model error (friction, the torque's change over the delay) on each axis."""
        S, bound = self.joint_torque(M, v, tau)
        Sj = np.asarray(observer.lambda_covariance(S))
        C = np.asarray(observer.lambda_map)  # (2k, nv) (J^T)^+
        # the joints' bounds add up in the worst direction (friction flips at every joint at
        # once when the motion reverses)
        return Sj, np.abs(C) @ bound

    def sensors_filtered(self) -> np.ndarray:
        """(2k, 2k) the covariance of the filtered wrist readings."""
        return np.diag(np.square(self.sensor) * self.c_filter)

    def motion(self, prior, J_a: np.ndarray, R: np.ndarray) -> np.ndarray:
        """(6, 6) what the estimated acceleration's noise does to F(Y) pi: the object's spatial
        inertia (the believed object's mass and inertia, about its CoM) times hand a's
        acceleration error J_a dqdd (the encoders' stationary qddot std, through the filter),
        in the reference frame's axes."""
        M_o = np.zeros((6, 6))
        M_o[:3, :3] = prior.mass * np.eye(3)
        M_o[3:, 3:] = np.asarray(prior.inertia)
        Rb = np.zeros((6, 6))
        Rb[:3, :3] = Rb[3:, 3:] = R.T
        G = M_o @ Rb @ J_a
        return self.c_filter * self.sigma_a ** 2 * (G @ G.T)

    def fusion(self, observer) -> WrenchFusion:
        """The fusion's Kalman filter. Its process noise per period, for forces and moments: the
        change of the grasp wrenches the model cannot predict, from the plant's stated torque
        noise (white per period: the wrench it moves, (J^T)^+ delta tau, changes between two
        periods with variance 2 (J^T)^+ Sigma_tau (J^T)^+T; the largest axis of each kind, at
        the start; per axis), and at least ``[monitor] fusion_process_noise``. The sensors' noise:
        their datasheet's, and the process noise of their latency."""
        mon, k = self.setup.monitor, self.k
        C = np.asarray(observer.lambda_map)  # (2k, nv)
        per_axis = np.sqrt(2.0) * self.plant.torque_noise * np.linalg.norm(C, axis=1)
        force = np.r_[np.arange(3), k + np.arange(3)]
        moment = np.r_[3 + np.arange(3), k + 3 + np.arange(3)]
        floors = np.tile(np.r_[np.full(3, mon.fusion_process_noise[0]),
                               np.full(3, mon.fusion_process_noise[1])], 2)
        q_axis = np.maximum(per_axis, floors)
        # A reading L periods late, moved on by the model's predicted change, still misses the
        # unpredicted change of those L periods: its variance adds to the sensor's.
        r_axis = np.hypot(self.sensor, np.sqrt(self.latency_steps) * q_axis)
        fusion = WrenchFusion(k, force_noise=float(r_axis[force].max()),
                              moment_noise=float(r_axis[moment].max()),
                              q_abs=(float(q_axis[force].max()), float(q_axis[moment].max())),
                              q_rel=mon.fusion_relative_noise, period=self.period)
        fusion.set_axis_noise(q_axis, r_axis)
        return fusion
