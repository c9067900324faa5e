"""The closed loop's whole-body controller: ``bimanual.WholeBodyController`` for a system with a
contact list (a floating base standing on its contacts, more than two grasps).

Level 2 holds the robot's centre of mass where it is at the first step (``[controller] com_task``) beside
the object's pose; the posture pulls towards q0, base pose included. Each step records the
controller's status, its predicted world-contact forces (``world_forces_hat``, the rows of
``constraint_forces`` after the grasps, in the plant's order) and the margin of the contact
conditions (``contact_margin`` [N]: negative when a sole would have to pull, slide or tip).
With ``[controller] contact_limits`` (the default) the controller keeps those conditions by a QP
over the torques that realise the same accelerations (status ``constrained``), or relaxes the
posture and then the CoM task (``relaxed``); ``torque_limits`` bound the joint torques.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bimanual._core import InvalidArgumentError, Status, WholeBodyController
from bimanual.sim.plant import PlantState, PeriodRecord
from bimanual.sim.spatial import planar_pose, pose_error
from bimanual.systems import to_pinocchio

SUCCEEDED = (Status.OK, Status.CONSTRAINED, Status.RELAXED)


class WholeBodyControl:
    """The step of ``bimanual.sim.run`` for a system with a contact list."""

    def __init__(self, setup):
        c = setup.controller
        if c.type != "full_model":
            raise InvalidArgumentError("controller type: a system with world contacts or more "
                                       "than two grasps takes the full-model whole-body "
                                       f"controller; expected 'full_model', got {c.type!r}")
        system = setup.system
        from bimanual.sim.run import controller_torque_limits

        self.effort, limits = controller_torque_limits(setup)
        self.ctrl = WholeBodyController(system, kp=c.kp, kd=c.kd, com_kp=c.com_kp,
                                        com_kd=c.com_kd, posture_kp=c.posture_kp,
                                        posture_kd=c.posture_kd, q_posture=np.asarray(setup.q0),
                                        contact_limits=bool(c.contact_limits and
                                                            system.world_contacts),
                                        torque_limits=limits)
        # The CoM is held where the robot stands at the first step (on the MuJoCo plant, after
        # it settled on its contacts: bimanual.sim.mujoco_floor).
        self.com_des = None
        self._robot = None
        if c.com_task and system.world_contacts and not setup.planar:
            self._robot = to_pinocchio(system)
        self.k, self.planar = setup.k, setup.planar
        self.n_grasp_rows = system.constraint_dimension - sum(
            len(self.ctrl_rows(j)) for j in range(len(system.world_contacts)))
        self.valid = True
        self.stop_reason = ""
        self.extras = {}
        self.lambda_m = self.lambda_s = None

    def ctrl_rows(self, j: int) -> np.ndarray:
        c = self.ctrl
        start = c.contact_offset(j)
        return np.arange(start, start + len(c.contact_force(j)))

    def step(self, s: PlantState, ref: tuple, _prev: PeriodRecord | None) -> np.ndarray:
        c = self.ctrl
        zero = np.zeros(3)
        if self._robot is not None and self.com_des is None:
            self.com_des = np.array(pin.centerOfMass(self._robot, self._robot.createData(), s.q))
        com = {} if self.com_des is None else dict(com_des=self.com_des, vcom_des=zero,
                                                   acom_des=zero)
        status = c.try_step(s.q, s.v, *ref, **com)
        if status == Status.INFEASIBLE:  # no torque within the limits: stop, say where
            self.stop_reason = f"infeasible: {c.last_report.describe()}"
            self.extras = {"limit_status": "infeasible"}
            return np.zeros(c.system.nu)
        if status not in SUCCEEDED:
            c.step(s.q, s.v, *ref, **com)  # raises the failed check's exception
        tau = np.array(c.tau)
        forces = np.array(c.constraint_forces)
        margin = c.contact_margin
        # the step's status in the names of metrics.LIMIT_STATUSES (summary's status_counts)
        self.extras = {"limit_status": "analytic" if status == Status.OK else status.name.lower(),
                       "world_forces_hat": forces[self.n_grasp_rows:],
                       "contact_margin": float(margin["margin"])}
        if self.effort is not None:  # the commanded torque against the robot's limits
            self.extras["torque_ratio"] = float(np.max(np.abs(tau) / self.effort))
        self.lambda_hat = np.array(c.grasp_forces)[:, :2].T.copy()  # (2, k): hands a, b
        self.lambda_m = self.lambda_s = None  # split by the loop with the plant's grasp matrix
        T_des = planar_pose(ref[0]) if self.planar else ref[0]
        self.controlled_point_error = pose_error(T_des, s.T_o, self.planar)
        return tau
