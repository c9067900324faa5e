"""Poses, orientation errors, quaternion orders, box inertias and a point mass added to a body:
the one home of each helper.

Poses are 4x4 homogeneous transforms; a planar pose z = (x, y, theta) is a rotation about z.
Pinocchio orders quaternions (x, y, z, w), MuJoCo (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError

#: Rows of a 6-D world-aligned vector (linear; angular) that the planar task space keeps:
#: (x, y, theta) of a velocity, (f_x, f_y, m_z) of a wrench.
PLANAR_ROWS = np.array([0, 1, 5])


def pose(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from R (3, 3) and p (3)."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = position
    return T


def planar_pose(z) -> np.ndarray:
    """4x4 transform of the planar pose z = (x [m], y [m], theta [rad])."""
    c, s = np.cos(z[2]), np.sin(z[2])
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = z[:2]
    return T


def planar_coordinates(T: np.ndarray) -> np.ndarray:
    """(x, y, theta) of a 4x4 transform whose rotation is about z."""
    return np.array([T[0, 3], T[1, 3], np.arctan2(T[1, 0], T[0, 0])])


def wrap_angle(x):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


def orientation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(3) world-frame rotation vector log3(R_des R^T); its norm is the angle between them [rad]."""
    return np.asarray(pin.log3(np.asarray(R_des) @ np.asarray(R).T))


def pose_error(T_des: np.ndarray, T: np.ndarray, planar: bool = False) -> np.ndarray:
    """Spatial (6): [p_des - p; log3(R_des R^T)] [m, rad]. Planar (3): (x_des - x, y_des - y,
    theta_des - theta wrapped to [-pi, pi))."""
    T_des, T = np.asarray(T_des), np.asarray(T)
    if planar:
        z_des, z = planar_coordinates(T_des), planar_coordinates(T)
        e = z_des - z
        e[2] = wrap_angle(e[2])
        return e
    return np.concatenate([T_des[:3, 3] - T[:3, 3], orientation_error(T_des[:3, :3], T[:3, :3])])


def quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """(4) unit quaternion (w, x, y, z) of a rotation matrix, MuJoCo's order."""
    return pin.Quaternion(np.asarray(R, dtype=float)).coeffs()[[3, 0, 1, 2]]


def rotation_from_wxyz(q) -> np.ndarray:
    """(3, 3) rotation of a quaternion in MuJoCo's order (w, x, y, z)."""
    return pin.Quaternion(float(q[0]), float(q[1]), float(q[2]), float(q[3])).toRotationMatrix()


def box_inertia(mass: float, size) -> np.ndarray:
    """(3, 3) inertia [kg m^2] of a solid box of ``mass`` [kg] and edge lengths ``size`` [m] about
    its centre, box axes (Pinocchio's ``Inertia.FromBox``)."""
    x, y, z = (float(s) for s in size)
    return np.asarray(pin.Inertia.FromBox(float(mass), x, y, z).inertia)



def added_point_mass(mass: float, com: np.ndarray, inertia: np.ndarray, dm: float,
                     r: np.ndarray) -> tuple:
    """(mass, CoM (3), inertia (3, 3) about the CoM) of a body after a point mass dm is added at r
    (dm < 0 removes one), all in the body frame: c = (m com + dm r) / (m + dm) and, by parallel
    axes, I = inertia + m P(com - c) + dm P(r - c) with P(x) = |x|^2 E - x x^T. Raises
    InvalidArgumentError if the result is not a rigid body's (mass <= 0, moments that are not
    positive or break the triangle inequality)."""
    m1 = mass + dm
    if not m1 > 0:
        raise InvalidArgumentError(f"mass_change_kg: expected more than -{mass:g} kg (the object's "
                                   f"mass), got {dm:g} kg")
    r = np.asarray(r, dtype=float)
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise InvalidArgumentError(f"mass_change_offset: expected 3 finite numbers [m], got {r!r}")
    c = (mass * np.asarray(com, dtype=float) + dm * r) / m1

    def P(x):
        return float(x @ x) * np.eye(3) - np.outer(x, x)

    I = np.asarray(inertia, dtype=float) + mass * P(com - c) + dm * P(r - c)
    a, b, cc = np.linalg.eigvalsh(0.5 * (I + I.T))
    if not (a > 0 and a + b >= cc * (1.0 - 1e-12)):
        raise InvalidArgumentError(f"mass_change_kg: the object after the change is not a rigid "
                                   f"body (principal moments {[float(f'{x:.4g}') for x in (a, b, cc)]} "
                                   f"kg m^2 with "
                                   f"mass_change_offset = {r.tolist()} m)")
    return m1, c, 0.5 * (I + I.T)


def principal_axes(inertia: np.ndarray) -> tuple:
    """(quaternion (w, x, y, z) of the principal axes, principal moments (3)) of an inertia."""
    moments, V = np.linalg.eigh(inertia)
    if np.linalg.det(V) < 0:
        V[:, 0] = -V[:, 0]
    return quaternion_wxyz(V), moments
