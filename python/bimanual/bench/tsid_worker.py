"""Times TSID on one bench workload, inside TSID's own virtual environment.

    python -I tsid_worker.py JOB.json OUT.json

A plain script, run by :func:`bimanual.bench.methods.time_tsid_python` with the interpreter of
that environment (``bimanual bench --setup-tsid``): TSID's wheels pin a Pinocchio other than
bimanual's, so bimanual cannot be imported there, and this file imports only the standard
library, numpy, and that environment's pinocchio and tsid.

JOB holds the URDF, the joints to lock, bimanual's joint names (checked against the reduced
model), the two hand frames, the states (q, v and the controller's a_des) and the repeats. Both
hands become rigid Contact6d (fixed in the world, friction pyramids) and a joint-posture task
tracks a_des, solved by eiquadprog-fast; with "tau_bounds" in JOB, |tau_i| <= bound_i as TSID's
actuation bounds. A JOB with "floating_base" (bimanual.bench.whole_body.tsid_whole_body_job) is
a standing robot instead: TSID's floating-base formulation (time_tsid_floating). OUT receives the per-step times in nanoseconds (whole
step, and the solve after computeProblemData), the failed solves, the problem sizes and the
versions.
"""

from __future__ import annotations

import gc
import importlib.metadata as md
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np


def _tsid():
    try:
        import tsid
        tsid.InverseDynamicsFormulationAccForce  # noqa: B018  (wheels without __init__)
    except (ImportError, AttributeError):
        import tsid.tsid_pywrap as tsid  # TSID 1.7.1's wheel has no package __init__
    return tsid


def time_tsid(in_path: str, out_path: str) -> None:
    import pinocchio as pin

    tsid = _tsid()
    job = json.loads(Path(in_path).read_text())
    if job.get("floating_base"):
        return time_tsid_floating(job, out_path)
    full = pin.buildModelFromUrdf(job["urdf"])
    locked = [full.getJointId(n) for n in job["locked_joints"]]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    names = list(model.names)[1:]
    if names != job["joint_names"]:
        raise RuntimeError(f"TSID's reduced model has joints {names}, bimanual's {job['joint_names']}")
    robot = tsid.RobotWrapper(model, tsid.FIXED_BASE_SYSTEM, False)
    formulation = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
    q0 = np.array(job["states"][0]["q"])
    v0 = np.zeros(robot.nv)
    formulation.computeProblemData(0.0, q0, v0)
    data = formulation.data()
    half = 0.03  # [m] a 6 cm square contact surface in each hand frame
    points = np.array([[half, half, -half, -half], [half, -half, half, -half], [0, 0, 0, 0.0]])
    contacts = []
    for frame in job["frames"]:
        c = tsid.Contact6d(f"contact_{frame}", robot, frame, points, np.array([0, 0, 1.0]),
                           1.0, 0.0, 1.0e4)
        c.setKp(np.zeros(6))
        c.setKd(np.zeros(6))
        c.setReference(robot.framePosition(data, robot.model().getFrameId(frame)))
        formulation.addRigidContact(c, 1e-5)
        contacts.append(c)
    if job.get("tau_bounds") is not None:  # the torque bounds of limits_binding_cpp
        bounds = np.array(job["tau_bounds"])
        actuation = tsid.TaskActuationBounds("actuation", robot)
        actuation.setBounds(-bounds, bounds)
        formulation.addActuationTask(actuation, 1.0, 0, 0.0)
    posture = tsid.TaskJointPosture("posture", robot)
    posture.setKp(np.zeros(robot.nv))
    posture.setKd(np.zeros(robot.nv))
    formulation.addMotionTask(posture, 1.0, 1, 0.0)
    sample = tsid.TrajectorySample(robot.nv)
    solver = tsid.SolverHQuadProgFast("eiquadprog-fast")
    solver.resize(formulation.nVar, formulation.nEq, formulation.nIn)
    states = [(np.array(s["q"]), np.array(s["v"]), np.array(s["a_des"])) for s in job["states"]]

    def step(st):
        q, v, a_des = st
        sample.value(q)
        sample.derivative(v)
        sample.second_derivative(a_des)
        posture.setReference(sample)
        hqp = formulation.computeProblemData(0.0, q, v)
        t1 = time.perf_counter_ns()
        sol = solver.solve(hqp)
        return formulation.getActuatorForces(sol), t1, sol.status

    _time_and_write(step, states, job["repeats"], formulation, pin.__version__, out_path)


def _time_and_write(step, states, repeats, formulation, pin_version, out_path, extra=None):
    """One warm-up pass, then `repeats` timed passes (garbage collector off); writes OUT."""
    for st in states:
        step(st)
    whole, solve, failed = [], [], 0
    gc.disable()
    for _ in range(repeats):
        for st in states:
            t0 = time.perf_counter_ns()
            _, t1, status = step(st)
            t2 = time.perf_counter_ns()
            whole.append(t2 - t0)
            solve.append(t2 - t1)
            failed += status != 0
    gc.enable()
    Path(out_path).write_text(json.dumps({
        "whole_ns": whole, "solve_ns": solve, "failed": failed,
        "n_var": formulation.nVar, "n_eq": formulation.nEq, "n_in": formulation.nIn,
        "tsid": md.version("tsid"), "pin": pin_version,
        "python": platform.python_version(), **(extra or {})}))


def time_tsid_floating(job: dict, out_path: str) -> None:
    """TSID's floating-base formulation of a standing robot with a box in its hands: a free-flyer
    RobotWrapper, the world contacts as rigid contacts (Contact6d on the soles' corners,
    ContactPoint for point contacts; zero gains: J a + Jdot v = 0, as bimanual's level 1),
    a CoM task, both hands as SE3 tasks (world-aligned) tracking the object's reference through
    the grasps, and a posture task, all weighted at priority 1, eiquadprog-fast. The hands hold
    nothing: TSID has no free object."""
    import pinocchio as pin

    tsid = _tsid()
    full = pin.buildModelFromUrdf(job["urdf"], pin.JointModelFreeFlyer())
    q_lock = pin.neutral(full)
    locked = []
    for name, value in job["locked_values"].items():
        j = full.getJointId(name)
        q_lock[full.joints[j].idx_q] = value
        locked.append(j)
    model = pin.buildReducedModel(full, locked, q_lock)
    names = list(model.names)[1:]
    if names != job["joint_names"]:
        raise RuntimeError(f"TSID's reduced model has joints {names}, bimanual's {job['joint_names']}")
    robot = tsid.RobotWrapper(model, tsid.FLOATING_BASE_SYSTEM, False)
    formulation = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
    states = [(np.array(s["q"]), np.array(s["v"]), s) for s in job["states"]]
    q0 = states[0][0]
    formulation.computeProblemData(0.0, q0, np.zeros(robot.nv))
    data = formulation.data()
    normal = np.array([0.0, 0.0, 1.0])
    contacts = []  # the formulation holds references: keep the objects alive
    for c in job["contacts"]:
        if c["point"]:
            contact = tsid.ContactPoint(f"contact_{c['frame']}", robot, c["frame"], normal,
                                        c["friction"], 0.0, 1.0e4)
            contact.useLocalFrame(False)
        else:
            hx, hy = c["half_lengths"]
            corners = np.array([[hx, hx, -hx, -hx], [hy, -hy, hy, -hy], [0.0, 0.0, 0.0, 0.0]])
            contact = tsid.Contact6d(f"contact_{c['frame']}", robot, c["frame"], corners, normal,
                                     c["friction"], 0.0, 1.0e4)
        contact.setKp(np.zeros(contact.n_motion))
        contact.setKd(np.zeros(contact.n_motion))
        contact.setReference(robot.framePosition(data, robot.model().getFrameId(c["frame"])))
        formulation.addRigidContact(contact, 1e-5)
        contacts.append(contact)
    g = job["gains"]
    com = tsid.TaskComEquality("com", robot)
    com.setKp(g["com_kp"] * np.ones(3))
    com.setKd(g["com_kd"] * np.ones(3))
    formulation.addMotionTask(com, 1.0, 1, 0.0)
    hands = []
    for frame in job["frames"]:
        task = tsid.TaskSE3Equality(f"hand_{frame}", robot, frame)
        task.setKp(g["hand_kp"] * np.ones(6))
        task.setKd(g["hand_kd"] * np.ones(6))
        task.useLocalFrame(False)
        formulation.addMotionTask(task, 1.0, 1, 0.0)
        hands.append(task)
    posture = tsid.TaskJointPosture("posture", robot)
    posture.setKp(g["posture_kp"] * np.ones(robot.na))
    posture.setKd(g["posture_kd"] * np.ones(robot.na))
    formulation.addMotionTask(posture, 1e-3, 1, 0.0)
    posture_ref = tsid.TrajectorySample(robot.na)
    posture_ref.value(np.array(job["q_posture"])[7:])
    posture_ref.derivative(np.zeros(robot.na))
    posture_ref.second_derivative(np.zeros(robot.na))
    posture.setReference(posture_ref)
    com_ref = tsid.TrajectorySample(3)
    hand_refs = [tsid.TrajectorySample(12, 6) for _ in hands]
    # the references as TSID's samples, before the timing (a controller gets them from its planner)
    refs = []
    for _, _, s in states:
        hs = []
        for h in s["hands"]:
            T = np.array(h["pose"])
            hs.append((tsid.SE3ToVector(pin.SE3(T[:3, :3], T[:3, 3])), np.array(h["velocity"]),
                       np.array(h["acceleration"])))
        refs.append((np.array(s["com"]), np.array(s["vcom"]), np.array(s["acom"]), hs))
    solver = tsid.SolverHQuadProgFast("eiquadprog-fast")
    solver.resize(formulation.nVar, formulation.nEq, formulation.nIn)
    timed = [(q, v, r) for (q, v, _), r in zip(states, refs)]

    def step(st):
        q, v, (c, vc, ac, hs) = st
        com_ref.value(c)
        com_ref.derivative(vc)
        com_ref.second_derivative(ac)
        com.setReference(com_ref)
        for task, sample, (pos, vel, acc) in zip(hands, hand_refs, hs):
            sample.value(pos)
            sample.derivative(vel)
            sample.second_derivative(acc)
            task.setReference(sample)
        hqp = formulation.computeProblemData(0.0, q, v)
        t1 = time.perf_counter_ns()
        sol = solver.solve(hqp)
        return formulation.getActuatorForces(sol), t1, sol.status

    _time_and_write(step, timed, job["repeats"], formulation, pin.__version__, out_path,
                    {"n_actuated": robot.na})


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(f"usage: python {Path(__file__).name} JOB.json OUT.json")
    time_tsid(sys.argv[1], sys.argv[2])
