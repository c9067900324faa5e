"""A closed-chain plant that does not share the controller's formulation.

The controller folds the object into the arms' dynamics ([Shahbazi] eq. (8)) and projects the
contact force away (eq. (9)). The plant does neither: it is Pinocchio's constrained forward
dynamics of a *larger* model, the two arms plus the object as a body of its own (a planar joint,
or a free flyer in space), welded to both hands by two 6D rigid constraints. Pinocchio solves the
KKT system of that model with a proximal method (``constraintDynamics``) and Baumgarte
stabilisation; we integrate it at a fine step while the controller's torque is held.

Conventions of what the plant reports (those of the controller, DESIGN.md):

- ``contact_force`` (2k): [lambda_a; lambda_b], the force and moment that the object applies on
  each hand, world-aligned at the grasp point, linear part first. Pinocchio's ``data.lambda_c``
  of a constraint between joint1 (here the hand) and joint2 (the object), with
  ``LOCAL_WORLD_ALIGNED``, is the spatial force acting on joint1, expressed at the contact
  frame's origin with world axes: exactly this convention (checked against the object's weight on
  a static hold in tests/python/test_reproduce.py).
- ``closure_position_error`` [m], ``closure_orientation_error`` [rad]: the largest mismatch,
  over the two welds, between the hand frame and its grasp frame on the object (Pinocchio's
  ``contact_placement_error`` at the current state).

Planar welds are redundant (a 6D weld in a planar model constrains z, roll and pitch that no joint
can move), so the KKT matrix is singular: the proximal parameter mu must be > 0 (mu = 0 gives NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError, SystemModel, TaskSpace
from bimanual.systems import to_pinocchio

INTEGRATORS = ("semi_implicit_euler", "rk4")

#: Rows of a 6D spatial force (fx, fy, fz, mx, my, mz) that the plane keeps: (fx, fy, mz).
PLANAR_ROWS = np.array([0, 1, 5])


@dataclass(frozen=True)
class PlantSettings:
    """How the plant integrates. Every number has its unit."""

    step_s: float = 2.5e-4  #: fine integration step [s] (4 kHz); must divide the control period
    integrator: str = "rk4"  #: or "semi_implicit_euler"
    baumgarte_kp: float = 1.0e4  #: position gain of the weld corrector [1/s^2]
    baumgarte_kd: float = 200.0  #: velocity gain of the weld corrector [1/s]
    proximal_mu: float = 1.0e-9  #: proximal regularisation of the KKT solve (> 0: redundant welds)
    proximal_accuracy: float = 1.0e-12  #: absolute accuracy of the proximal iterations
    proximal_max_iter: int = 20  #: proximal iterations per call

    def validate(self) -> None:
        if not (self.step_s > 0 and self.step_s <= 1e-3):
            raise InvalidArgumentError(
                f"step_s: expected a plant step in (0, 1e-3] s (>= 1 kHz), got {self.step_s!r}"
            )
        if self.integrator not in INTEGRATORS:
            raise InvalidArgumentError(
                f"integrator: expected one of {INTEGRATORS}, got {self.integrator!r}"
            )
        if not self.proximal_mu > 0:
            raise InvalidArgumentError(
                f"proximal_mu: expected > 0 (the planar welds are redundant), got {self.proximal_mu!r}"
            )
        if self.baumgarte_kp < 0 or self.baumgarte_kd < 0:
            raise InvalidArgumentError(
                f"baumgarte_kp, baumgarte_kd: expected >= 0, got {self.baumgarte_kp!r}, "
                f"{self.baumgarte_kd!r}"
            )


def planar_pose(z) -> np.ndarray:
    """4x4 homogeneous transform of (x, y, theta)."""
    c, s = np.cos(z[2]), np.sin(z[2])
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = z[:2]
    return T


def planar_coordinates(T: np.ndarray) -> np.ndarray:
    """(x, y, theta) of a 4x4 transform whose rotation is about z."""
    return np.array([T[0, 3], T[1, 3], np.arctan2(T[1, 0], T[0, 0])])


class ClosedChainPlant:
    """Two arms and the object as its own body, welded at the grasps; ``constraintDynamics``.

    State: ``q`` = (arms' q (nq_r), object's configuration), ``v`` likewise. The object's joint
    is Pinocchio's planar joint (x, y, cos theta, sin theta) in planar mode, a free flyer in space;
    its body has the object's mass and inertia at its origin, the CoM.

    The arms feel ``S^T tau - diag(d) v`` (the system's actuation S and damping d); the object
    only the welds and gravity (the robot model's gravity acts on every body).
    """

    def __init__(self, system: SystemModel, settings: PlantSettings | None = None):
        self.settings = settings if settings is not None else PlantSettings()
        self.settings.validate()
        self.system = system
        robot = to_pinocchio(system)
        self.nq_r, self.nv_r = robot.nq, robot.nv
        self.k = system.k
        self.planar = system.task_space == TaskSpace.PLANAR
        obj = system.object

        model = pin.Model(robot)
        joint = pin.JointModelPlanar() if self.planar else pin.JointModelFreeFlyer()
        self.object_joint = model.addJoint(0, joint, pin.SE3.Identity(), "object")
        model.appendBodyToJoint(
            self.object_joint,
            pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia)),  # at the CoM
            pin.SE3.Identity(),
        )
        self.model = model
        self.data = model.createData()

        # Welds: frame on joint1 = the hand frame; frame on joint2 = the grasp frame on the object
        # (grasp_i is the hand frame's placement in the object frame, so they coincide when closed).
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for frame_name, grasp in ((system.frame_a, obj.grasp_a), (system.frame_b, obj.grasp_b)):
            frame = robot.frames[robot.getFrameId(frame_name)]
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_6D, model, frame.parentJoint, frame.placement,
                self.object_joint, pin.SE3(np.asarray(grasp)), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
            )
            cm.name = f"weld_{frame_name}"
            gains = cm.m_baumgarte_parameters  # scalars in Pinocchio 4.1
            gains.Kp = self.settings.baumgarte_kp
            gains.Kd = self.settings.baumgarte_kd
            cm.m_baumgarte_parameters = gains
            self.constraint_models.append(cm)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        self._cd_a, self._cd_b = self.constraint_datas[0], self.constraint_datas[1]
        pin.initConstraintDynamics(model, self.data, self.constraint_models, self.constraint_datas)
        self.prox = pin.ProximalSettings(
            self.settings.proximal_accuracy, self.settings.proximal_mu, self.settings.proximal_max_iter
        )
        self._rows = (
            np.concatenate([PLANAR_ROWS, 6 + PLANAR_ROWS]) if self.planar else np.arange(12)
        )
        self.damping = np.asarray(system.damping, dtype=float)  # (nv_r)
        self.S = np.asarray(system.actuation, dtype=float)  # (nu, nv_r)
        self._tau_full = np.zeros(model.nv)
        self._act = np.zeros(self.nv_r)
        self.t = 0.0
        self.reset(system.reference_configuration)

    # --- state -------------------------------------------------------------------------------
    def reset(self, q_arms: np.ndarray) -> None:
        """Arms at rest at ``q_arms``, the object where grasp a puts it (the chain must close at
        ``q_arms``; the system's reference configuration does)."""
        q_arms = np.asarray(q_arms, dtype=float)
        if q_arms.shape != (self.nq_r,):
            raise InvalidArgumentError(
                f"q_arms: expected shape ({self.nq_r},), got {q_arms.shape}"
            )
        T_a, _ = self.system.hand_poses(q_arms)
        T_o = np.asarray(T_a) @ np.linalg.inv(np.asarray(self.system.object.grasp_a))
        if self.planar:
            z = planar_coordinates(T_o)
            q_obj = np.array([z[0], z[1], np.cos(z[2]), np.sin(z[2])])
        else:
            q_obj = pin.SE3ToXYZQUAT(pin.SE3(T_o))
        self.q = np.concatenate([q_arms, q_obj])
        self.v = np.zeros(self.model.nv)
        self.t = 0.0
        self.a = np.full(self.model.nv, np.nan)
        self.contact_force = np.full(2 * self.k, np.nan)
        self.closure_position_error = 0.0
        self.closure_orientation_error = 0.0
        self.closure_position_error_max = 0.0
        self.closure_orientation_error_max = 0.0

    @property
    def q_arms(self) -> np.ndarray:
        return self.q[: self.nq_r].copy()

    @property
    def v_arms(self) -> np.ndarray:
        return self.v[: self.nv_r].copy()

    @property
    def a_arms(self) -> np.ndarray:
        """(nv_r) the arms' acceleration of the last ``forward``."""
        return self.a[: self.nv_r].copy()

    def object_pose(self) -> np.ndarray:
        """Planar: z_o = (x, y, theta) of the object's CoM frame; spatial: its 4x4 placement."""
        qo = self.q[self.nq_r:]
        if self.planar:
            return np.array([qo[0], qo[1], np.arctan2(qo[3], qo[2])])
        return pin.XYZQUATToSE3(qo).homogeneous

    def object_velocity(self) -> np.ndarray:
        """(k) world-frame velocity of the CoM and angular velocity, linear first (planar:
        (vx, vy, wz)). Pinocchio's planar joint velocity is in the object frame; rotate it."""
        vo = self.v[self.nv_r:]
        if self.planar:
            th = self.object_pose()[2]
            c, s = np.cos(th), np.sin(th)
            return np.array([c * vo[0] - s * vo[1], s * vo[0] + c * vo[1], vo[2]])
        R = pin.XYZQUATToSE3(self.q[self.nq_r:]).rotation
        return np.concatenate([R @ vo[:3], R @ vo[3:]])

    # --- dynamics ----------------------------------------------------------------------------
    def _set_torque(self, tau: np.ndarray) -> None:
        self._act = self.S.T @ np.asarray(tau, dtype=float)  # (nv_r) S^T tau

    def _accel(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Acceleration (nv) under the torque of the last _set_torque, joint damping included."""
        tf = self._tau_full
        tf[: self.nv_r] = self._act - self.damping * v[: self.nv_r]
        return pin.constraintDynamics(
            self.model, self.data, q, v, tf, self.constraint_models, self.constraint_datas, self.prox
        ).copy()

    def _read_constraints(self) -> None:
        self.contact_force = self.data.lambda_c[self._rows]  # fancy indexing copies
        ea = self._cd_a.contact_placement_error.np
        eb = self._cd_b.contact_placement_error.np
        pos = math.sqrt(max(ea[0] ** 2 + ea[1] ** 2 + ea[2] ** 2, eb[0] ** 2 + eb[1] ** 2 + eb[2] ** 2))
        ori = math.sqrt(max(ea[3] ** 2 + ea[4] ** 2 + ea[5] ** 2, eb[3] ** 2 + eb[4] ** 2 + eb[5] ** 2))
        self.closure_position_error, self.closure_orientation_error = pos, ori
        if pos > self.closure_position_error_max:
            self.closure_position_error_max = pos
        if ori > self.closure_orientation_error_max:
            self.closure_orientation_error_max = ori

    def forward(self, tau: np.ndarray) -> np.ndarray:
        """Constrained forward dynamics at the current state under ``tau`` (nu): sets ``a``,
        ``contact_force`` and the closure errors; returns ``a`` (nv of the full model)."""
        self._set_torque(tau)
        self.a = self._accel(self.q, self.v)
        self._read_constraints()
        return self.a

    def step(self, tau: np.ndarray) -> None:
        """Advance one fine step under the torque ``tau`` (held over the step).

        After the call, ``a``, ``contact_force`` and the closure errors are those at the *start*
        of the step (the state the step left from)."""
        h = self.settings.step_s
        model, q, v = self.model, self.q, self.v
        a1 = self.forward(tau)
        if self.settings.integrator == "semi_implicit_euler":
            self.v = v + h * a1
            self.q = pin.integrate(model, q, h * self.v)
        else:  # classic RK4, configuration increments through pinocchio.integrate
            v2 = v + 0.5 * h * a1
            a2 = self._accel(pin.integrate(model, q, 0.5 * h * v), v2)
            v3 = v + 0.5 * h * a2
            a3 = self._accel(pin.integrate(model, q, 0.5 * h * v2), v3)
            v4 = v + h * a3
            a4 = self._accel(pin.integrate(model, q, h * v3), v4)
            self.q = pin.integrate(model, q, (h / 6.0) * (v + 2.0 * (v2 + v3) + v4))
            self.v = v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        self.t += h

    def hold(self, tau: np.ndarray, n_steps: int) -> None:
        """Zero-order hold: ``n_steps`` fine steps under the same ``tau``."""
        for _ in range(n_steps):
            self.step(tau)
