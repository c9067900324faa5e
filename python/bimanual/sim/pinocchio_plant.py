"""A closed-chain plant that does not share the controller's formulation: Pinocchio.

The controller folds the object into the arms' dynamics ([Shahbazi] eq. (8)) and projects the
contact force away (eq. (9)). This plant does neither: it is Pinocchio's constrained forward
dynamics of a *larger* model, the two arms plus the object as a body of its own (a planar joint,
or a free flyer in space), welded to both hands by two 6D rigid constraints. Pinocchio solves the
KKT system of that model with a proximal method (``constraintDynamics``) and Baumgarte
stabilisation; we integrate it at a fine step while the controller's torque is held.

- Contact forces: Pinocchio's ``data.lambda_c`` of a constraint between joint1 (here the hand) and
  joint2 (the object), with ``LOCAL_WORLD_ALIGNED``, is the spatial force acting on joint1,
  expressed at the contact frame's origin with world axes: the controller's convention (checked
  against the object's weight on a static hold in the tests). The plane keeps (f_x, f_y, m_z).
- Closure error: the largest mismatch, over the two welds, between the hand frame and its grasp
  frame on the object (Pinocchio's ``contact_placement_error``).

Planar welds are redundant (a 6D weld in a planar model constrains z, roll and pitch that no joint
can move), so the KKT matrix is singular: the proximal parameter mu must be > 0 (mu = 0 gives NaN).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from bimanual._core import ContactType, InvalidArgumentError, SystemModel, TaskSpace
from bimanual.sim.plant import PeriodRecord, PlantState
from bimanual.sim.settings import INTEGRATORS, PlantSettings
from bimanual.sim.spatial import PLANAR_ROWS, planar_coordinates, planar_pose
from bimanual.systems import to_pinocchio


def check_settings(settings: PlantSettings) -> None:
    p = settings.pinocchio
    for name in settings.imperfections():
        raise InvalidArgumentError(f"{name}: the Pinocchio plant has no joint friction, torque "
                                   f"delay or noise, pushes or mass changes (the MuJoCo plant "
                                   f"does); expected its default, got {getattr(settings, name)!r}")
    if not (math.isfinite(settings.step_s) and 0 < settings.step_s <= 1e-3):
        raise InvalidArgumentError(
            f"step_s: expected a plant step in (0, 1e-3] s (>= 1 kHz), got {settings.step_s!r}")
    if p.integrator not in INTEGRATORS:
        raise InvalidArgumentError(f"integrator: expected one of {INTEGRATORS}, got {p.integrator!r}")
    if not (math.isfinite(p.proximal_mu) and p.proximal_mu > 0):
        raise InvalidArgumentError(
            f"proximal_mu: expected > 0 (the planar welds are redundant), got {p.proximal_mu!r}")
    if not (p.baumgarte_kp >= 0 and p.baumgarte_kd >= 0):
        raise InvalidArgumentError(f"baumgarte_kp, baumgarte_kd: expected >= 0, got "
                                   f"{p.baumgarte_kp!r}, {p.baumgarte_kd!r}")


class PinocchioPlant:
    """Two arms and the object as its own body, welded at the grasps; ``constraintDynamics``.

    Full state ``x_q`` = (arms' q, object's configuration: planar (x, y, cos theta, sin theta) or
    free flyer), ``x_v`` likewise. The arms feel S^T tau - diag(d) v (the system's actuation S and
    damping d); the object only the welds and gravity.
    """

    name = "pinocchio"
    contact_names = ("a", "b")

    def __init__(self, system: SystemModel, settings: PlantSettings | None = None):
        self.settings = settings if settings is not None else PlantSettings()
        check_settings(self.settings)
        p = self.settings.pinocchio
        self.step_s = float(self.settings.step_s)
        self.system = system
        robot = to_pinocchio(system)
        self.nq_r, self.nv_r, self.k = robot.nq, robot.nv, system.k
        self.planar = system.task_space == TaskSpace.PLANAR
        obj = system.object
        model = pin.Model(robot)
        joint = pin.JointModelPlanar() if self.planar else pin.JointModelFreeFlyer()
        self.object_joint = model.addJoint(0, joint, pin.SE3.Identity(), "object")
        model.appendBodyToJoint(self.object_joint,
                                pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia)),  # at the CoM
                                pin.SE3.Identity())
        self.model, self.data = model, model.createData()
        self.robot = robot
        # Welds: the hand frame (joint1) and the grasp frame on the object (joint2); grasp_i is the
        # hand frame's placement in the object frame, so they coincide when the chain is closed.
        # A point grasp keeps only the position (3-D). Then the world contacts, welded where
        # ``reset`` finds them (a point contact: its position).
        self._grasps = [(system.frame_a, np.asarray(obj.grasp_a), ContactType.RIGID),
                        (system.frame_b, np.asarray(obj.grasp_b), ContactType.RIGID)]
        self._grasps += [(f, np.asarray(T), t) for f, T, t in system.extra_grasps]
        self.world_contacts = [(c["frame"], c["type"]) for c in system.world_contacts]
        self.floating = bool(system.has_floating_base)
        self.prox = pin.ProximalSettings(p.proximal_accuracy, p.proximal_mu, p.proximal_max_iter)
        self._rows = np.concatenate([PLANAR_ROWS, 6 + PLANAR_ROWS]) if self.planar else np.arange(12)
        self.damping = np.asarray(system.damping, dtype=float)  # (nv_r)
        self.S = np.asarray(system.actuation, dtype=float)  # (nu, nv_r)
        self._tau_full = np.zeros(model.nv)
        self._act = np.zeros(self.nv_r)
        self.reset(system.reference_configuration)

    def _weld(self, frame_name: str, kind, joint2: int, placement2: pin.SE3):
        robot, p = self.robot, self.settings.pinocchio
        frame = robot.frames[robot.getFrameId(frame_name)]
        ct = pin.ContactType.CONTACT_3D if kind == ContactType.POINT else pin.ContactType.CONTACT_6D
        cm = pin.RigidConstraintModel(ct, self.model, frame.parentJoint, frame.placement, joint2,
                                      placement2, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        cm.name = f"weld_{frame_name}"
        gains = cm.m_baumgarte_parameters  # scalars in Pinocchio 4.1
        gains.Kp, gains.Kd = p.baumgarte_kp, p.baumgarte_kd
        cm.m_baumgarte_parameters = gains
        return cm

    def _make_constraints(self, q: np.ndarray) -> None:
        """The welds of the grasps, then of the world contacts at their placements at q."""
        robot = self.robot
        rd = robot.createData()
        pin.framesForwardKinematics(robot, rd, q)
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for frame_name, grasp, kind in self._grasps:
            self.constraint_models.append(
                self._weld(frame_name, kind, self.object_joint, pin.SE3(grasp)))
        self._world_rows = []
        row = sum(3 if kind == ContactType.POINT else 6 for _, _, kind in self._grasps)
        for frame_name, kind in self.world_contacts:
            self.constraint_models.append(
                self._weld(frame_name, kind, 0, pin.SE3(rd.oMf[robot.getFrameId(frame_name)])))
            n = 3 if kind == ContactType.POINT else 6
            self._world_rows.append(np.arange(row, row + n))
            row += n
        self._world_index = (np.concatenate(self._world_rows) if self._world_rows
                             else np.zeros(0, dtype=int))
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self.constraint_models,
                                   self.constraint_datas)

    # --- the protocol ----------------------------------------------------------------------
    def reset(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq_r,) or not np.all(np.isfinite(q)):
            raise InvalidArgumentError(f"q: expected {self.nq_r} finite values, got shape {q.shape}")
        self._make_constraints(q)
        T_a, _ = self.system.hand_poses(q)
        T_o = np.asarray(T_a) @ np.linalg.inv(np.asarray(self.system.object.grasp_a))
        if self.planar:
            z = planar_coordinates(T_o)
            q_obj = np.array([z[0], z[1], np.cos(z[2]), np.sin(z[2])])
        else:
            q_obj = pin.SE3ToXYZQUAT(pin.SE3(T_o))
        self.x_q = np.concatenate([q, q_obj])
        self.x_v = np.zeros(self.model.nv)
        self.t = 0.0
        self._closure = (0.0, 0.0)

    def state(self) -> PlantState:
        return PlantState(t=self.t, q=self.x_q[: self.nq_r].copy(), v=self.x_v[: self.nv_r].copy(),
                          T_o=self.object_pose())

    def hold(self, tau: np.ndarray, n_steps: int) -> PeriodRecord:
        v0 = self.x_v[: self.nv_r].copy()
        self._set_torque(tau)
        worst = [0.0, 0.0]
        lam_after = a_after = None
        for i in range(n_steps):
            a = self._step()  # its first dynamics call: the state the step leaves from
            if i == 0:
                lam_after, a_after = self._lambda, a[: self.nv_r].copy()
                world_after = self._world_lambda
            worst = [max(worst[0], self._closure[0]), max(worst[1], self._closure[1])]
        a_end = self._forward()[: self.nv_r].copy()  # the state of t_(k+1) under the same torque
        worst = [max(worst[0], self._closure[0]), max(worst[1], self._closure[1])]
        period = n_steps * self.step_s
        extras = {}
        if self.world_contacts:  # the world's forces on the robot, the controller's row order
            extras = {"world_forces_after": world_after, "world_forces_end": self._world_lambda}
        return PeriodRecord(lambda_after=lam_after, lambda_end=self._lambda, a_after=a_after,
                            a_end=a_end, a_mean=(self.x_v[: self.nv_r] - v0) / period,
                            closure_position=worst[0], closure_orientation=worst[1],
                            extras=extras)



    # --- helpers ---------------------------------------------------------------------------
    def object_pose(self) -> np.ndarray:
        """(4, 4) the object's CoM frame at the current state."""
        qo = self.x_q[self.nq_r:]
        if self.planar:
            return planar_pose(np.array([qo[0], qo[1], np.arctan2(qo[3], qo[2])]))
        return pin.XYZQUATToSE3(qo).homogeneous

    def _set_torque(self, tau: np.ndarray) -> None:
        self._act = self.S.T @ np.asarray(tau, dtype=float)  # (nv_r) S^T tau

    def _accel(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tf = self._tau_full
        tf[: self.nv_r] = self._act - self.damping * v[: self.nv_r]
        return pin.constraintDynamics(self.model, self.data, q, v, tf, self.constraint_models,
                                      self.constraint_datas, self.prox).copy()

    def _forward(self) -> np.ndarray:
        """Constrained dynamics at the current state; records the contact forces (2, k) and the
        closure error."""
        a = self._accel(self.x_q, self.x_v)
        self._lambda = self.data.lambda_c[self._rows].reshape(len(self.contact_names), self.k)  # fancy indexing copies
        # the world contacts' forces on the robot (force, then moment), the controller's order
        self._world_lambda = self.data.lambda_c[self._world_index]
        ea = self.constraint_datas[0].contact_placement_error.np
        eb = self.constraint_datas[1].contact_placement_error.np
        self._closure = (max(math.sqrt(ea[0] ** 2 + ea[1] ** 2 + ea[2] ** 2),
                             math.sqrt(eb[0] ** 2 + eb[1] ** 2 + eb[2] ** 2)),
                         max(math.sqrt(ea[3] ** 2 + ea[4] ** 2 + ea[5] ** 2),
                             math.sqrt(eb[3] ** 2 + eb[4] ** 2 + eb[5] ** 2)))
        return a

    def _step(self) -> np.ndarray:
        """One fine step under the held torque; returns the acceleration it left with."""
        h, model, q, v = self.step_s, self.model, self.x_q, self.x_v
        a1 = self._forward()
        if self.settings.pinocchio.integrator == "semi_implicit_euler":
            self.x_v = v + h * a1
            self.x_q = pin.integrate(model, q, h * self.x_v)
        else:  # classic RK4, configuration increments through pinocchio.integrate
            v2 = v + 0.5 * h * a1
            a2 = self._accel(pin.integrate(model, q, 0.5 * h * v), v2)
            v3 = v + 0.5 * h * a2
            a3 = self._accel(pin.integrate(model, q, 0.5 * h * v2), v3)
            v4 = v + h * a3
            a4 = self._accel(pin.integrate(model, q, h * v3), v4)
            self.x_q = pin.integrate(model, q, (h / 6.0) * (v + 2.0 * (v2 + v3) + v4))
            self.x_v = v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        self.t += h
        return a1
