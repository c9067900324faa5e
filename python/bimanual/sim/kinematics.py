"""The closed chain's inverse kinematics: one Gauss-Newton loop, two targets.

- ``closure`` (no object pose): bring q back onto the closure manifold, where hand a sits where
  hand b and the two grasps put it (the residual of eq. (4)); the Jacobian is the grasp Jacobian
  J_g of eq. (7), whose rows are exactly the velocity of that residual.
- ``object_pose`` given: both hands to the grasp frames of the object at that pose,
  T_i* = T_o grasp_i, in the hands' local frames (log6 and its Jacobian, damped least squares).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bimanual._core import Controller, SystemModel
from bimanual.sim.spatial import PLANAR_ROWS
from bimanual.systems import to_pinocchio


@dataclass
class IkResult:
    q: np.ndarray  #: (nq) the configuration reached
    position_error: float  #: [m] worst hand
    orientation_error: float  #: [rad] worst hand
    iterations: int


class ClosedChainIk:
    """Reusable solver for one system (the Pinocchio model and a Controller built once)."""

    def __init__(self, system: SystemModel):
        self.system = system
        self.model = to_pinocchio(system)
        self.data = self.model.createData()
        self.frames = (self.model.getFrameId(system.frame_a), self.model.getFrameId(system.frame_b))
        obj = system.object
        self.grasps = (np.asarray(obj.grasp_a), np.asarray(obj.grasp_b))
        self.b_to_a = np.linalg.inv(self.grasps[1]) @ self.grasps[0]  # hand b frame -> hand a frame
        self.rows = PLANAR_ROWS if system.k == 3 else np.arange(6)
        self._ctrl = None

    def _closure(self, q: np.ndarray):
        """(residual (k), J_g (k, nv)): hand a against T_b b_to_a, world-aligned."""
        if self._ctrl is None:
            self._ctrl = Controller(self.system)
        self._ctrl.compute_terms(q, np.zeros(self.system.nv))
        t = self._ctrl.terms()
        T_b = np.eye(4)
        T_b[:3, :3], T_b[:3, 3] = t["R_b"], t["p_b"]
        T_a_star = T_b @ self.b_to_a
        e6 = np.concatenate([t["p_a"] - T_a_star[:3, 3], pin.log3(t["R_a"] @ T_a_star[:3, :3].T)])
        return e6[self.rows], np.asarray(t["J_g"]), np.linalg.norm(e6[:3]), np.linalg.norm(e6[3:])

    def _hands(self, q: np.ndarray, T_o: np.ndarray):
        """(residual (12), J (12, nv)): both hands' log6 errors to T_o grasp_i, local frames."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d, q)
        es, Js = [], []
        for fid, G in zip(self.frames, self.grasps):
            dM = d.oMf[fid].actInv(pin.SE3(T_o @ G))
            es.append(pin.log6(dM).vector)
            Js.append(pin.Jlog6(dM.inverse()) @ pin.getFrameJacobian(m, d, fid, pin.LOCAL))
        ep = max(np.linalg.norm(es[0][:3]), np.linalg.norm(es[1][:3]))
        er = max(np.linalg.norm(es[0][3:]), np.linalg.norm(es[1][3:]))
        return np.concatenate(es), np.vstack(Js), ep, er

    def solve(self, q: np.ndarray, object_pose: np.ndarray | None = None, tol: float = 1e-12,
              max_iter: int = 50, damping: float = 0.0, step_limit: float = np.inf) -> IkResult:
        """Gauss-Newton (damped least squares with ``damping`` > 0) from q, until the worst
        position error [m] and orientation error [rad] are below ``tol`` or ``max_iter``. Steps are
        clipped to ``step_limit`` per coordinate [rad or m]."""
        q = np.array(q, dtype=float)
        for it in range(max_iter + 1):
            if object_pose is None:
                e, J, ep, er = self._closure(q)
                sign = -1.0  # e is hand a minus its target: step against it
            else:
                e, J, ep, er = self._hands(q, np.asarray(object_pose))
                sign = 1.0  # log6 points from the hand towards its target
            if max(ep, er) < tol or it == max_iter:
                return IkResult(q, float(ep), float(er), it)
            if damping > 0:
                dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), e)
            else:
                dq = np.linalg.lstsq(J, e, rcond=None)[0]
            q = pin.integrate(self.model, q, np.clip(sign * dq, -step_limit, step_limit))
        raise AssertionError("unreachable")
