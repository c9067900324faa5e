"""MuJoCo's model and state of a floating-base robot standing on a floor
(``[robot] floating_base = true``; ``bimanual.sim.mujoco_model``, ``bimanual.sim.mujoco_plant``).

- The URDF's root body gets a free joint ``root_joint``; a floor plane ``floor`` lies at z = 0.
- Each world contact gets a collision geom of its own on its frame's body, touching the floor
  only (explicit ``<pair>`` elements with the contact's friction and the plant's contact solref,
  solimp and cone; every other geom has contype = conaffinity = 0): a surface contact a thin box
  of the sole's half-lengths whose bottom face lies on the frame's x-y plane (TALOS's soles carry
  no collision geometry in the URDF), a point contact a sphere of the wheel's ``radius`` whose
  lowest point is the frame's origin (CENTAURO's wheels, locked). The feet are free to lift,
  tilt or slip.
- The robot starts *standing still*: the plant resets it to q0 with every joint held by a joint
  equality at its q0 value and lets it settle on its contacts for ``SETTLE_S``; then it releases
  the joints, sets the velocities to zero and the run starts. The settled state carries the static
  penetration of the contacts (about a millimetre), the zero of the feet's lift and slip.

Conventions. MuJoCo's free joint: qpos = (p, quaternion w x y z), qvel = (linear velocity of the
body origin in world axes, angular velocity in body axes). Pinocchio's free flyer: q = (p,
quaternion x y z w), v = (linear and angular velocity in the body frame). So v_lin = R^T v_world,
and the linear acceleration a_lin = R^T a_world - w x v_lin.
"""

from __future__ import annotations

import numpy as np

import mujoco

from bimanual._core import ContactType, InvalidArgumentError
from bimanual.sim.spatial import quaternion_wxyz
from bimanual.systems import to_pinocchio

#: Time the robot settles on its contacts, joints held, before a run [s].
SETTLE_S = 0.3
#: Half-thickness of a sole's collision box [m].
SOLE_HALF_THICKNESS = 0.005
#: Radius of a point contact's sphere when the contact gives none [m].
POINT_RADIUS = 0.01


def contact_geom_name(i: int) -> str:
    return f"world_contact_{i}"


def add_floor(spec, setup, m, contact_pair) -> None:
    """The free joint, the floor, the contact geoms and pairs, and the settling equalities."""
    system = setup.system
    robot = to_pinocchio(system)
    root = spec.worldbody.first_body()
    if root is None:
        raise InvalidArgumentError("floating_base: the MuJoCo model has no body to float")
    root.add_freejoint().name = "root_joint"
    floor = spec.worldbody.add_geom()
    floor.name, floor.type = "floor", int(mujoco.mjtGeom.mjGEOM_PLANE)
    floor.size = [0.0, 0.0, 1.0]  # infinite
    floor.rgba = [0.8, 0.8, 0.8, 1.0]
    floor.contype, floor.conaffinity = 0, 0
    radii = list(getattr(setup, "contact_radii", ()) or ())
    for i, c in enumerate(system.world_contacts):
        frame = robot.frames[robot.getFrameId(c["frame"])]
        body, placement = spec.body(c["frame"]), np.eye(4)
        if body is None:  # a frame on a joint's body
            body = spec.body(robot.names[frame.parentJoint])
            placement = frame.placement.homogeneous
        if body is None:
            raise InvalidArgumentError(f"contact frame {c['frame']!r}: expected a URDF link (a "
                                       f"MuJoCo body) of that name")
        site = body.add_site()
        site.name = f"{contact_geom_name(i)}_frame"
        site.pos, site.quat = placement[:3, 3], quaternion_wxyz(placement[:3, :3])
        site.size = [0.01, 0.01, 0.01]
        g = body.add_geom()
        g.name = contact_geom_name(i)
        g.contype, g.conaffinity, g.mass, g.density = 0, 0, 0.0, 0.0
        g.rgba = [0.2, 0.2, 0.2, 1.0]
        R, p = placement[:3, :3], placement[:3, 3]
        if c["type"] == ContactType.SURFACE:
            g.type = int(mujoco.mjtGeom.mjGEOM_BOX)
            g.size = [c["half_length_x"], c["half_length_y"], SOLE_HALF_THICKNESS]
            g.pos = p + R @ np.array([0.0, 0.0, SOLE_HALF_THICKNESS])
            g.quat = quaternion_wxyz(R)
        else:
            r = radii[i] if i < len(radii) and radii[i] > 0 else POINT_RADIUS
            g.type = int(mujoco.mjtGeom.mjGEOM_SPHERE)
            g.size = [r, 0.0, 0.0]
            g.pos = p + R @ np.array([0.0, 0.0, r])
        contact_pair(spec, "floor", g.name, float(c["friction"]), m)
    # Joint equalities that hold the robot still while it settles (off during the run).
    q0 = np.asarray(setup.q0, dtype=float)
    for i, name in enumerate(system.joint_names[1:]):
        eq = spec.add_equality()
        eq.name, eq.type = f"hold_{name}", int(mujoco.mjtEq.mjEQ_JOINT)
        eq.name1 = name
        data = np.zeros(len(eq.data))
        data[0] = q0[7 + i]
        eq.data = data
        eq.solref = list(m.weld_solref)
        eq.solimp = list(m.weld_solimp) + [0.5, 2.0]


class FreeBase:
    """Pinocchio's free-flyer (q, v, a) from MuJoCo's free joint and back."""

    def __init__(self, model):
        j = model.joint("root_joint").id
        self.q, self.d = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
        self.body = int(model.jnt_bodyid[j])

    def set_q(self, data, q_base: np.ndarray) -> None:
        """q_base = (p, x y z w) into qpos = (p, w x y z)."""
        data.qpos[self.q:self.q + 3] = q_base[:3]
        x, y, z, w = q_base[3:7]
        norm = np.sqrt(w * w + x * x + y * y + z * z)
        data.qpos[self.q + 3:self.q + 7] = np.array([w, x, y, z]) / norm

    def rotation(self, data) -> np.ndarray:
        w, x, y, z = data.qpos[self.q + 3:self.q + 7]
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])

    def get_q(self, data) -> np.ndarray:
        w, x, y, z = data.qpos[self.q + 3:self.q + 7]
        return np.concatenate([data.qpos[self.q:self.q + 3], [x, y, z, w]])

    def get_v(self, data) -> np.ndarray:
        R = self.rotation(data)
        return np.concatenate([R.T @ data.qvel[self.d:self.d + 3], data.qvel[self.d + 3:self.d + 6]])

    def get_a(self, data) -> np.ndarray:
        """The free flyer's acceleration, Pinocchio's: d/dt of (R^T v_world, w)."""
        R = self.rotation(data)
        v = R.T @ data.qvel[self.d:self.d + 3]
        w = data.qvel[self.d + 3:self.d + 6]
        a = R.T @ data.qacc[self.d:self.d + 3] - np.cross(w, v)
        return np.concatenate([a, data.qacc[self.d + 3:self.d + 6]])


def contact_wrenches(model, data, system, geoms: list[int], frame_sites: list[int]) -> np.ndarray:
    """(n_w) the floor's force on the robot at each world contact (force, then moment for a
    surface contact), at the contact frame's origin (site), world axes: the controller's order."""
    out = []
    f6 = np.zeros(6)
    con = data.contact
    for c, g, s in zip(system.world_contacts, geoms, frame_sites):
        F, M = np.zeros(3), np.zeros(3)
        p_c = data.site_xpos[s]
        for i in range(data.ncon):
            if g not in (con.geom1[i], con.geom2[i]):
                continue
            mujoco.mj_contactForce(model, data, i, f6)
            frame = con.frame[i].reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
            f = frame.T @ f6[:3]  # world axes: geom1 on geom2
            t = frame.T @ f6[3:]
            if con.geom1[i] == g:  # the robot's geom first: the floor's force is the opposite
                f, t = -f, -t
            F += f
            M += t + np.cross(con.pos[i] - p_c, f)
        out.append(F if c["type"] == ContactType.POINT else np.concatenate([F, M]))
    return np.concatenate(out) if out else np.zeros(0)
