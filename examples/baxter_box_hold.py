"""Baxter's two arms (n = 14, k = 6) hold a 2 kg box and accelerate it upwards: tau and the wrenches.

    python examples/baxter_box_hold.py
"""

import numpy as np

import bimanual

system = bimanual.baxter_box_system()
q = system.reference_configuration
v = np.zeros(system.nv)
np.set_printoptions(precision=3, suppress=True)

for cost in (bimanual.CostKind.TORQUE, bimanual.CostKind.CONTACT_FORCE):
    controller = bimanual.Controller(system, cost=cost, kp=100.0, kd=20.0)
    controller.compute_terms(q, v)
    pose = np.eye(4)
    pose[:3, :3] = controller.terms()["R_o"]
    pose[:3, 3] = controller.terms()["p_o"]
    vdot_des = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # 1 m/s^2 upwards
    tau = controller.step(q, v, pose, np.zeros(6), vdot_des)
    print(f"cost {cost.name.lower()}")
    print(f"  tau       [N m] = {tau}")
    print(f"  lambda_a  [N, N m] = {controller.lambda_a}")
    print(f"  lambda_b  [N, N m] = {controller.lambda_b}")
    print(f"  |squeeze| = {np.linalg.norm(controller.lambda_s):.3f}")
