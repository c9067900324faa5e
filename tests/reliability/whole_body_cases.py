"""Cases of the whole-body entry points: ``SystemModel.add_grasp`` and ``add_world_contact``,
``WholeBodyController(...)`` (every setting, then one checked step) and its methods (``step``,
``try_step``, ``try_torque``, ``contact_force``), on two systems:

- ``three_arms``: three planar 3-link arms holding one object (N = 3 grasps, fixed base);
- ``talos``: TALOS on a free flyer standing on both soles (surface contacts) with a box in both
  grippers (``bimanual.contact_systems.talos_standing_system``), with a CoM reference.

Each state is constraint-consistent (J_c v = 0) and each reference a few centimetres from the
object's pose, so a valid call has no reason to fail; an accepted answer is checked for the
closure of every constraint, J_c a_des + Jdot_c v = 0 (a finite tau that opens a grasp or moves a
foot is wrong, not merely imprecise).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Iterator

import numpy as np

import bimanual
from bimanual import ContactType, WholeBodyController
from api_cases import enum_variants, object_variants, pose_variants, spd_variants, vary
from cases import (Case, WrongAnswer, array_variants, combine, int_variants, scalar_variants,
                   string_variants)

#: Relative tolerance of the closure check on an accepted answer.
CLOSURE_RTOL = 1e-6
SUCCEEDED = (bimanual.Status.OK, bimanual.Status.CONSTRAINED, bimanual.Status.RELAXED)


@lru_cache(maxsize=None)
def system(name: str) -> bimanual.SystemModel:
    from bimanual.contact_systems import talos_standing_system, three_arm_planar_system

    return talos_standing_system() if name == "talos" else three_arm_planar_system()


def fresh(name: str) -> bimanual.SystemModel:
    from bimanual.systems import copy_system

    return copy_system(system(name))


def object_pose(s: bimanual.SystemModel, q: np.ndarray):
    """The object's pose at q through grasp b: (x, y, theta) in the plane, else a 4x4 matrix."""
    import pinocchio as pin

    from bimanual.systems import to_pinocchio

    model = to_pinocchio(s)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    T_b = data.oMf[model.getFrameId(s.frame_b)].homogeneous
    G = np.asarray(s.object.grasp_b)
    if s.task_space == bimanual.TaskSpace.PLANAR:
        if G.shape == (3, 3):  # planar grasp placements are 3x3 homogeneous
            G4 = np.eye(4)
            G4[:2, :2], G4[:2, 3] = G[:2, :2], G[:2, 2]
            G = G4
        T_o = T_b @ np.linalg.inv(G)
        return np.array([T_o[0, 3], T_o[1, 3], np.arctan2(T_o[1, 0], T_o[0, 0])])
    return T_b @ np.linalg.inv(G)


@lru_cache(maxsize=None)
def state(name: str) -> dict:
    """q, v (0.3 rad/s in the null space of J_c), the reference (2 cm and 0.05 rad off the
    object's pose, small velocity and acceleration) and, for the standing robot, a CoM
    reference 1 cm from its CoM."""
    s = system(name)
    rng = np.random.default_rng(11)
    q = np.array(s.reference_configuration)
    k = s.k
    pose = object_pose(s, q)
    zero = np.zeros(k)
    ctrl = WholeBodyController(s)
    status = ctrl.try_step(q, np.zeros(s.nv), pose, zero, zero)
    assert status in SUCCEEDED, ctrl.last_report
    P = np.asarray(ctrl.P)
    v = P.T @ rng.standard_normal(P.shape[0])
    v *= 0.3 / np.linalg.norm(v)
    if s.task_space == bimanual.TaskSpace.PLANAR:
        pose_des = pose + np.array([0.02, -0.02, 0.05])
    else:
        import pinocchio as pin

        pose_des = np.eye(4)
        pose_des[:3, :3] = pin.exp3(np.array([0.0, 0.05, 0.0])) @ pose[:3, :3]
        pose_des[:3, 3] = pose[:3, 3] + np.array([0.02, -0.02, 0.01])
    out = {"q": q, "v": v, "pose_des": pose_des, "v_des": 0.1 * rng.standard_normal(k),
           "vdot_des": 0.1 * rng.standard_normal(k)}
    if s.has_floating_base:
        ctrl.try_step(q, np.zeros(s.nv), pose, zero, zero, com_des=np.zeros(3))
        out["com_des"] = np.asarray(ctrl.com) + np.array([0.01, 0.0, 0.0])
        out["vcom_des"] = np.zeros(3)
        out["acom_des"] = np.zeros(3)
    return out


def warm() -> None:
    """Build the systems and states before the workers fork."""
    for name in ("three_arms", "talos"):
        state(name)


def checked(ctrl: WholeBodyController) -> dict:
    """The answer of a successful step: tau and lambda_c, after checking that a_des keeps every
    constraint, |J_c a_des + Jdot_c v| small relative to the terms' scale."""
    J, Jv, a = np.asarray(ctrl.J_c), np.asarray(ctrl.Jdot_c_v), np.asarray(ctrl.a_des)
    residual = np.abs(J @ a + Jv).max()
    scale = 1.0 + np.abs(J).max() * np.abs(a).max() + np.abs(Jv).max()
    if np.isfinite(residual) and residual > CLOSURE_RTOL * scale:
        raise WrongAnswer(f"|J_c a_des + Jdot_c v| = {residual:.3g} with a finite tau")
    return {"tau": np.array(ctrl.tau), "lambda_c": np.array(ctrl.constraint_forces)}


def step_answer(ctrl: WholeBodyController, **kw) -> dict:
    ctrl.step(**kw)
    return checked(ctrl)


def hold_step(s: bimanual.SystemModel, **settings) -> dict:
    """A WholeBodyController on s and one checked step at its reference configuration at rest,
    the object held where it is: the test that a (possibly odd) system is usable."""
    q = np.asarray(s.reference_configuration)
    zero = np.zeros(s.k)
    return step_answer(WholeBodyController(s, **settings), q=q, v=np.zeros(s.nv),
                       pose_des=object_pose(s, q), v_des=zero, vdot_des=zero)


# --- the contact list of a SystemModel -------------------------------------------------------------
def _contact_list() -> Iterator[Case]:
    target = "SystemModel contacts"
    # a world contact at the middle link of arm 2 (point: the planar x, y rows) on the three arms;
    # a hand on the table (a further world contact) is out of reach of a standing robot's model,
    # so TALOS gets a rigid contact at its torso instead (the step holds the torso still)
    for name, frame, valid_type in (("three_arms", "arm0_link3", ContactType.POINT),
                                    ("talos", "torso_2_link", ContactType.RIGID)):
        call = f"{name}.add_world_contact"

        def add_world(frame=frame, type=valid_type, friction=0.7, half_length_x=0.1,
                      half_length_y=0.05, name=name):
            s = fresh(name)
            s.add_world_contact(frame, type, friction, half_length_x, half_length_y)
            return {"constraint_dimension": float(s.constraint_dimension), **hold_step(s)}

        valid = {"frame": frame, "type": valid_type}
        yield from combine(target, call, add_world, valid, "frame", string_variants(frame))
        yield from combine(target, call, add_world, valid, "type",
                           enum_variants(valid_type, bimanual.TaskSpace.PLANAR))
        surface = {"frame": frame, "type": ContactType.SURFACE}
        if name == "talos":  # the sole parameters of a surface contact (planar: none)
            for arg, value in (("friction", 0.7), ("half_length_x", 0.1), ("half_length_y", 0.05)):
                yield from combine(target, f"{call}(surface)", add_world, surface, arg,
                                   scalar_variants(value, positive=True, huge=False))
        yield Case("name", target, f"{call}(the frame of grasp b)", None,
                   ("contact", "constraint", "rank", "singular"),
                   run=lambda add_world=add_world, name=name: add_world(frame=system(name).frame_b))

    s3 = system("three_arms")
    G = np.asarray(s3.object.grasp_b)

    def add_grasp(frame="arm2_link2", placement=G, type=ContactType.RIGID):
        # the call's own checks (a step with four grasps on nine joints: tests/python)
        s = fresh("three_arms")
        s.add_grasp(frame, placement, type)
        _, T, kind = s.extra_grasps[-1]
        return {"grasp_count": float(s.grasp_count), "placement": np.asarray(T),
                "constraint_dimension": float(s.constraint_dimension), "type": float(kind.value)}

    valid = {"frame": "arm2_link2", "placement": G, "type": ContactType.RIGID}
    for arg, variants in (("frame", string_variants("arm2_link2")),
                          ("type", enum_variants(ContactType.RIGID, bimanual.TaskSpace.PLANAR)),
                          ("placement", pose_variants(G))):
        yield from combine(target, "three_arms.add_grasp", add_grasp, valid, arg, variants)


# --- WholeBodyController(...) ----------------------------------------------------------------------
def _settings() -> Iterator[Case]:
    target = "WholeBodyController(...)"
    for name in ("three_arms", "talos"):
        s, st = system(name), state(name)
        call = f"WholeBodyController({name})"

        def make(s=s, st=st, **kw):
            return step_answer(WholeBodyController(s, **kw), **st)


        def make_system(system, st=st):
            return step_answer(WholeBodyController(system), **st)

        yield from combine(target, f"WholeBodyController[{name} state]", make_system, {},
                           "system", object_variants(s, name))
        for gain, value in (("kp", 100.0), ("kd", 20.0)):
            yield from combine(target, call, make, {}, gain,
                               scalar_variants(value, positive=True, huge=False))
        for gain, value in (("com_kp", 100.0), ("com_kd", 20.0), ("posture_kp", 25.0),
                            ("posture_kd", 10.0)):
            yield from combine(target, call, make, {}, gain,
                               scalar_variants(value, nonnegative=True, huge=False))
        for tol, value in (("rank_tolerance", 1e-9), ("task_damping", 1e-3),
                           ("closure_tolerance", 1e-6)):
            yield from combine(target, call, make, {}, tol, scalar_variants(value, positive=True))
        yield from combine(target, call, make, {}, "W_tau", spd_variants(np.eye(s.nu), optional=True))
        yield from combine(target, call, make, {}, "b_tau",
                           array_variants(np.full(s.nu, 0.1), huge=False, negated=True, zeros=True,
                                          optional=True))
        yield from combine(target, call, make, {}, "q_posture",
                           array_variants(st["q"], huge=False, optional=True))
        if name == "talos":
            limits = {"contact_limits": True}
            yield from combine(target, f"{call}(contact_limits)", make, limits, "min_normal_force",
                               scalar_variants(10.0, nonnegative=True, huge=False))
            # a number is a bound on every torque (the 0-d variant, 1 N m, is infeasible: the
            # tight case below), inf no bound
            bounds = [(c, lab, val, True if lab == "+inf at [0]" else ok)
                      for c, lab, val, ok in array_variants(np.full(s.nu, 1e3), huge=False,
                                                            negated=False, zeros=False,
                                                            optional=True, number=True)
                      if lab != "0-d"]
            yield from combine(target, f"{call}(contact_limits)", make, limits, "torque_limits",
                               bounds)
            for label, kw, ok in (("tight torque limits", {"torque_limits": 1.0}, None),
                                  ("a large least normal force", {"min_normal_force": 1e4}, None),
                                  ("limits on, defaults", {}, True)):
                yield Case("control" if ok else "out of range", target, f"{call}({label})", ok,
                           ("limits", "torque_limits", "min_normal_force"),
                           run=lambda make=make, kw=kw: make(contact_limits=True, **kw))


# --- WholeBodyController methods ---------------------------------------------------------------------
def _methods() -> Iterator[Case]:
    target = "WholeBodyController methods"
    for name in ("three_arms", "talos"):
        s, st = system(name), state(name)
        call = f"WholeBodyController({name})"

        def step(s=s, **kw):
            return step_answer(WholeBodyController(s), **kw)

        for arg in st:
            if arg == "q" and s.has_floating_base:  # a quaternion of norm 2 is not a rotation
                variants = list(array_variants(st["q"], huge=False))
                q_bad = st["q"].copy()
                q_bad[3:7] *= 2.0
                variants.append(("out of range", "base quaternion of norm 2", q_bad, False))
            elif arg in ("com_des", "vcom_des", "acom_des"):  # None: zero; com_des None: no
                # CoM task, which is an error while vcom_des and acom_des are given
                variants = [(c, lab, val, False if (arg, lab) == ("com_des", "None") else ok)
                            for c, lab, val, ok in array_variants(st[arg], huge=False,
                                                                  optional=True)]
            else:
                variants = vary(st[arg])
            yield from combine(target, f"{call}.step", step, st, arg, variants)

        def try_step(s=s, **kw):
            ctrl = WholeBodyController(s)
            status = ctrl.try_step(**kw)
            if status not in SUCCEEDED:
                raise bimanual.InvalidArgumentError(f"q, v: status {status} "
                                                    f"({ctrl.last_report})")
            return checked(ctrl)

        for arg in ("q", "v"):
            yield from combine(target, f"{call}.try_step", try_step, st, arg, vary(st[arg]))

        def try_torque(a, s=s, st=st):
            ctrl = WholeBodyController(s)
            ctrl.step(**st)
            status = ctrl.try_torque(a)
            if status not in SUCCEEDED:
                raise bimanual.InvalidArgumentError(f"a: status {status} ({ctrl.last_report})")
            return {"tau": np.array(ctrl.tau)}

        ctrl = WholeBodyController(s)
        ctrl.step(**st)
        a = np.array(ctrl.a_des)
        yield from combine(target, f"{call}.try_torque", try_torque, {"a": a}, "a",
                           array_variants(a, huge=False))

        def contact_force(j, s=s, st=st):
            ctrl = WholeBodyController(s)
            ctrl.step(**st)
            return {"force": np.array(ctrl.contact_force(j)), "offset": float(ctrl.contact_offset(j))}

        if s.world_contacts:
            labels = set()  # int_variants(minimum=0) yields -1 twice
            variants = [x for x in int_variants(0, minimum=0)
                        if not (x[1] in labels or labels.add(x[1]))]
            yield from combine(target, f"{call}.contact_force", contact_force, {"j": 0}, "j",
                               variants)
            yield Case("out of range", target, f"{call}.contact_force(j=len)", False, ("j",),
                       run=lambda contact_force=contact_force, n=len(s.world_contacts):
                       contact_force(n))

        def before_step(s=s):
            ctrl = WholeBodyController(s)
            status = ctrl.try_torque(np.zeros(s.nv))
            if status not in SUCCEEDED:
                raise bimanual.InvalidArgumentError(str(ctrl.last_report))
            return {"tau": np.array(ctrl.tau)}

        yield Case("call order", target, f"{call}.try_torque before a step", False,
                   ("step", "terms", "state", "a"), run=before_step)


def cases(rng: np.random.Generator) -> list:
    """Every case of this module (the rng is not needed: the states are fixed)."""
    del rng
    return [*_contact_list(), *_settings(), *_methods()]
