"""Object references: rest-to-rest quintic segments in the plane and in SE(3).

Each segment blends with b(s) = 10 s^3 - 15 s^4 + 6 s^5, s = (t - t_i) / d_i: zero velocity and
acceleration at both ends ([Shahbazi] section IV: piecewise fifth-order polynomials).

- Plane: z = (x, y, theta), theta interpolated as a number (no wrapping), so v = dz/dt and
  vdot = d^2z/dt^2 are the world-frame velocity and acceleration the controller expects.
- SE(3): p(t) = p_i + b (p_(i+1) - p_i), R(t) = R_i exp(b [u]_x) with u = log3(R_i^T R_(i+1)),
  a geodesic of SO(3). Because exp(b [u]_x) u = u, the world angular velocity and acceleration
  are (db/dt) R_i u and (d^2b/dt^2) R_i u: the axis is fixed in the world during a segment.
  Velocity (6) and acceleration (6) are world-aligned at the CoM, linear part first.

Before t = 0 and after the last segment a reference rests at its first / last pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError
from bimanual.sim.spatial import pose


def quintic_blend(s: float) -> tuple[float, float, float]:
    """(b, db/ds, d^2b/ds^2) of b(s) = 10 s^3 - 15 s^4 + 6 s^5 on [0, 1]."""
    s2 = s * s
    return (s2 * s * (10 - 15 * s + 6 * s2), 30 * s2 * (1 - s) ** 2, 60 * s * (1 - s) * (1 - 2 * s))


def _check_durations(durations, segments: int) -> np.ndarray:
    d = np.asarray(durations, dtype=float)
    if d.shape != (segments,) or not np.all(np.isfinite(d)) or not np.all(d > 0):
        raise InvalidArgumentError(
            f"durations: expected {segments} positive values [s], got {np.ravel(d).tolist()}")
    return d


class _Segments:
    """Segment lookup shared by both references: index, local time and blend at t."""

    def _init_segments(self, durations: np.ndarray) -> None:
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(durations)]))

    @property
    def duration(self) -> float:
        return float(self._starts[-1])

    def _segment(self, t: float):
        """None before the start / after the end; else (i, T_i, b, db/dt, d^2b/dt^2)."""
        starts, d = self._starts, self.durations
        if t <= 0.0 or t >= starts[-1]:
            return None
        i = min(int(np.searchsorted(starts, t, side="right")) - 1, len(d) - 1)
        T = d[i]
        b, db, ddb = quintic_blend((t - starts[i]) / T)
        return i, b, db / T, ddb / (T * T)


@dataclass(frozen=True)
class PiecewiseQuintic(_Segments):
    """Planar rest-to-rest segments through ``waypoints`` (m, k), ``durations`` (m - 1) [s]."""

    waypoints: np.ndarray  # (m, k)
    durations: np.ndarray  # (m - 1) [s]

    def __post_init__(self):
        w = np.asarray(self.waypoints, dtype=float)
        if w.ndim != 2 or w.shape[0] < 2 or not np.all(np.isfinite(w)):
            raise InvalidArgumentError(f"waypoints: expected finite values of shape (m >= 2, k), "
                                       f"got shape {w.shape}")
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "durations", _check_durations(self.durations, w.shape[0] - 1))
        self._init_segments(self.durations)

    @classmethod
    def closed_loop(cls, corners, total_duration_s: float) -> "PiecewiseQuintic":
        """Through ``corners`` and back to the first, every side taking the same time."""
        c = np.asarray(corners, dtype=float)
        return cls(np.vstack([c, c[:1]]), np.full(c.shape[0], total_duration_s / c.shape[0]))

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0].copy()

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(z, v, vdot) at time t [s] (k each)."""
        w = self.waypoints
        seg = self._segment(t)
        if seg is None:
            z = w[0] if t <= 0.0 else w[-1]
            return z.copy(), np.zeros(w.shape[1]), np.zeros(w.shape[1])
        i, b, bd, bdd = seg
        delta = w[i + 1] - w[i]
        return w[i] + b * delta, bd * delta, bdd * delta


@dataclass(frozen=True)
class SE3Quintic(_Segments):
    """Rest-to-rest segments through ``poses`` (m, 4, 4), ``durations`` (m - 1) [s]."""

    poses: np.ndarray  # (m, 4, 4)
    durations: np.ndarray  # (m - 1) [s]

    def __post_init__(self):
        P = np.asarray(self.poses, dtype=float)
        if P.ndim != 3 or P.shape[1:] != (4, 4) or P.shape[0] < 2 or not np.all(np.isfinite(P)):
            raise InvalidArgumentError(f"poses: expected finite values of shape (m >= 2, 4, 4), "
                                       f"got shape {P.shape}")
        for i, T in enumerate(P):
            R = T[:3, :3]
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) <= 0:
                raise InvalidArgumentError(f"poses[{i}]: expected a rotation in the upper-left 3x3")
        d = _check_durations(self.durations, P.shape[0] - 1)
        # u_i = log3(R_i^T R_(i+1)) in the body frame of pose i; its world image R_i u_i.
        axes = np.array([P[i, :3, :3] @ pin.log3(P[i, :3, :3].T @ P[i + 1, :3, :3])
                         for i in range(len(d))])  # (m - 1, 3)
        object.__setattr__(self, "poses", P)
        object.__setattr__(self, "durations", d)
        object.__setattr__(self, "_world_axes", axes)
        self._init_segments(d)

    @property
    def start(self) -> np.ndarray:
        return self.poses[0].copy()

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(T (4, 4), v (6), vdot (6)) at time t [s]."""
        P = self.poses
        seg = self._segment(t)
        if seg is None:
            return (P[0] if t <= 0.0 else P[-1]).copy(), np.zeros(6), np.zeros(6)
        i, b, bd, bdd = seg
        R0, p0 = P[i, :3, :3], P[i, :3, 3]
        dp = P[i + 1, :3, 3] - p0
        w_axis = self._world_axes[i]  # R_i u
        R = pin.exp3(b * (R0.T @ w_axis)) if np.any(w_axis) else np.eye(3)
        v = np.concatenate([bd * dp, bd * w_axis])
        a = np.concatenate([bdd * dp, bdd * w_axis])
        return pose(R0 @ R, p0 + b * dp), v, a


def rigid_offset(pose_ref: np.ndarray, v: np.ndarray, vdot: np.ndarray, offset: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference of a frame rigidly attached to the reference frame (pose, v, vdot).

    ``offset`` (4, 4) is the attached frame's pose in the moving frame. With r_w = R r its lever
    in world axes: pose T offset, velocity v + w x r_w, acceleration vdot + wdot x r_w +
    w x (w x r_w); rates are unchanged. Planar pose_ref z (3), v, vdot (3): the same in the
    plane (w x r = w perp(r), w x (w x r) = -w^2 r), the angle gains the offset's angle.
    """
    offset = np.asarray(offset, dtype=float)
    r = offset[:3, 3]
    if np.shape(pose_ref) == (3,):
        th, w, wd = pose_ref[2], v[2], vdot[2]
        c, s = np.cos(th), np.sin(th)
        rw = np.array([c * r[0] - s * r[1], s * r[0] + c * r[1]])
        perp = np.array([-rw[1], rw[0]])  # z x r_w
        dth = np.arctan2(offset[1, 0], offset[0, 0])
        z2 = np.array([pose_ref[0] + rw[0], pose_ref[1] + rw[1], th + dth])
        v2 = np.array([v[0] + w * perp[0], v[1] + w * perp[1], w])
        a2 = np.array([vdot[0] + wd * perp[0] - w * w * rw[0], vdot[1] + wd * perp[1] - w * w * rw[1], wd])
        return z2, v2, a2
    T = np.asarray(pose_ref) @ offset
    rw = np.asarray(pose_ref)[:3, :3] @ r
    w, wd = v[3:], vdot[3:]
    v2 = np.concatenate([v[:3] + np.cross(w, rw), w])
    a2 = np.concatenate([vdot[:3] + np.cross(wd, rw) + np.cross(w, np.cross(w, rw)), wd])
    return T, v2, a2
