"""Object references in SE(3): rest-to-rest quintic segments between poses.

Segment i goes from pose T_i = (R_i, p_i) to T_(i+1) in time d_i with the blend
b(s) = 10 s^3 - 15 s^4 + 6 s^5, s = (t - t_i) / d_i (zero velocity and acceleration at both ends):

    p(t) = p_i + b(s) (p_(i+1) - p_i)
    R(t) = R_i exp(b(s) [u]_x),   u = log3(R_i^T R_(i+1))   (a geodesic of SO(3))

Because exp(b [u]_x) u = u, the world angular velocity and acceleration are
w = (db/dt) R_i u and wdot = (d^2b/dt^2) R_i u: the axis is fixed in the world during a segment.
The velocity (6) and acceleration (6) are world-aligned at the CoM, linear part first, as
``Controller.step`` expects (DESIGN.md).

The orientation error is measured on SO(3): e_R = log3(R_des R^T), a world-frame rotation vector
whose norm is the angle between the two orientations (``orientation_error``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError
from bimanual.trajectory import quintic_blend


def pose(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from R (3, 3) and p (3)."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = position
    return T


def orientation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(3) world-frame rotation vector log3(R_des R^T); its norm is the angle between them [rad]."""
    return np.asarray(pin.log3(np.asarray(R_des) @ np.asarray(R).T))


def pose_error(T_des: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(6) [p_des - p; log3(R_des R^T)]: position error [m] then orientation error [rad]."""
    T_des, T = np.asarray(T_des), np.asarray(T)
    return np.concatenate([T_des[:3, 3] - T[:3, 3], orientation_error(T_des[:3, :3], T[:3, :3])])


@dataclass(frozen=True)
class SE3Quintic:
    """Rest-to-rest quintic segments through ``poses`` (m, 4, 4), ``durations`` (m - 1) [s].

    Before t = 0 and after the last segment the reference rests at the first / last pose."""

    poses: np.ndarray  # (m, 4, 4)
    durations: np.ndarray  # (m - 1) [s]

    def __post_init__(self):
        P = np.asarray(self.poses, dtype=float)
        d = np.asarray(self.durations, dtype=float)
        if P.ndim != 3 or P.shape[1:] != (4, 4) or P.shape[0] < 2:
            raise InvalidArgumentError(f"poses: expected shape (m >= 2, 4, 4), got {P.shape}")
        for i, T in enumerate(P):
            R = T[:3, :3]
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) <= 0:
                raise InvalidArgumentError(f"poses[{i}]: expected a rotation in the upper-left 3x3")
        if d.shape != (P.shape[0] - 1,) or not np.all(d > 0):
            raise InvalidArgumentError(
                f"durations: expected {P.shape[0] - 1} positive values [s], got {d.tolist()}"
            )
        # u_i = log3(R_i^T R_(i+1)) in the body frame of pose i; its world image R_i u_i.
        axes = np.array([P[i, :3, :3] @ pin.log3(P[i, :3, :3].T @ P[i + 1, :3, :3])
                         for i in range(len(d))])  # (m - 1, 3)
        object.__setattr__(self, "poses", P)
        object.__setattr__(self, "durations", d)
        object.__setattr__(self, "_world_axes", axes)
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(d)]))

    @property
    def duration(self) -> float:
        return float(self._starts[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(T (4, 4), v (6), vdot (6)) at time t [s]: pose, world-aligned velocity and
        acceleration of the CoM frame, linear part first."""
        P, d, starts = self.poses, self.durations, self._starts
        if t <= 0.0:
            return P[0].copy(), np.zeros(6), np.zeros(6)
        if t >= starts[-1]:
            return P[-1].copy(), np.zeros(6), np.zeros(6)
        i = min(int(np.searchsorted(starts, t, side="right")) - 1, len(d) - 1)
        T = d[i]
        b, db, ddb = quintic_blend((t - starts[i]) / T)
        R0, p0 = P[i, :3, :3], P[i, :3, 3]
        dp = P[i + 1, :3, 3] - p0
        w_axis = self._world_axes[i]  # R_i u
        R = pin.exp3(b * (R0.T @ w_axis)) if np.any(w_axis) else np.eye(3)
        out = pose(R0 @ R, p0 + b * dp)
        v = np.concatenate([(db / T) * dp, (db / T) * w_axis])
        a = np.concatenate([(ddb / (T * T)) * dp, (ddb / (T * T)) * w_axis])
        return out, v, a
