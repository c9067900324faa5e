"""Build a bimanual system from a pinocchio.Model held in Python, and time the hand-over.

    python examples/pinocchio_interop.py

The model crosses into the C++ core once, as Pinocchio's Boost text archive; the control loop
never touches Python objects.
"""

import time

import numpy as np
import pinocchio

import bimanual

reference = bimanual.baxter_box_system()
model = bimanual.to_pinocchio(reference)            # a pinocchio.Model, e.g. one you already have
assert isinstance(model, pinocchio.Model)

start = time.perf_counter()
system = bimanual.from_pinocchio(model, "right_gripper", "left_gripper", bimanual.TaskSpace.SPATIAL,
                                 reference.object)
elapsed = time.perf_counter() - start
print(f"from_pinocchio: {model.nv} DoF, {len(model.frames)} frames, "
      f"archive {len(model.saveToString()) / 1e3:.0f} kB, took {elapsed * 1e3:.1f} ms")

q = reference.reference_configuration
a, b = bimanual.Controller(reference), bimanual.Controller(system)
a.compute_terms(q, np.zeros(model.nv))
b.compute_terms(q, np.zeros(model.nv))
print("same mass matrix:", np.allclose(a.terms()["M"], b.terms()["M"], atol=1e-14))
