"""Poses, orientation errors, quaternion orders and box inertias: the one home of each helper.

Poses are 4x4 homogeneous transforms; a planar pose z = (x, y, theta) is a rotation about z.
Pinocchio orders quaternions (x, y, z, w), MuJoCo (w, x, y, z).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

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
