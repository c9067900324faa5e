"""A scenario's floating-base robot: the URDF on a free-flyer root joint, standing on its
``[[robot.contacts]]`` (``[robot] floating_base = true``).

The root joint is not actuated (S = [0 I]); the contacts become the system's world contacts
(``SystemModel.add_world_contact``), so ``bimanual.WholeBodyController`` drives it. The initial
configuration is the base pose (``base_position``, ``base_rpy_deg``) and one value per free joint.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bimanual._core import BimanualError, ContactType, ObjectModel, SystemModel, TaskSpace
from bimanual.study.reader import ScenarioError
from bimanual.systems import from_pinocchio

CONTACT_TYPES = {"surface": ContactType.SURFACE, "point": ContactType.POINT,
                 "rigid": ContactType.RIGID}


def check_contacts(s, doc: dict, src) -> None:
    """Keys that need each other: contacts and a base pose only with a floating base, which
    needs at least one contact."""
    r = s.robot
    if not r.floating_base:
        for name in ("contacts", "base_position", "base_rpy_deg"):
            if name in doc.get("robot", {}):
                raise src.error(("robot", name), "has no effect without floating_base = true "
                                "(a fixed base stands on nothing); remove it")
        return
    if not r.contacts:
        raise src.error(("robot", "contacts"), "missing; a floating base needs at least one "
                        "[[robot.contacts]] table (a sole, a wheel)")
    for i, c in enumerate(r.contacts):
        for name in ("half_lengths",):
            if c.type != "surface" and name in doc["robot"]["contacts"][i]:
                raise src.error(("robot", "contacts", i, name), f"has no effect with type = "
                                f"{c.type!r} (it sizes a surface contact's sole); remove it")
        if c.type != "point" and "radius" in doc["robot"]["contacts"][i]:
            raise src.error(("robot", "contacts", i, "radius"), f"has no effect with type = "
                            f"{c.type!r} (it sizes a wheel); remove it")
    c = s.controller
    if c.type != "full_model":
        raise src.error(("controller", "type"), "a floating base takes the full-model "
                      "whole-body controller; expected 'full_model'")
    if c.cost != "torque":
        raise src.error(("controller", "cost"), "not yet with a floating base (the whole-body "
                        "controller minimises the torque); expected 'torque'")
    if c.squeeze_des:
        raise src.error(("controller", "squeeze_des"), "not yet with a floating base; remove it")
    if s.grasp.contact != "rigid":
        raise src.error(("grasp", "contact"), "a floating base holds the object with welds; "
                      "expected 'rigid'")
    for table in ("monitor", "identification", "sensors"):
        if getattr(getattr(s, table), "enabled", False):
            raise src.error((table, "enabled"), "not yet with a floating base; expected false")


def floating_system(s, urdf) -> tuple[SystemModel, list[str]]:
    """The free-flyer system of the scenario's URDF with its locked joints and contacts (the
    object comes later), and the names of its free 1-DoF joints in configuration order."""
    r = s.robot
    try:
        full = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as e:
        raise s.error(("robot", "urdf"), str(e)) from None
    q_full = pin.neutral(full)
    for j in r.locked_joints:
        if not full.existJointName(j):
            raise s.error(("robot", "locked_joints"), f"unknown joint {j!r}")
        joint = full.joints[full.getJointId(j)]
        if joint.nq != 1:
            raise s.error(("robot", "locked_joints"), f"expected 1-DoF joints, got {j!r}")
        q_full[joint.idx_q] = r.q_locked.get(j, 0.0)
    model = pin.buildReducedModel(full, [full.getJointId(j) for j in r.locked_joints], q_full)
    names = [model.names[i] for i in range(2, model.njoints)]
    for name in names:
        if model.joints[model.getJointId(name)].nq != 1:
            raise s.error(("robot", "urdf"), f"joint {name!r} is not a 1-DoF joint; lock it "
                          f"(locked_joints) or use a fixed base")
    try:
        system = from_pinocchio(model, r.frame_a, r.frame_b, TaskSpace.SPATIAL, ObjectModel())
        for i, c in enumerate(r.contacts):
            try:
                system.add_world_contact(c.frame, CONTACT_TYPES[c.type], c.friction,
                                         *c.half_lengths)
            except BimanualError as e:
                raise s.error(("robot", "contacts", i, "frame"), str(e).partition(": ")[2]) \
                    from None
    except ScenarioError:
        raise
    except BimanualError as e:
        head, _, rest = str(e).partition(":")
        raise s.error(("robot", head if head in ("frame_a", "frame_b") else "urdf"),
                      rest.strip()) from None
    S = np.zeros((model.nv - 6, model.nv))
    S[:, 6:] = np.eye(model.nv - 6)
    system.actuation = S
    return system, names


def initial_configuration(s, names: list[str]) -> np.ndarray:
    """q0 = (base position, base quaternion x y z w, the free joints' values by name)."""
    r = s.robot
    R = pin.rpy.rpyToMatrix(*np.radians(r.base_rpy_deg))
    base = pin.SE3ToXYZQUAT(pin.SE3(R, np.array(r.base_position, dtype=float)))
    return np.concatenate([base, [r.initial_configuration[j] for j in names]])
