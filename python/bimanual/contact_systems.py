"""Ready-made systems with a contact list: more than two grasps, contacts with the world, a
floating base (``bimanual.WholeBodyController``).

- ``three_arm_planar_system``: three planar 3-link arms holding one object (N = 3 grasps).
- ``talos_standing_system``: TALOS on a free-flyer base, both soles on the ground (surface
  contacts), both grippers holding a box in front of the chest.

The robots come from ``example-robot-data``; the object's grasp placements follow from the hand
poses at the returned configuration, so every chain closes there.
"""

from __future__ import annotations

import numpy as np

from bimanual._core import ContactType, InvalidArgumentError, ObjectModel, SystemModel, TaskSpace
from bimanual.systems import example_robot_data_dir, from_pinocchio, real_array

#: TALOS's soles: half-lengths of the rectangle about ``left_sole_link`` / ``right_sole_link``
#: [m] (the sole of talos_reduced.urdf's foot mesh is about 0.21 x 0.13 m).
TALOS_SOLE_HALF_LENGTHS = (0.1, 0.065)
#: Joints of TALOS held at zero in the standing system (the grippers' fingers).
TALOS_LOCKED_JOINTS = ("gripper_left_joint", "gripper_right_joint")


def _box_inertia(mass: float, size) -> np.ndarray:
    import pinocchio

    return pinocchio.Inertia.FromBox(float(mass), *(float(x) for x in size)).inertia


def _planar_arms_urdf(bases, link_length: float, link_mass: float, link_width: float) -> str:
    """URDF text of planar 3-link arms (revolute about z) whose bases sit at `bases` (x, y, yaw)."""
    izz = link_mass * (link_length ** 2 + link_width ** 2) / 12.0
    ixx = link_mass * (2 * link_width ** 2) / 12.0
    parts = ['<robot name="three_arms"><link name="world"/>']
    for arm, (x, y, yaw) in enumerate(bases):
        parent = "world"
        for i in range(3):
            link = f"arm{arm}_link{i + 1}"
            origin = f'xyz="{x} {y} 0" rpy="0 0 {yaw}"' if i == 0 else f'xyz="{link_length} 0 0" rpy="0 0 0"'
            parts.append(
                f'<joint name="arm{arm}_joint{i + 1}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{link}"/><origin {origin}/><axis xyz="0 0 1"/>'
                f'<limit lower="-6.3" upper="6.3" effort="1000" velocity="100"/></joint>')
            parts.append(
                f'<link name="{link}"><inertial><origin xyz="{link_length / 2} 0 0"/>'
                f'<mass value="{link_mass}"/><inertia ixx="{ixx}" iyy="{izz}" izz="{izz}" '
                f'ixy="0" ixz="0" iyz="0"/></inertial></link>')
            parent = link
        parts.append(
            f'<joint name="arm{arm}_tip_joint" type="fixed"><parent link="{parent}"/>'
            f'<child link="arm{arm}_tip"/><origin xyz="{link_length} 0 0"/></joint>'
            f'<link name="arm{arm}_tip"/>')
    parts.append("</robot>")
    return "".join(parts)


def three_arm_planar_system(mass: float = 1.0, izz: float = 0.05,
                            third_grasp: ContactType = ContactType.RIGID) -> SystemModel:
    """Three planar 3-link arms (n = 9, k = 3) around one object: grasps ``arm0_tip`` (a),
    ``arm1_tip`` (b) and ``arm2_tip`` (a further grasp of type `third_grasp`, rigid or point).

    The arms' bases sit on a circle of radius 1.2 m at 90, 210 and 330 degrees, links 0.5 m and
    1 kg; at the returned reference configuration each tip reaches towards the centre, where the
    object's CoM is (the centroid of the three tips).
    """
    import pinocchio

    mass = float(real_array("mass", mass, shape=(), positive=True))
    izz = float(real_array("izz", izz, shape=(), positive=True))
    if third_grasp not in (ContactType.RIGID, ContactType.POINT):
        raise InvalidArgumentError(f"third_grasp: expected ContactType.RIGID or ContactType.POINT, "
                                   f"got {third_grasp!r}")
    angles = np.deg2rad([90.0, 210.0, 330.0])
    bases = [(1.2 * np.cos(t), 1.2 * np.sin(t), t + np.pi) for t in angles]  # facing the centre
    urdf = _planar_arms_urdf(bases, 0.5, 1.0, 0.05)
    model = pinocchio.buildModelFromXML(urdf)
    q = np.tile([0.5, -0.8, -0.5], 3) + np.array([0.0, 0.0, 0.0, 0.05, -0.1, 0.05, -0.05, 0.1, 0.0])
    data = model.createData()
    pinocchio.framesForwardKinematics(model, data, q)
    tips = [data.oMf[model.getFrameId(f"arm{i}_tip")].homogeneous for i in range(3)]
    T_o = np.eye(4)
    T_o[:2, 3] = np.mean([T[:2, 3] for T in tips], axis=0)
    inertia = np.diag([izz, izz, izz])
    obj = ObjectModel.from_poses(mass, inertia, T_o, tips[0], tips[1])
    system = from_pinocchio(model, "arm0_tip", "arm1_tip", TaskSpace.PLANAR, obj)
    system.add_grasp("arm2_tip", np.linalg.inv(T_o) @ tips[2], third_grasp)
    system.reference_configuration = q
    return system


def _talos_free_flyer():
    import pinocchio

    root = example_robot_data_dir() / "talos_data"
    model = pinocchio.buildModelFromUrdf(str(root / "robots" / "talos_reduced.urdf"),
                                         pinocchio.JointModelFreeFlyer())
    pinocchio.loadReferenceConfigurations(model, str(root / "srdf" / "talos.srdf"), False)
    q_half = np.array(model.referenceConfigurations["half_sitting"])
    locked = [model.getJointId(n) for n in TALOS_LOCKED_JOINTS]
    reduced = pinocchio.buildReducedModel(model, locked, q_half)
    keep = [i for i in range(model.nq)
            if not any(model.idx_qs[j] == i for j in locked)]
    return reduced, q_half[keep]


def _hands_ik(model, q, frames, targets, moving, iterations=3000):
    """Positions of `frames` at `targets` by damped least squares over the velocity indices
    `moving`, from q, with the rest of the motion pulling back towards q and every joint kept
    inside its limits; raises if it does not converge to 1e-10 m."""
    import pinocchio

    data = model.createData()
    ids = [model.getFrameId(f) for f in frames]
    q_home = q.copy()
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for _ in range(iterations):
        pinocchio.computeJointJacobians(model, data, q)
        pinocchio.updateFramePlacements(model, data)
        err = np.concatenate([t - data.oMf[i].translation for i, t in zip(ids, targets)])
        if np.max(np.abs(err)) < 1e-10:
            return q
        J = np.vstack([pinocchio.getFrameJacobian(model, data, i,
                                                   pinocchio.LOCAL_WORLD_ALIGNED)[:3, moving]
                       for i in ids])
        J_pinv = J.T @ np.linalg.inv(J @ J.T + 1e-10 * np.eye(len(err)))
        home = pinocchio.difference(model, q, q_home)[moving]
        dq = np.zeros(model.nv)
        dq[moving] = J_pinv @ err + 0.1 * (home - J_pinv @ (J @ home))
        q = pinocchio.integrate(model, q, dq)
        q[7:] = np.clip(q[7:], lo[7:], hi[7:])
    raise InvalidArgumentError(f"targets: the hands do not reach {targets} (residual "
                               f"{np.max(np.abs(err)):.3g} m)")


def talos_standing_system(mass: float = 2.0, width: float | None = None,
                          hand_height: float = 0.95, reach: float = 0.38,
                          feet: ContactType = ContactType.SURFACE,
                          friction: float = 0.7) -> SystemModel:
    """TALOS standing (free flyer, n = 36: the fingers locked) with a box in both grippers.

    Grasps ``gripper_right_base_link`` (a) and ``gripper_left_base_link`` (b); world contacts the
    soles ``left_sole_link``, ``right_sole_link`` (`feet`: surface contacts with the soles of
    TALOS_SOLE_HALF_LENGTHS, or rigid; Coulomb `friction`). The reference configuration is the SRDF's half-sitting
    posture with the arms moved (least squares on the arm joints) so that the grippers are `reach`
    m ahead of the base at `hand_height` m, 0.17 m to either side; the box (0.25 m deep, 0.2 m
    high, as wide as the hands are apart unless `width` says) has its CoM midway between them,
    world-aligned. The actuation is S = [0 I]: the base is not actuated.
    """
    mass = float(real_array("mass", mass, shape=(), positive=True))
    model, q = _talos_free_flyer()
    arms = []
    for name in ("arm_left_1_joint", "arm_left_2_joint", "arm_left_3_joint", "arm_left_4_joint",
                 "arm_left_5_joint", "arm_left_6_joint", "arm_left_7_joint", "arm_right_1_joint",
                 "arm_right_2_joint", "arm_right_3_joint", "arm_right_4_joint",
                 "arm_right_5_joint", "arm_right_6_joint", "arm_right_7_joint"):
        arms.append(model.idx_vs[model.getJointId(name)])
    targets = [np.array([reach, -0.17, hand_height]), np.array([reach, 0.17, hand_height])]
    q = _hands_ik(model, q, ["gripper_right_base_link", "gripper_left_base_link"], targets, arms)
    import pinocchio

    data = model.createData()
    pinocchio.framesForwardKinematics(model, data, q)
    T_a = data.oMf[model.getFrameId("gripper_right_base_link")].homogeneous
    T_b = data.oMf[model.getFrameId("gripper_left_base_link")].homogeneous
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    w = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])) if width is None else float(
        real_array("width", width, shape=(), positive=True))
    obj = ObjectModel.from_poses(mass, _box_inertia(mass, (0.25, w, 0.2)), T_o, T_a, T_b)
    system = from_pinocchio(model, "gripper_right_base_link", "gripper_left_base_link",
                            TaskSpace.SPATIAL, obj)
    hx, hy = TALOS_SOLE_HALF_LENGTHS
    for sole in ("left_sole_link", "right_sole_link"):
        system.add_world_contact(sole, feet, friction, hx, hy)
    S = np.zeros((model.nv - 6, model.nv))
    S[:, 6:] = np.eye(model.nv - 6)
    system.actuation = S
    system.reference_configuration = q
    return system


#: CENTAURO's joints held at zero in the standing system: the wheels (locked: point contacts)
#: and the head's sensors.
CENTAURO_LOCKED_JOINTS = ("j_wheel_1", "j_wheel_2", "j_wheel_3", "j_wheel_4", "d435_head_joint",
                          "velodyne_joint")


def centauro_standing_system(mass: float = 2.0, size=(0.2, 0.3, 0.2)) -> SystemModel:
    """CENTAURO on its four legs (free flyer, n = 45 - 6 locked = 39), wheels locked, holding a
    box between its ball hands: the robot of [Shahbazi].

    Grasps ``ball1_tip`` (a, left) and ``ball2_tip`` (b); world contacts the wheels' ground points
    ``contact_1`` ... ``contact_4`` (point contacts, mu 0.7). The reference configuration is the
    SRDF's ``homing_nominal`` with the base 0.811 m up (the contact points on z = 0); the box's
    CoM midway between the hands, world-aligned. S = [0 I].
    """
    import pinocchio

    mass = float(real_array("mass", mass, shape=(), positive=True))
    size = real_array("size", size, shape=(3,), positive=True)
    root = example_robot_data_dir() / "centauro_description"
    full = pinocchio.buildModelFromUrdf(str(root / "urdf" / "centauro.urdf"),
                                        pinocchio.JointModelFreeFlyer())
    pinocchio.loadReferenceConfigurations(full, str(root / "srdf" / "centauro.srdf"), False)
    q_full = np.array(full.referenceConfigurations["homing_nominal"])
    q_full[2] = 0.811
    locked = [full.getJointId(n) for n in CENTAURO_LOCKED_JOINTS]
    for j in locked:
        q_full[full.joints[j].idx_q] = 0.0
    model = pinocchio.buildReducedModel(full, locked, q_full)
    keep = [i for i in range(full.nq) if not any(full.joints[j].idx_q == i for j in locked)]
    q = q_full[keep]
    data = model.createData()
    pinocchio.framesForwardKinematics(model, data, q)
    T_a = data.oMf[model.getFrameId("ball1_tip")].homogeneous
    T_b = data.oMf[model.getFrameId("ball2_tip")].homogeneous
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    obj = ObjectModel.from_poses(mass, _box_inertia(mass, size), T_o, T_a, T_b)
    system = from_pinocchio(model, "ball1_tip", "ball2_tip", TaskSpace.SPATIAL, obj)
    for i in range(1, 5):
        system.add_world_contact(f"contact_{i}", ContactType.POINT, 0.7)
    S = np.zeros((model.nv - 6, model.nv))
    S[:, 6:] = np.eye(model.nv - 6)
    system.actuation = S
    system.reference_configuration = q
    return system
