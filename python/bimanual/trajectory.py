"""Task-space reference: piecewise fifth-order polynomials through corners ([Shahbazi] sec. IV).

Each segment goes from one corner to the next with zero velocity and acceleration at both ends:
z(s) = z_0 + (z_1 - z_0) (10 s^3 - 15 s^4 + 6 s^5), s = (t - t_0) / T. In the plane
z = (x, y, theta) with theta interpolated as a number (no wrapping), so v = dz/dt and
vdot = d^2z/dt^2 are the world-frame velocity and acceleration the controller expects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual._core import InvalidArgumentError


def quintic_blend(s: float) -> tuple[float, float, float]:
    """(b, db/ds, d^2b/ds^2) of b(s) = 10 s^3 - 15 s^4 + 6 s^5 on [0, 1]."""
    s2 = s * s
    return (s2 * s * (10 - 15 * s + 6 * s2), 30 * s2 * (1 - s) ** 2, 60 * s * (1 - s) * (1 - 2 * s))


@dataclass(frozen=True)
class PiecewiseQuintic:
    """Rest-to-rest quintic segments through ``waypoints`` (m, k), ``durations`` (m - 1) [s].

    Before t = 0 and after the last segment the reference rests at the first / last waypoint.
    """

    waypoints: np.ndarray  # (m, k)
    durations: np.ndarray  # (m - 1) [s]

    def __post_init__(self):
        w = np.asarray(self.waypoints, dtype=float)
        d = np.asarray(self.durations, dtype=float)
        if w.ndim != 2 or w.shape[0] < 2:
            raise InvalidArgumentError(f"waypoints: expected shape (m >= 2, k), got {w.shape}")
        if d.shape != (w.shape[0] - 1,) or not np.all(d > 0):
            raise InvalidArgumentError(
                f"durations: expected {w.shape[0] - 1} positive values [s], got {d.tolist()}"
            )
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "durations", d)
        object.__setattr__(self, "_starts", np.concatenate([[0.0], np.cumsum(d)]))

    @classmethod
    def closed_loop(cls, corners, total_duration_s: float) -> "PiecewiseQuintic":
        """Through ``corners`` and back to the first, every side taking the same time."""
        c = np.asarray(corners, dtype=float)
        n_sides = c.shape[0]
        return cls(np.vstack([c, c[:1]]), np.full(n_sides, total_duration_s / n_sides))

    @property
    def duration(self) -> float:
        return float(self._starts[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(z, v, vdot) at time t [s]: pose, velocity, acceleration (k each)."""
        w, d, starts = self.waypoints, self.durations, self._starts
        if t <= 0.0:
            return w[0].copy(), np.zeros(w.shape[1]), np.zeros(w.shape[1])
        if t >= starts[-1]:
            return w[-1].copy(), np.zeros(w.shape[1]), np.zeros(w.shape[1])
        i = min(int(np.searchsorted(starts, t, side="right")) - 1, len(d) - 1)
        T = d[i]
        b, db, ddb = quintic_blend((t - starts[i]) / T)
        delta = w[i + 1] - w[i]
        return w[i] + b * delta, (db / T) * delta, (ddb / (T * T)) * delta


def rigid_offset_reference(z: np.ndarray, v: np.ndarray, vdot: np.ndarray,
                           offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The planar reference of a point rigidly attached to the reference frame (z, v, vdot).

    ``offset`` = (r_x, r_y, dtheta): the attached frame's pose in the moving frame. With
    r_w = R(theta) r: position p + r_w, velocity v + w x r_w, acceleration
    vdot + wdot x r_w - w^2 r_w; the angle gains dtheta, rates are unchanged.
    """
    th, w, wd = z[2], v[2], vdot[2]
    c, s = np.cos(th), np.sin(th)
    r = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
    perp = np.array([-r[1], r[0]])  # z x r_w
    z2 = np.array([z[0] + r[0], z[1] + r[1], th + offset[2]])
    v2 = np.array([v[0] + w * perp[0], v[1] + w * perp[1], w])
    a2 = np.array([vdot[0] + wd * perp[0] - w * w * r[0], vdot[1] + wd * perp[1] - w * w * r[1], wd])
    return z2, v2, a2
