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
actuation bounds. OUT receives the per-step times in nanoseconds (whole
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


def time_tsid(in_path: str, out_path: str) -> None:
    import pinocchio as pin

    try:
        import tsid
        tsid.InverseDynamicsFormulationAccForce  # noqa: B018  (wheels without __init__)
    except (ImportError, AttributeError):
        import tsid.tsid_pywrap as tsid  # TSID 1.7.1's wheel has no package __init__

    job = json.loads(Path(in_path).read_text())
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

    for st in states:
        step(st)
    whole, solve, failed = [], [], 0
    gc.disable()
    for _ in range(job["repeats"]):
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
        "tsid": md.version("tsid"), "pin": pin.__version__,
        "python": platform.python_version()}))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(f"usage: python {Path(__file__).name} JOB.json OUT.json")
    time_tsid(sys.argv[1], sys.argv[2])
