"""Valid systems, states and references from which the cases are made, and the answer checks.

Everything here is built once in the parent process (``warm``); the worker processes inherit it
by fork, so a case costs its own call only. The states are constraint-consistent ([Shahbazi]
eq. (6): J_g v = 0), so a valid call has no reason to fail.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

import bimanual
from cases import WrongAnswer

#: Relative tolerance of the closure check J_g a_des + Jdot_g v = 0 on an accepted answer.
CLOSURE_RTOL = 1e-6

#: The exact singularity of the paper's system: arm a stretched ([Shahbazi] section IV).
PAPER_SINGULAR_Q = np.array([np.pi / 2, 0.0, 0.0, 2 * np.pi / 3, -np.pi / 3, np.pi / 3])


@lru_cache(maxsize=None)
def system(name: str) -> bimanual.SystemModel:
    """"paper", "authors" (planar, nv = 6, k = 3) or "baxter" (spatial, nv = 14, k = 6)."""
    if name == "baxter":
        return bimanual.baxter_box_system()
    return bimanual.paper_planar_system(name)


def fresh(name: str) -> bimanual.SystemModel:
    """A system that a case may modify (``system`` is shared by every case of the process)."""
    from bimanual.systems import copy_system

    return copy_system(system(name))


@lru_cache(maxsize=None)
def state(name: str):
    """(q, v, pose_des, v_des, vdot_des): the reference configuration, a consistent velocity of
    0.3 rad/s, and a reference 2 cm and 0.05 rad from the current object pose (planar z, or a
    4x4 pose), with small reference velocity and acceleration."""
    s = system(name)
    rng = np.random.default_rng(7)
    q = np.array(s.reference_configuration)  # (nq)
    ctrl = bimanual.Controller(s)
    ctrl.compute_terms(q, np.zeros(s.nv))
    t = ctrl.terms()
    _, _, vt = np.linalg.svd(t["J_g"])
    N = vt[s.k:].T  # (nv, nv - k) null space of J_g
    v = N @ rng.standard_normal(N.shape[1])
    v *= 0.3 / np.linalg.norm(v)
    v_des, vdot_des = 0.1 * rng.standard_normal(s.k), 0.1 * rng.standard_normal(s.k)
    if s.task_space == bimanual.TaskSpace.PLANAR:
        pose_des = t["z_o"] + np.array([0.02, -0.02, 0.05])
    else:
        import pinocchio as pin

        pose_des = np.eye(4)
        pose_des[:3, :3] = pin.exp3(np.array([0.0, 0.05, 0.0])) @ t["R_o"]
        pose_des[:3, 3] = t["p_o"] + np.array([0.02, -0.02, 0.01])
    return q, v, pose_des, v_des, vdot_des


@lru_cache(maxsize=None)
def terms(name: str) -> dict:
    """The controller's terms after one valid step of ``state(name)`` (inputs of the free
    functions: J_g, M_hat, P_qr, a_des, ...)."""
    ctrl = bimanual.Controller(system(name))
    ctrl.step(*state(name))
    out = ctrl.terms()
    out["a_des"] = np.array(ctrl.a_des)
    out["tau"] = np.array(ctrl.tau)
    out["lambda_c"] = np.array(ctrl.lambda_c)
    return out


def rough_system(name: str) -> bimanual.SystemModel:
    """A copy of the system with the rough object of the model-free controller: 1 kg, 0.1 kg m^2,
    midway between the hands (as ``bimanual simulate`` builds it)."""
    s = fresh(name)
    s.object = bimanual.rough_object_midway(s, np.asarray(s.reference_configuration), 1.0,
                                            np.full(3, 0.1))
    return s


def closure_checked(ctrl, forces: str = "lambda_c") -> dict:
    """The answer of a step: tau and lambda_c, after checking that the acceleration the step
    commands closes the chain, J_g a_des + Jdot_g v = 0 (relative to |J_g| |a_des|): a finite
    answer that violates it is wrong, not merely imprecise."""
    t = ctrl.terms()
    a = np.asarray(ctrl.a_des)
    residual = np.abs(t["J_g"] @ a + t["Jdot_g_v"]).max()
    scale = 1.0 + np.abs(t["J_g"]).max() * np.abs(a).max() + np.abs(t["Jdot_g_v"]).max()
    if np.isfinite(residual) and residual > CLOSURE_RTOL * scale:
        raise WrongAnswer(f"|J_g a_des + Jdot_g v| = {residual:.3g} (closure, eq. (6)) with a "
                          f"finite tau")
    return {"tau": np.array(ctrl.tau), forces: np.array(getattr(ctrl, forces))}


def step_answer(ctrl, q, v, pose_des, v_des, vdot_des) -> dict:
    """``ctrl.step`` and its checked answer."""
    ctrl.step(q, v, pose_des, v_des, vdot_des)
    return closure_checked(ctrl)


def step_at_reference(system_model: bimanual.SystemModel, **kw) -> dict:
    """A Controller on the system and one step at its reference configuration, v = 0, holding
    the object where it is: the test that a (possibly odd) model is usable."""
    ctrl = bimanual.Controller(system_model, **kw)
    q = np.asarray(system_model.reference_configuration)
    return hold_step(ctrl, q, np.zeros(system_model.nv))


def hold_step(ctrl, q, v) -> dict:
    """One checked step at (q, v) whose reference is the object's current pose at rest."""
    system_model = ctrl.system
    ctrl.compute_terms(q, v)
    t = ctrl.terms()
    if system_model.task_space == bimanual.TaskSpace.PLANAR:
        pose = t["z_o"]
    else:
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = t["R_o"], t["p_o"]
    return step_answer(ctrl, q, v, pose, np.zeros(system_model.k), np.zeros(system_model.k))


def warm() -> None:
    """Build every shared fixture before the workers fork."""
    for name in ("paper", "authors", "baxter"):
        state(name)
        terms(name)
    import whole_body_cases

    whole_body_cases.warm()
