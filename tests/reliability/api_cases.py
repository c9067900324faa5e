"""Cases of the free functions, the Controller (construction, every method, the call order),
ObjectReference and the ModelFreeController (the singular configurations: ``singular_cases``).

Each valid argument comes from ``fixtures`` (a constraint-consistent state of the paper's planar
system or of Baxter); ``cases.combine`` replaces one argument at a time by its variants. A step's
answer is checked for the closure of the chain (``fixtures.closure_checked``), so an accepted
answer that violates eq. (6) counts as wrong, not as success.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

import bimanual
import fixtures as fx
from bimanual import Controller, CostKind, InitialEstimate, ModelFreeController, ObjectReference
from cases import Case, Variant, array_variants, combine, int_variants, scalar_variants

TORQUE, CONTACT = CostKind.TORQUE, CostKind.CONTACT_FORCE


def enum_variants(valid, other) -> Iterator[Variant]:
    """An enum argument: the valid member, its int, its name, None, a member of another enum."""
    yield "control", "valid", valid, True
    yield "wrong type", "int", int(valid.value), None  # Python's IntEnum habit: either
    yield "wrong type", "name as str", valid.name, False
    yield "wrong type", "None", None, False
    yield "wrong type", f"{type(other).__name__}.{other.name}", other, False


def object_variants(valid, what: str) -> Iterator[Variant]:
    """An object argument (a system, a reference): the valid one, then things that are not it."""
    yield "control", "valid", valid, True
    yield "wrong type", "None", None, False
    yield "wrong type", "str", what, False
    yield "wrong type", "ObjectModel()", bimanual.ObjectModel(), False
    yield "wrong type", "int", 1, False


def lossy_float32(variants: Iterator[Variant]) -> Iterator[Variant]:
    """float32 rounds a rotation by ~1e-8, which a strict rotation test may refuse: either."""
    for category, label, value, valid in variants:
        yield category, label, value, None if label == "float32" else valid


def rotation_variants(R: np.ndarray, optional: bool = False) -> Iterator[Variant]:
    """A rotation matrix: the generic variants, then matrices that are not rotations. optional:
    the argument has a default, so None may mean it (either)."""
    for category, label, value, valid in lossy_float32(
            array_variants(R, huge=False, negated=False, zeros=False, square=True)):
        yield category, label, value, None if optional and label == "None" else valid
    yield "out of range", "scaled by 2", 2.0 * R, False
    yield "out of range", "reflection", R @ np.diag([1.0, 1.0, -1.0]), False
    yield "out of range", "sheared", R + np.triu(np.full((3, 3), 0.1), 1), False


def pose_variants(T: np.ndarray) -> Iterator[Variant]:
    """A 4x4 homogeneous pose: the generic variants, a rotation block that is not one, and a
    bottom row that is not (0, 0, 0, 1)."""
    yield from lossy_float32(array_variants(T, huge=False, square=True))
    for label, bad in (("rotation scaled by 2", np.diag([2.0, 2.0, 2.0, 1.0]) @ T),
                       ("bottom row (1, 1, 1, 1)", np.vstack([T[:3], np.ones(4)]))):
        yield "out of range", label, bad, False


def spd_variants(W: np.ndarray, free_shape: bool = False, optional: bool = False) -> Iterator[Variant]:
    """A symmetric positive definite weight: generic variants, a non-symmetric and an
    indefinite matrix. optional: None means the default (the identity)."""
    yield from array_variants(W, negated=False, zeros=False, square=True, free_shape=free_shape,
                              optional=optional)
    n = W.shape[0]
    yield "out of range", "non-symmetric", W + np.triu(np.ones((n, n)), 1), False
    yield "out of range", "indefinite", W - 2.0 * np.eye(n) * np.abs(W).max(), False


def kd_variants() -> Iterator[Variant]:
    """The object damping gain: kd = 0 is allowed by the scenario schema while the core asks for
    a positive definite kd, so 0 may go either way."""
    for category, label, value, valid in scalar_variants(20.0, positive=True, huge=False):
        yield category, label, value, None if label == "0" else valid


def prefixed(prefix: str, variants: Iterator[Variant]) -> Iterator[Variant]:
    for category, label, value, valid in variants:
        yield category, f"{prefix} {label}", value, valid


def vary(x: np.ndarray) -> Iterator[Variant]:
    """Variants of a physical array (q, v, a reference): 1e300 must be rejected by name; a
    (4, 4) array is a pose."""
    return pose_variants(x) if np.shape(x) == (4, 4) else array_variants(x, huge=False)


def _free_functions() -> Iterator[Case]:
    t, s = fx.terms("paper"), fx.system("paper")
    J_g, M_hat = t["J_g"], t["M_hat"]  # (k, nv), (nv, nv)
    target = "free functions"

    def ppi(J_g):
        return bimanual.projector_pseudo_inverse(J_g)

    yield from combine(target, "projector_pseudo_inverse", ppi, {"J_g": J_g}, "J_g",
                       array_variants(J_g, zeros=None, free_shape=True))

    def pdc(J_g, M_hat):
        return bimanual.projector_dynamically_consistent(J_g, M_hat)

    valid, both = {"J_g": J_g, "M_hat": M_hat}, ("J_g", "M_hat")
    yield from combine(target, "projector_dynamically_consistent", pdc, valid, "J_g",
                       array_variants(J_g, zeros=False, free_shape=True), ("J_g", "singular"), both)
    yield from combine(target, "projector_dynamically_consistent", pdc, valid, "M_hat",
                       spd_variants(M_hat, free_shape=True), shape_expect=both)

    def wpi(A, W):
        return bimanual.weighted_pseudo_inverse(A, W)

    valid, both = {"A": J_g, "W": M_hat}, ("A", "W")
    yield from combine(target, "weighted_pseudo_inverse", wpi, valid, "A",
                       array_variants(J_g, zeros=None, free_shape=True), shape_expect=both)
    yield from combine(target, "weighted_pseudo_inverse", wpi, valid, "W",
                       spd_variants(M_hat, free_shape=True), shape_expect=both)

    def twp(**kw):
        return bimanual.torque_with_projector(**kw)

    nu = s.nu
    valid = {"P": t["P_qr"], "S": np.asarray(s.actuation), "M_hat": M_hat, "h_hat": t["h_hat"],
             "a": t["a_des"], "W": np.eye(nu), "tau0": np.full(nu, 0.1)}
    # eq. (10) is algebra in M_hat and S: an M_hat that is not a mass matrix, or S = 0, has an
    # answer; a rejection must name them
    domains = {"P": dict(zeros=None), "S": dict(zeros=None), "M_hat": dict(negated=None, zeros=None),
               "h_hat": {},
               "a": {}, "W": None, "tau0": dict(negated=True, zeros=True)}
    for name, domain in domains.items():
        variants = (spd_variants(valid[name], free_shape=True) if domain is None
                    else array_variants(valid[name], free_shape=True, **domain))
        yield from combine(target, "torque_with_projector", twp, valid, name, variants,
                           shape_expect=tuple(valid))

    def gm(task_space, p_oa, p_ob):
        return bimanual.grasp_matrix(task_space, p_oa, p_ob)

    valid = {"task_space": bimanual.TaskSpace.PLANAR, "p_oa": t["p_oa"], "p_ob": t["p_ob"]}
    yield from combine(target, "grasp_matrix", gm, valid, "task_space",
                       enum_variants(bimanual.TaskSpace.PLANAR, CostKind.TORQUE))
    for name in ("p_oa", "p_ob"):
        yield from combine(target, "grasp_matrix", gm, valid, name, array_variants(valid[name]))

    def fs(G_o, lambda_c, rank_tolerance=1e-9):
        return bimanual.force_split(G_o, lambda_c, rank_tolerance=rank_tolerance)

    valid = {"G_o": t["G_o"], "lambda_c": t["lambda_c"]}
    both = ("G_o", "lambda_c")
    yield from combine(target, "force_split", fs, valid, "G_o", array_variants(t["G_o"], zeros=False),
                       ("G_o", "rank"), both)
    yield from combine(target, "force_split", fs, valid, "lambda_c", array_variants(t["lambda_c"]),
                       shape_expect=both)
    yield from combine(target, "force_split", fs, valid, "rank_tolerance",
                       scalar_variants(1e-9, positive=True))

    def log3(R):
        return bimanual.log3(R)

    R = fx.terms("baxter")["R_o"]
    yield from combine(target, "log3", log3, {"R": R}, "R", rotation_variants(R))

    def rom(system, q, mass, inertia_diagonal, rotation=np.eye(3)):
        o = bimanual.rough_object_midway(system, q, mass, inertia_diagonal, rotation)
        return {"mass": o.mass, "inertia": o.inertia, "grasp_a": o.grasp_a, "grasp_b": o.grasp_b}

    valid = {"system": s, "q": np.asarray(s.reference_configuration), "mass": 1.0,
             "inertia_diagonal": np.full(3, 0.1), "rotation": np.eye(3)}
    name = "rough_object_midway"
    yield from combine(target, name, rom, valid, "system", object_variants(s, "paper"))
    yield from combine(target, name, rom, valid, "q", array_variants(valid["q"], huge=False))
    yield from combine(target, name, rom, valid, "mass", scalar_variants(1.0, positive=True, huge=False))
    inertia = array_variants(valid["inertia_diagonal"], huge=False, negated=False, zeros=False)
    yield from combine(target, name, rom, valid, "inertia_diagonal", inertia)
    yield Case("impossible model", target, f"{name}(inertia_diagonal=triangle violated [0.1, 0.1, 1])",
               False, ("inertia_diagonal", "inertia", "triangle"),
               run=lambda: rom(**{**valid, "inertia_diagonal": np.array([0.1, 0.1, 1.0])}))
    yield from combine(target, name, rom, valid, "rotation", rotation_variants(np.eye(3), optional=True))


def _controller_settings() -> Iterator[Case]:
    """Controller(system, **settings) then one checked step: a bad setting accepted at
    construction may only show in the step."""
    target = "Controller(...)"
    for name, cost in (("paper", TORQUE), ("paper", CONTACT), ("baxter", TORQUE)):
        s, state = fx.system(name), fx.state(name)
        call = f"Controller({name}, {cost.name.lower()})"

        def make(s=s, state=state, **kw):
            return fx.step_answer(Controller(s, **kw), *state)

        base = {"cost": cost}
        if cost == TORQUE:
            yield from combine(target, call, make, base, "W_tau",
                               spd_variants(np.eye(s.nu), optional=True))
            yield from combine(target, call, make, base, "b_tau",
                               array_variants(np.full(s.nu, 0.1), huge=False, negated=True, zeros=True,
                                              optional=True))
        else:
            yield from combine(target, call, make, base, "W_lambda",
                               spd_variants(np.eye(2 * s.k), optional=True))
        for gain, value in (("kp", 100.0), ("kd", 20.0)):
            variants = scalar_variants(value, positive=True, huge=False) if gain == "kp" else kd_variants()
            yield from combine(target, call, make, base, gain, variants)
            matrix = array_variants(value * np.eye(s.k), huge=False, negated=False,
                                    zeros=False if gain == "kp" else None, square=True, number=True)
            yield from combine(target, call, make, base, gain, prefixed("matrix", matrix))
        tolerance = scalar_variants(1e-9, positive=True)
        yield from combine(target, call, make, base, "rank_tolerance", tolerance)
        yield Case("out of range", target, f"{call}(rank_tolerance=1.5)", False, ("rank_tolerance",),
                   run=lambda make=make, cost=cost: make(cost=cost, rank_tolerance=1.5))
        if cost == TORQUE:
            yield from combine(target, call, make, {}, "cost", enum_variants(TORQUE, bimanual.TaskSpace.PLANAR))
        if name == "paper" and cost == TORQUE:
            def make_system(system):
                return fx.step_answer(Controller(system), *fx.state("paper"))

            yield from combine(target, "Controller", make_system, {}, "system", object_variants(s, name))
    s, state = fx.system("baxter"), fx.state("baxter")

    def posture(**kw):
        return fx.step_answer(Controller(s, **kw), *state)

    base = {"posture_kp": 25.0, "posture_kd": 10.0}
    for gain in ("posture_kp", "posture_kd"):
        yield from combine(target, "Controller(baxter, posture)", posture, base, gain,
                           scalar_variants(base[gain], nonnegative=True, huge=False))
    yield from combine(target, "Controller(baxter, posture)", posture, base, "q_posture",
                       array_variants(state[0], huge=False, optional=True))


def _controller_limits() -> Iterator[Case]:
    """The squeeze setpoint, the torque limits and the contact models of Controller(...), and
    SurfaceContact(...): bad values are refused by name; valid ones give a checked step (with a
    tight torque limit, a constrained or relaxed one)."""
    target = "Controller(...)"
    for name in ("paper", "baxter"):
        s, state = fx.system(name), fx.state(name)
        call = f"Controller({name}, limits)"
        nu, k = s.nu, s.k

        def make(s=s, state=state, **kw):
            return fx.step_answer(Controller(s, **kw), *state)

        def contact(**kw):
            return bimanual.SurfaceContact(**kw)

        for label, kw, ok, expect in (
                ("squeeze 20 N", {"squeeze_des": 20.0}, True, ()),
                ("all coordinates", {"squeeze_des": [5.0] + [0.0] * (k - 1)}, True, ()),
                ("more than k", {"squeeze_des": [1.0] * (k + 1)}, False, ("squeeze_des",)),
                ("empty", {"squeeze_des": []}, False, ("squeeze_des",)),
                ("nan", {"squeeze_des": [np.nan]}, False, ("squeeze_des",)),
                ("1e300", {"squeeze_des": [1e300]}, False, ("squeeze_des",)),
                ("a string", {"squeeze_des": "20"}, False, ("squeeze_des",)),
                ("generous", {"torque_limits": np.full(nu, 1e4)}, True, ()),
                ("tight", {"torque_limits": 1.0}, True, ()),
                ("tight, no relaxation", {"torque_limits": 1e-3, "relax": False}, False,
                 ("limits",)),
                ("lower and upper", {"torque_limits": np.vstack([-np.full(nu, 1e4), np.full(nu, 1e4)])},
                 True, ()),
                ("one inf", {"torque_limits": np.r_[np.inf, np.full(nu - 1, 1e4)]}, True, ()),
                ("wrong size", {"torque_limits": np.ones(nu + 1)}, False, ("torque_limits",)),
                ("negative", {"torque_limits": -1.0}, False, ("torque_limits",)),
                ("nan", {"torque_limits": np.full(nu, np.nan)}, False, ("torque_limits",)),
                ("1e300", {"torque_limits": np.full(nu, 1e300)}, False, ("torque_limits",)),
                ("a string", {"torque_limits": "urdf"}, False, ("torque_limits",)),
                ("pads", {"contact_a": contact(), "contact_b": contact(f_min=1.0)}, True, ()),
                ("pads and limits", {"contact_a": contact(), "contact_b": contact(),
                                     "torque_limits": np.full(nu, 1e4), "squeeze_des": 10.0}, True, ()),
                ("not a contact", {"contact_a": "surface"}, False, ("contact_a",)),
                ("an object model", {"contact_b": bimanual.ObjectModel()}, False, ("contact_b",))):
            category = "control" if ok else ("wrong type" if "string" in label or "not" in label
                                             or "object" in label else "out of range")
            arg = next(iter(kw))
            yield Case(category, target, f"{call}({arg}: {label})", ok, expect,
                       run=lambda make=make, kw=kw: make(**kw))
    for label, kw, expect in (("mu < 0", {"mu": -1.0}, "mu"), ("mu nan", {"mu": np.nan}, "mu"),
                              ("half_x 0", {"half_x": 0.0}, "half_x"),
                              ("half_y inf", {"half_y": np.inf}, "half_y"),
                              ("f_min > f_max", {"f_min": 5.0, "f_max": 1.0}, "f_max"),
                              ("f_min < 0", {"f_min": -1.0}, "f_min"),
                              ("offset nan", {"offset": np.nan}, "offset"),
                              ("mu 1e300", {"mu": 1e300}, "mu"), ("mu a string", {"mu": "0.6"}, "mu")):
        yield Case("out of range", "SurfaceContact(...)", f"SurfaceContact({label})", False, (expect,),
                   run=lambda kw=kw: bimanual.SurfaceContact(**kw).mu)


def _controller_methods() -> Iterator[Case]:
    target = "Controller methods"
    names = ("q", "v", "pose_des", "v_des", "vdot_des")
    for name, cost in (("paper", TORQUE), ("paper", CONTACT), ("baxter", TORQUE)):
        s, state = fx.system(name), fx.state(name)
        valid = dict(zip(names, state))
        planar = s.task_space == bimanual.TaskSpace.PLANAR
        call = f"Controller({name}, {cost.name.lower()})"

        def step(s=s, cost=cost, **kw):
            return fx.step_answer(Controller(s, cost=cost), **kw)

        for arg in names:
            yield from combine(target, f"{call}.step", step, valid, arg, vary(valid[arg]))
        if cost == CONTACT:
            continue

        def compute_terms(q, v, s=s):
            ctrl = Controller(s)
            ctrl.compute_terms(q, v)
            return ctrl.terms()

        qv = {"q": valid["q"], "v": valid["v"]}
        for arg in ("q", "v"):
            yield from combine(target, f"{call}.compute_terms", compute_terms, qv, arg,
                               vary(valid[arg]))

        def step_reference(q, v, pose_des, v_des, vdot_des, s=s, planar=planar):
            make = ObjectReference.planar if planar else ObjectReference.spatial
            ctrl = Controller(s)
            ctrl.step_reference(q, v, make(pose_des, v_des, vdot_des))
            return fx.closure_checked(ctrl)

        kind = "planar" if planar else "spatial"
        for arg in ("pose_des", "v_des", "vdot_des"):
            yield from combine(target, f"{call}.step_reference(ObjectReference.{kind})", step_reference,
                               valid, arg, vary(valid[arg]))
        if name != "paper":
            continue
        yield from _split_methods(s, valid, call, target)


def _split_methods(s, valid, call, target) -> Iterator[Case]:
    """compute_robot_terms, step_from_robot_terms, desired_acceleration, torque, and the order in
    which they may be called."""
    def robot_terms(q, v):
        ctrl = Controller(s)
        ctrl.compute_robot_terms(q, v)
        return {k: ctrl.terms()[k] for k in ("M", "h", "J_a", "J_b", "J")}

    qv = {"q": valid["q"], "v": valid["v"]}
    for arg in ("q", "v"):
        yield from combine(target, f"{call}.compute_robot_terms", robot_terms, qv, arg,
                           vary(valid[arg]))

    def after(first: str, method: str, **kw):
        ctrl = Controller(s)
        if first:
            getattr(ctrl, first)(valid["q"], valid["v"])
        answer = getattr(ctrl, method)(**kw)
        return fx.closure_checked(ctrl) if method != "desired_acceleration" else answer

    reference = {k: valid[k] for k in ("pose_des", "v_des", "vdot_des")}
    for method, first in (("step_from_robot_terms", "compute_robot_terms"),
                          ("desired_acceleration", "compute_terms")):
        for arg in reference:
            yield from combine(target, f"{call}.{method}", lambda method=method, first=first, **kw:
                               after(first, method, **kw), reference, arg, vary(reference[arg]))
    a_des = fx.terms("paper")["a_des"]
    yield from combine(target, f"{call}.torque", lambda a_des: after("compute_terms", "torque", a_des=a_des),
                       {"a_des": a_des}, "a_des", array_variants(a_des, huge=False))
    orders = (("torque", "", {"a_des": a_des}, ("compute_terms",)),
              ("desired_acceleration", "", reference, ("compute_terms",)),
              ("step_from_robot_terms", "", reference, ("compute_robot_terms",)),
              ("torque", "compute_robot_terms", {"a_des": a_des}, ("compute_terms",)))
    for method, first, kw, expect in orders:
        text = f"{call}.{method}() " + (f"after {first} only" if first else "before any compute")
        yield Case("call order", target, text, False, expect,
                   run=lambda method=method, first=first, kw=kw: after(first, method, **kw))
    yield Case("control", target, f"{call}.step_from_robot_terms() after compute_terms", True,
               run=lambda: after("compute_terms", "step_from_robot_terms", **reference))


def _model_free() -> Iterator[Case]:
    target = "ModelFreeController"
    rough = fx.rough_system("paper")
    q, v, pose_des, v_des, vdot_des = fx.state("paper")
    a_measured = np.zeros(rough.nv)
    valid = {"q": q, "v": v, "pose_des": pose_des, "v_des": v_des, "vdot_des": vdot_des,
             "a_measured": a_measured}

    def run(settings: dict, last: dict):
        mf = ModelFreeController(rough, **settings)
        for _ in range(2):  # the estimate exists after delay_steps = 1 period
            mf.step(**valid)
        mf.step(**last)
        return fx.closure_checked(mf, "lambda_predicted")

    def make(**kw):
        return run(kw, valid)

    call = "ModelFreeController(paper)"
    yield from combine(target, call, make, {}, "delay_steps", int_variants(1, bomb=10**8))
    yield from combine(target, call, make, {}, "W_tau", spd_variants(np.eye(rough.nu), optional=True))
    yield from combine(target, call, make, {}, "kp", scalar_variants(100.0, positive=True, huge=False))
    yield from combine(target, call, make, {}, "kd", kd_variants())
    yield from combine(target, call, make, {}, "rank_tolerance", scalar_variants(1e-9, positive=True))
    estimates = [("control", "valid", "zero", True), ("control", "static_hold", "static_hold", True),
                 ("control", "InitialEstimate.STATIC_HOLD", InitialEstimate.STATIC_HOLD, True),
                 ("name", "unknown", "bogus", False), ("name", "empty", "", False),
                 ("wrong type", "int", 1, False), ("wrong type", "None", None, None),
                 ("wrong type", "CostKind.TORQUE", TORQUE, False)]
    yield from combine(target, call, make, {}, "initial_estimate", iter(estimates))

    def with_system(rough_system):
        mf = ModelFreeController(rough_system)
        return mf.step(**valid)

    yield from combine(target, "ModelFreeController", with_system, {}, "rough_system",
                       object_variants(rough, "paper"))

    def step(**kw):
        return run({}, kw)

    for arg, value in valid.items():
        yield from combine(target, f"{call}.step", step, valid, arg, array_variants(value, huge=False))
    yield Case("control", target, f"{call}.reset() then step", True,
               run=lambda: (lambda mf: (mf.step(**valid), mf.reset(), mf.step(**valid))[-1])(
                   ModelFreeController(rough)))


def _estimation() -> Iterator[Case]:
    """The estimators of issue 12 (joint_estimation, wrench_monitor, object_identification) and
    Controller.set_object: every array and number argument, one at a time; an answer must be
    finite."""
    target = "estimators"
    s = fx.system("baxter")
    q, v = fx.state("baxter")[:2]
    nv, n = s.nv, 12
    ones = np.ones(n)

    def fusion(force_noise=0.3, moment_noise=0.02, q_abs=0.1, q_rel=0.1, period=1e-3,
               y=ones, lambda_hat=ones):
        f = bimanual.WrenchFusion(6, force_noise=force_noise, moment_noise=moment_noise,
                                  q_abs=q_abs, q_rel=q_rel, period=period)
        f.reset(np.zeros(n), 1.0)
        f.predict(lambda_hat)
        f.update(y, (True, True))
        return f.state

    for arg, x, kind in (("force_noise", 0.3, "positive"), ("moment_noise", 0.02, "positive"),
                         ("q_abs", 0.1, "positive"), ("q_rel", 0.1, "nonnegative"),
                         ("period", 1e-3, "positive")):
        yield from combine(target, "WrenchFusion", fusion, {}, arg,
                           scalar_variants(x, **{kind: True}, huge=None))
    for arg in ("y", "lambda_hat"):
        yield from combine(target, "WrenchFusion", fusion, {}, arg, array_variants(ones, huge=False))

    pi = bimanual.parameters_from_object(s.object)
    eye = np.eye(n)

    def monitor(alpha=1e-7, y=ones, y_filtered=ones, Sigma_y=eye, lambda_j=ones, Sigma_j=eye,
                w=np.zeros(6), Y=None):
        m = bimanual.WrenchMonitor(6, 1e-3, pi=pi, alpha=alpha)
        Y = np.asarray(bimanual.object_regressor(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3),
                                                 np.zeros(3), [0.0, 0.0, -9.81])) if Y is None else Y
        state = m.update(t=0.0, y=y, y_filtered=y_filtered, Sigma_y=Sigma_y, lambda_j=lambda_j,
                         Sigma_j=Sigma_j, Y=Y, w=w, Sigma_w=np.eye(6))
        return np.array([state["d_a"], state["d_b"], state["d_o"]])

    yield from combine(target, "WrenchMonitor", monitor, {}, "alpha",
                       scalar_variants(1e-7, positive=True, huge=False))
    for arg in ("y", "y_filtered", "lambda_j"):
        yield from combine(target, "WrenchMonitor.update", monitor, {}, arg,
                           array_variants(ones, huge=False))
    for arg in ("Sigma_y", "Sigma_j"):
        # a number (times I) is documented, and a zero covariance of one side is valid while the
        # sum of the two stays positive definite
        variants = ((c, label, value, True if label in ("0-d", "zeros") else ok)
                    for c, label, value, ok in spd_variants(eye))
        yield from combine(target, "WrenchMonitor.update", monitor, {}, arg, variants,
                           expect=(arg, "Sigma_y, Sigma_j"))
    yield from combine(target, "WrenchMonitor.update", monitor, {}, "w",
                       array_variants(np.zeros(6), huge=False))

    def observer(gains=20.0, q=q, v=v, tau=np.zeros(s.nu)):
        o = bimanual.MomentumObserver(s, gains, 1e-3)
        o.reset(q, v)
        o.update(q, v, tau)
        return o.lambda_estimate

    yield from combine(target, "MomentumObserver", observer, {}, "gains",
                       scalar_variants(20.0, positive=True, huge=False))
    for arg, x in (("q", q), ("v", v), ("tau", np.zeros(s.nu))):
        yield from combine(target, "MomentumObserver.update", observer, {}, arg,
                           array_variants(x, huge=False))

    def encoders(noise=1e-5, q_measured=q):
        e = bimanual.JointStateEstimator(nv, 1e-3, noise=noise, jerk_density=10.0)
        e.reset(q)
        e.update(q_measured)
        return e.a

    yield from combine(target, "JointStateEstimator", encoders, {}, "noise",
                       scalar_variants(1e-5, positive=True, huge=None))
    yield from combine(target, "JointStateEstimator.update", encoders, {}, "q_measured",
                       array_variants(q, huge=False))

    R, z3 = np.eye(3), np.zeros(3)
    motion = {"R": R, "v_lin": z3, "omega": z3, "a_lin": z3, "alpha": z3, "gravity": [0.0, 0.0, -9.81]}
    for arg, x in motion.items():
        if arg == "R":
            variants = rotation_variants(R)
        else:
            variants = array_variants(np.asarray(x, dtype=float), huge=False)
        yield from combine(target, "object_regressor", bimanual.object_regressor, motion, arg, variants)

    Y0 = np.asarray(bimanual.object_regressor(**motion))

    def identify(Y=Y0, w=np.zeros(6)):
        idf = bimanual.ObjectIdentifier(s.object)
        idf.update(Y, w)
        return idf.consistent_estimate

    yield from combine(target, "ObjectIdentifier.update", identify, {}, "w",
                       array_variants(np.zeros(6), huge=False))
    yield from combine(target, "ObjectIdentifier.update", identify, {}, "Y",
                       array_variants(Y0, huge=False))

    def set_object(object):
        c = Controller(s)
        c.set_object(object)
        return fx.step_answer(c, *fx.state("baxter"))

    objects = [("control", "valid", s.object, True), ("wrong type", "None", None, False),
               ("wrong type", "str", "box", False), ("wrong type", "int", 1, False),
               ("wrong type", "SystemModel", s, False)]
    yield from combine(target, "Controller.set_object", set_object, {}, "object", iter(objects))


def cases(rng: np.random.Generator) -> list:
    """Every case of this module (the rng is not needed: the states are fixed)."""
    del rng
    return [*_free_functions(), *_controller_settings(), *_controller_limits(), *_controller_methods(),
            *_model_free(), *_estimation()]
