"""The paper's planar system at q0: grasp placements, then tau and lambda holding the object still.

    python examples/paper_planar_q0.py [paper|authors]
"""

import sys

import numpy as np

import bimanual

variant = sys.argv[1] if len(sys.argv) > 1 else "paper"
system = bimanual.paper_planar_system(variant)
q0 = system.reference_configuration
np.set_printoptions(precision=4, suppress=True)


def planar(T):
    return np.array([T[0, 3], T[1, 3], np.degrees(np.arctan2(T[1, 0], T[0, 0]))])


obj = system.object
print(f"variant {variant}: q0 = {q0}")
print(f"grasp_a (x [m], y [m], angle [deg]) in the object frame = {planar(obj.grasp_a)}")
print(f"grasp_b (x [m], y [m], angle [deg]) in the object frame = {planar(obj.grasp_b)}")

controller = bimanual.Controller(system)  # minimum 1/2 tau^T tau, eq. (13) with W = I
tau = controller.step(q0, np.zeros(6), np.array([0.0, 0.9, 0.0]), np.zeros(3), np.zeros(3))
terms = controller.terms()
print(f"p_o/a = {terms['p_oa'][:2]}, p_o/b = {terms['p_ob'][:2]}  [m]")
print(f"tau      = {tau}  [N m]")
print(f"lambda_a = {controller.lambda_a}  [N, N, N m]")
print(f"lambda_b = {controller.lambda_b}  [N, N, N m]")
