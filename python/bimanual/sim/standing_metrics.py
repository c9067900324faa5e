"""Metrics of a robot standing on its world contacts (``summary.json``'s ``run``), from the logged
configurations through the robot's own kinematics, so every plant is measured the same way:

- ``base_drift_m``: the largest distance of the floating base from its position at q0;
- ``foot_slip_max_m``: the largest horizontal displacement of a contact point (a sole's corners,
  a point contact's point) from where it stood at the start;
- ``foot_lift_max_m``: the largest rise of a contact point above where it stood at the start
  (a tilted sole lifts a corner). The start is the first logged state: for the MuJoCo plant the
  robot standing still on its floor, after the static penetration of its contacts;
- ``com_margin_min_m``: the smallest signed distance of the centre of mass's projection on the
  ground to the edge of the support polygon (the convex hull of the contact points), positive
  inside;
- ``world_force_prediction_rel_max``: max |f_hat - f| / max |f| of the world contacts' forces,
  the controller's prediction against the plant's right after the torque update, and
  ``world_force_prediction_rel_max_settled`` the same from ``SETTLE_S`` on (the MuJoCo plant's
  first periods carry the transient of the robot released on its soft contacts);
- ``contact_margin_min_n``: the controller's smallest margin of the contact conditions (normal
  force, friction, centre of pressure) over the run [N]; negative: a sole would pull, slide or tip.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bimanual._core import ContactType
from bimanual.sim.metrics import SETTLE_S
from bimanual.systems import to_pinocchio


def contact_points(system) -> list[tuple[int, np.ndarray]]:
    """(frame id, (n, 3) points in the frame) of every world contact: a sole's four corners, a
    point contact's origin."""
    robot = to_pinocchio(system)
    out = []
    for c in system.world_contacts:
        fid = robot.getFrameId(c["frame"])
        if c["type"] == ContactType.SURFACE:
            hx, hy = c["half_length_x"], c["half_length_y"]
            pts = np.array([[sx * hx, sy * hy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        else:
            pts = np.zeros((1, 3))
        out.append((fid, pts))
    return out


def _cross2(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points, Andrew's monotone chain."""
    pts = sorted(map(tuple, points))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        h = []
        for p in seq:
            while len(h) >= 2 and _cross2(np.subtract(h[-1], h[-2]), np.subtract(p, h[-2])) <= 0:
                h.pop()
            h.append(p)
        return h[:-1]

    return np.array(half(pts) + half(reversed(pts)))


def polygon_margin(point: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance of a 2-D point to the edge of a convex polygon (ccw), positive inside."""
    if len(hull) < 3:
        return -float(np.min(np.linalg.norm(hull - point, axis=1))) if len(hull) else -np.inf
    d = np.inf
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        e = b - a
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # inward normal of a ccw polygon
        d = min(d, float(n @ (point - a)))
    return d


def standing_record(system, log) -> dict:
    """The metrics above for a run of a system with world contacts."""
    robot = to_pinocchio(system)
    data = robot.createData()
    contacts = contact_points(system)
    n = len(log.t)
    base0 = np.asarray(log.q[0, :3]) if system.has_floating_base and n else None
    drift = slip = lift = 0.0
    margin = np.inf
    start = None
    for i in range(n):
        q = log.q[i]
        pin.framesForwardKinematics(robot, data, q)
        pts = np.vstack([p @ data.oMf[fid].rotation.T + data.oMf[fid].translation
                         for fid, p in contacts])
        if start is None:
            start = pts.copy()
        slip = max(slip, float(np.max(np.linalg.norm(pts[:, :2] - start[:, :2], axis=1))))
        lift = max(lift, float(np.max(pts[:, 2] - start[:, 2])))
        com = pin.centerOfMass(robot, data, q, False)
        margin = min(margin, polygon_margin(np.asarray(com)[:2], _hull(pts[:, :2])))
        if base0 is not None:
            drift = max(drift, float(np.linalg.norm(q[:3] - base0)))
    out = {"base_drift_m": drift if base0 is not None else None, "foot_slip_max_m": slip,
           "foot_lift_max_m": lift, "com_margin_min_m": float(margin)}
    ex = log.extras
    if "world_forces_hat" in ex and "world_forces_after" in ex:
        hat = np.array(ex["world_forces_hat"][:n])
        plant = np.array(ex["world_forces_after"][:n])
        scale = float(np.max(np.abs(plant))) if plant.size else 0.0
        out["world_force_prediction_rel_max"] = (float(np.max(np.abs(hat - plant)) / scale)
                                                 if scale > 0 else None)
        late = np.asarray(log.t[:n]) >= SETTLE_S  # past the start's transient
        if scale > 0 and np.any(late):
            out["world_force_prediction_rel_max_settled"] = float(
                np.max(np.abs(hat[late] - plant[late])) / scale)
    if "contact_margin" in ex:
        out["contact_margin_min_n"] = float(np.min(ex["contact_margin"][:n]))
    return out
