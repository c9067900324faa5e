"""Bad input raises the library's own exceptions, whose messages name the argument, the expected
and the received value; numerical failures carry the measured number. Nothing returns NaN
silently."""

import re

import numpy as np
import pytest

import bimanual
from conftest import assert_close, baxter_system, run_isolated

Z0 = np.array([0.0, 0.9, 0.0])
ZERO3 = np.zeros(3)


def invalid(pattern):
    """pytest.raises for InvalidArgumentError with a regex on its message."""
    return pytest.raises(bimanual.InvalidArgumentError, match=pattern)


@pytest.fixture
def paper():
    return bimanual.paper_planar_system("paper")


@pytest.fixture
def ctrl(paper):
    return bimanual.Controller(paper)


# --- exception hierarchy ---------------------------------------------------------------------------


def test_exception_hierarchy():
    assert issubclass(bimanual.InvalidArgumentError, bimanual.BimanualError)
    assert issubclass(bimanual.InvalidArgumentError, ValueError)
    assert issubclass(bimanual.UnknownFrameError, bimanual.InvalidArgumentError)
    assert issubclass(bimanual.UnknownFrameError, ValueError)
    assert issubclass(bimanual.ModelFileError, bimanual.InvalidArgumentError)
    assert issubclass(bimanual.SingularConfigurationError, bimanual.BimanualError)
    assert issubclass(bimanual.SingularConfigurationError, RuntimeError)
    assert not issubclass(bimanual.SingularConfigurationError, ValueError)


# --- sizes -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "arg, bad, pattern",
    [
        ("q", np.zeros(5), r"^q: expected a vector of size 6 \(model\.nq\), got size 5$"),
        ("q", np.zeros(7), r"^q: expected a vector of size 6 .*got size 7$"),
        ("v", np.zeros(5), r"^v: expected a vector of size 6 \(model\.nv\), got size 5$"),
        ("pose_des", np.zeros(2), r"^pose_des: expected a vector of size 3 .*got size 2$"),
        ("pose_des", np.zeros(4), r"^pose_des: expected a vector of size 3 .*got size 4$"),
        ("v_des", np.zeros(4), r"^v_des: expected a vector of size 3 .*got size 4$"),
        ("vdot_des", np.zeros(2), r"^vdot_des: expected a vector of size 3 .*got size 2$"),
    ],
)
def test_planar_step_sizes(paper, ctrl, arg, bad, pattern):
    args = {"q": paper.reference_configuration, "v": np.zeros(6), "pose_des": Z0,
            "v_des": ZERO3, "vdot_des": ZERO3}
    args[arg] = bad
    with invalid(pattern):
        ctrl.step(**args)


@pytest.mark.parametrize(
    "arg, bad, pattern",
    [
        ("q", np.zeros(13), r"^q: expected a vector of size 14 \(model\.nq\), got size 13$"),
        ("v", np.zeros(15), r"^v: expected a vector of size 14 \(model\.nv\), got size 15$"),
        ("pose_des", np.eye(3), r"^pose_des: expected a 4x4 matrix, got 3x3$"),
        ("pose_des", np.zeros(16),
         r"^pose_des: expected a 4x4 homogeneous pose of shape \(4, 4\), got dtype float64, "
         r"shape \(16,\)$"),
        ("v_des", np.zeros(3), r"^v_des: expected a vector of size 6 .*got size 3$"),
        ("vdot_des", np.zeros(7), r"^vdot_des: expected a vector of size 6 .*got size 7$"),
    ],
)
def test_spatial_step_sizes(arg, bad, pattern):
    system = baxter_system()
    c = bimanual.Controller(system)
    args = {"q": system.reference_configuration, "v": np.zeros(14), "pose_des": np.eye(4),
            "v_des": np.zeros(6), "vdot_des": np.zeros(6)}
    args[arg] = bad
    with invalid(pattern):
        c.step(**args)


def test_other_sizes(paper, ctrl):
    q0 = paper.reference_configuration
    ctrl.compute_terms(q0, np.zeros(6))
    with invalid(r"^a_des: expected a vector of size 6 .*got size 5$"):
        ctrl.torque(np.zeros(5))
    mf = bimanual.ModelFreeController(paper)
    with invalid(r"^a_measured: expected a vector of size 6 .*got size 5$"):
        mf.step(q0, np.zeros(6), Z0, ZERO3, ZERO3, np.zeros(5))
    with invalid(r"^b_tau: expected a vector of size 6 .*got size 5$"):
        bimanual.Controller(paper, b_tau=np.zeros(5))
    with invalid(r"^W_tau: expected a 6x6 matrix, got 5x5$"):
        bimanual.Controller(paper, W_tau=np.eye(5))
    with invalid(r"^W_lambda: expected a 6x6 matrix, got 3x3$"):
        bimanual.Controller(paper, cost=bimanual.CostKind.CONTACT_FORCE, W_lambda=np.eye(3))
    with invalid(r"(?i)^kp: expected a 3x3 matrix, got 2x2$"):
        bimanual.Controller(paper, kp=np.eye(2))
    with invalid(r"^kp: expected a number or a 3x3 matrix"):
        bimanual.Controller(paper, kp="stiff")
    with invalid(r"^q_posture: expected a vector of size 6 .*got size 3$"):
        bimanual.Controller(paper, q_posture=np.zeros(3))
    with invalid(r"^damping: expected a vector of size 6 .*got size 5$"):
        paper.damping = np.zeros(5)
    with invalid(r"^reference_configuration: expected a vector of size 6 .*got size 5$"):
        paper.reference_configuration = np.zeros(5)
    with invalid(r"^S: expected an actuation matrix with nv = 6 columns, got 5x5$"):
        paper.actuation = np.eye(5)
    with invalid(r"^q: expected a vector of size 6 .*got size 5$"):
        paper.hand_poses(np.zeros(5))


# --- non-finite values -----------------------------------------------------------------------------


@pytest.mark.parametrize("arg", ["q", "v"])
@pytest.mark.parametrize("value, shown", [(np.nan, "nan"), (np.inf, "inf"), (-np.inf, "-inf")])
@pytest.mark.parametrize("index", [0, 4])
def test_non_finite_state(paper, ctrl, arg, value, shown, index):
    q, v = paper.reference_configuration.copy(), np.zeros(6)
    (q if arg == "q" else v)[index] = value
    pattern = rf"^{arg}: expected finite values, got {re.escape(shown)} at index {index}$"
    with invalid(pattern):
        ctrl.step(q, v, Z0, ZERO3, ZERO3)
    with invalid(pattern):
        ctrl.compute_terms(q, v)
    mf = bimanual.ModelFreeController(paper)
    with invalid(pattern):
        mf.step(q, v, Z0, ZERO3, ZERO3, np.zeros(6))


def test_non_finite_reference_and_measurement(paper, ctrl):
    q0 = paper.reference_configuration
    bad = np.array([0.0, np.nan, 0.0])
    with invalid(r"^pose_des: expected finite values, got nan at index 1$"):
        ctrl.step(q0, np.zeros(6), bad, ZERO3, ZERO3)
    with invalid(r"^v_des: expected finite values, got nan at index 1$"):
        ctrl.step(q0, np.zeros(6), Z0, bad, ZERO3)
    with invalid(r"^vdot_des: expected finite values, got nan at index 1$"):
        ctrl.step(q0, np.zeros(6), Z0, ZERO3, bad)
    mf = bimanual.ModelFreeController(paper)
    with invalid(r"^a_measured: expected finite values, got inf at index 2$"):
        mf.step(q0, np.zeros(6), Z0, ZERO3, ZERO3, np.array([0, 0, np.inf, 0, 0, 0.0]))
    system = baxter_system()
    c = bimanual.Controller(system)
    T = np.eye(4)
    T[1, 3] = np.nan
    with invalid(r"^pose_des: expected finite values, got nan at index \(1, 3\)$"):
        c.step(system.reference_configuration, np.zeros(14), T, np.zeros(6), np.zeros(6))
    with invalid(r"^gravity: expected finite values, got nan at index 1$"):
        system.gravity = np.array([0.0, np.nan, -9.81])


def test_controller_recovers_after_bad_input(paper, ctrl):
    """A rejected call leaves the controller usable, with the same results as a fresh one."""
    q0 = paper.reference_configuration
    with pytest.raises(bimanual.InvalidArgumentError):
        ctrl.step(q0, np.full(6, np.nan), Z0, ZERO3, ZERO3)
    tau = ctrl.step(q0, np.zeros(6), Z0, ZERO3, ZERO3)
    fresh = bimanual.Controller(paper).step(q0, np.zeros(6), Z0, ZERO3, ZERO3)
    np.testing.assert_array_equal(tau, fresh)


def test_overflow_is_not_returned_silently(paper, ctrl):
    """Finite but absurd inputs: either finite outputs or a BimanualError, never NaN or inf."""
    q0 = paper.reference_configuration
    for scale in (1e100, 1e155, 1e200, 1e300):
        try:
            tau = ctrl.step(q0, scale * np.ones(6), Z0, ZERO3, ZERO3)
        except bimanual.BimanualError:
            continue
        assert np.all(np.isfinite(tau)) and np.all(np.isfinite(ctrl.lambda_c))


# --- weights and gains -----------------------------------------------------------------------------


def non_symmetric(n):
    W = np.eye(n)
    W[0, 1] = 0.5
    return W


def indefinite(n):
    W = np.eye(n)
    W[-1, -1] = -2.0
    return W


@pytest.mark.parametrize("name, kwargs_of, message", [
    ("W_tau", lambda W: {"W_tau": W}, "W_tau"),
    ("W_lambda", lambda W: {"cost": bimanual.CostKind.CONTACT_FORCE, "W_lambda": W}, "W_lambda"),
])
def test_weights_must_be_spd(paper, name, kwargs_of, message):
    n = 6
    with invalid(rf"^{message}: expected a symmetric matrix, got max \|W - W\^T\| = 0\.5$"):
        bimanual.Controller(paper, **kwargs_of(non_symmetric(n)))
    with invalid(rf"^{message}: expected a positive definite matrix, got smallest eigenvalue -2$"):
        bimanual.Controller(paper, **kwargs_of(indefinite(n)))
    singular = np.eye(n)
    singular[2, 2] = 0.0
    with invalid(rf"^{message}: expected a positive definite matrix, got smallest eigenvalue 0$"):
        bimanual.Controller(paper, **kwargs_of(singular))
    W = np.eye(n)
    W[3, 3] = np.nan
    with invalid(rf"^{message}: expected finite values, got nan at index \(3, 3\)$"):
        bimanual.Controller(paper, **kwargs_of(W))


@pytest.mark.parametrize("gain", ["kp", "kd"])
def test_gains_must_be_spd(paper, gain):
    pattern = rf"(?i)^{gain}: expected a "
    with invalid(pattern + r"symmetric matrix, got max \|W - W\^T\| = 0\.5$"):
        bimanual.Controller(paper, **{gain: non_symmetric(3)})
    with invalid(pattern + r"positive definite matrix, got smallest eigenvalue -2$"):
        bimanual.Controller(paper, **{gain: indefinite(3)})
    with invalid(pattern + r"positive definite matrix, got smallest eigenvalue -1$"):
        bimanual.Controller(paper, **{gain: -1.0})
    with invalid(rf"(?i)^{gain}: expected finite values, got nan"):
        bimanual.Controller(paper, **{gain: float("nan")})
    with invalid(pattern + r"positive definite matrix"):
        bimanual.ModelFreeController(paper, **{gain: indefinite(3)})


def test_other_settings(paper):
    with invalid(r"^W_tau: expected a positive definite matrix, got smallest eigenvalue -1$"):
        bimanual.ModelFreeController(paper, W_tau=-np.eye(6))
    with invalid(r"^delay_steps: expected an integer in \[1, 10000\] .*got 0$"):
        bimanual.ModelFreeController(paper, delay_steps=0)
    with invalid(r"^rank_tolerance: expected a number in \(0, 1\), got 2$"):
        bimanual.Controller(paper, rank_tolerance=2.0)
    with invalid(r"^posture_kp: expected a finite number >= 0, got -1$"):
        bimanual.Controller(paper, posture_kp=-1.0)
    with invalid(r"^posture_kd: expected a finite number >= 0, got nan$"):
        bimanual.Controller(paper, posture_kd=float("nan"))


# --- object ----------------------------------------------------------------------------------------


def test_object_validation(paper):
    with invalid(r"^object\.mass: expected a finite positive number, got -1$"):
        bimanual.ObjectModel.from_poses(-1.0, np.eye(3), np.eye(4), np.eye(4), np.eye(4))
    with invalid(r"^object\.inertia: expected a positive definite matrix, got smallest eigenvalue -1$"):
        bimanual.ObjectModel.from_poses(1.0, -np.eye(3), np.eye(4), np.eye(4), np.eye(4))
    obj = bimanual.ObjectModel()
    obj.grasp_b = 2.0 * np.eye(4)
    with invalid(r"^object\.grasp_b: expected a rigid 4x4 transform .*det R = 8$"):
        paper.object = obj
    obj = bimanual.ObjectModel()
    obj.mass = float("nan")
    with invalid(r"^object\.mass: expected a finite positive number, got nan$"):
        obj.validate()
    with invalid(r"^object\.mass: expected a finite positive number, got 0$"):
        bimanual.rough_object_midway(paper, paper.reference_configuration, 0.0, np.ones(3))


# --- frames and files ------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["frame_a", "frame_b"])
def test_unknown_frame_lists_the_frames(paper, which):
    names = {"frame_a": "a_hand", "frame_b": "b_hand"}
    names[which] = "no_such_frame"
    with pytest.raises(bimanual.UnknownFrameError) as info:
        bimanual.SystemModel.from_serialized_robot(
            paper.serialized_robot(), names["frame_a"], names["frame_b"],
            bimanual.TaskSpace.PLANAR, paper.object,
        )
    assert isinstance(info.value, ValueError)
    message = str(info.value)
    assert re.match(rf"^{which}: unknown frame 'no_such_frame'; the model's frames are: ", message)
    for frame in paper.frame_names:
        assert re.search(rf"\b{frame}\b", message), frame


def test_unknown_frame_from_pinocchio(paper):
    model = bimanual.to_pinocchio(paper)
    with pytest.raises(bimanual.UnknownFrameError, match=r"^frame_b: unknown frame 'hand_b'; .*a_hand b_link1"):
        bimanual.from_pinocchio(model, "a_hand", "hand_b", bimanual.TaskSpace.PLANAR, paper.object)
    with invalid(r"^model: expected a pinocchio\.Model, got str$"):
        bimanual.from_pinocchio("model", "a_hand", "b_hand", bimanual.TaskSpace.PLANAR, paper.object)


def test_missing_urdf_file(tmp_path):
    path = tmp_path / "missing" / "robot.urdf"
    pattern = (rf"^urdf: expected the path of an existing URDF file, "
               rf"got '{re.escape(str(path))}' \(no such file\)$")
    with pytest.raises(bimanual.ModelFileError, match=pattern) as info:
        bimanual.SystemModel.from_urdf_file(str(path), "a", "b", bimanual.TaskSpace.SPATIAL,
                                            bimanual.ObjectModel())
    assert isinstance(info.value, ValueError)


def test_unreadable_robot_descriptions(capfd):
    with pytest.raises(bimanual.ModelFileError, match=r"^urdf: could not parse the URDF text"):
        bimanual.SystemModel.from_urdf_string("<robot name='x'><link", "a", "b",
                                              bimanual.TaskSpace.SPATIAL, bimanual.ObjectModel())
    capfd.readouterr()  # urdfdom prints its own parse error on stderr
    with pytest.raises(bimanual.ModelFileError, match=r"^robot: expected a pinocchio\.Model text archive"):
        bimanual.SystemModel.from_serialized_robot("not an archive", "a", "b",
                                                   bimanual.TaskSpace.SPATIAL, bimanual.ObjectModel())


def test_unknown_planar_variant():
    with invalid(r"^variant: expected one of \('paper', 'authors'\), got 'printed'$"):
        bimanual.paper_planar_system("printed")
    with invalid(r"^gravty: unknown parameter; expected one of \[.*'gravity'.*\]$"):
        bimanual.paper_planar_system("paper", gravty=0.0)


# --- singular configurations -----------------------------------------------------------------------

Q_STRETCHED = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, 0.0, 0.0])


def stretched_system(**overrides):
    """Both planar arms stretched straight up, the object rebuilt at that configuration."""
    system = bimanual.paper_planar_system("paper", **overrides)
    T_a, T_b = system.hand_poses(Q_STRETCHED)
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    system.object = bimanual.ObjectModel.from_poses(2.0, 0.0142 * np.eye(3), T_o, T_a, T_b)
    system.reference_configuration = Q_STRETCHED
    return system, T_o


def test_stretched_arms_are_singular():
    """Both arms stretched up: each hand Jacobian loses its y row. J_g itself keeps rank 3 (the
    hands are 0.5 m apart, so G_ab mixes the rotation into y), but [J_g; J_ob] of eq. (21) has
    rank 4 < 2k: step() raises SingularConfigurationError naming the rank."""
    system, T_o = stretched_system()
    ctrl = bimanual.Controller(system)
    ctrl.compute_terms(Q_STRETCHED, np.zeros(6))
    t = ctrl.terms()
    assert np.linalg.matrix_rank(t["J_a"]) == 2 and np.linalg.matrix_rank(t["J_b"]) == 2
    assert np.linalg.matrix_rank(np.vstack([t["J_g"], t["J_ob"]])) == 4
    z = np.array([T_o[0, 3], T_o[1, 3], 0.0])
    with pytest.raises(bimanual.SingularConfigurationError,
                       match=r"rank 2k = 6 .*smallest pivot .*singular configuration") as info:
        ctrl.step(Q_STRETCHED, np.zeros(6), z, ZERO3, ZERO3)
    assert isinstance(info.value, RuntimeError)
    mf = bimanual.ModelFreeController(system)
    with pytest.raises(bimanual.SingularConfigurationError, match=r"rank"):
        mf.step(Q_STRETCHED, np.zeros(6), z, ZERO3, ZERO3, np.zeros(6))
    # The paper's contact-force cost, eqs. (14)-(15), reads lambda from tau through J, which has
    # rank 4 < 2k here; the structured route parametrises the torques by lambda_a itself and
    # needs no rank of J: a torque for a = 0 exists and is found.
    force = bimanual.Controller(system, cost=bimanual.CostKind.CONTACT_FORCE, route=bimanual.Route.PAPER)
    force.compute_terms(Q_STRETCHED, np.zeros(6))
    with pytest.raises(bimanual.SingularConfigurationError,
                       match=r"^hand Jacobian J = \[J_a; J_b\]: smallest \|diag\(R\)\| = \S+ <= rank_tolerance"):
        force.torque(np.zeros(6))
    structured = bimanual.Controller(system, cost=bimanual.CostKind.CONTACT_FORCE)
    assert structured.active_route == bimanual.Route.STRUCTURED
    structured.compute_terms(Q_STRETCHED, np.zeros(6))
    tau = structured.torque(np.zeros(6))
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(structured.lambda_c))


def test_singular_grasp_jacobian():
    """Bases at the same point and both arms stretched up: the hands coincide, J_a = J_b, and
    J_g = [J_a, -J_a] has rank 2 of 3: compute_terms raises with the measured pivot."""
    system, T_o = stretched_system(base_x_a=0.0, base_x_b=0.0)
    ctrl = bimanual.Controller(system)
    with pytest.raises(bimanual.SingularConfigurationError,
                       match=r"^grasp Jacobian: smallest \|diag\(R\)\| = \S+ <= rank_tolerance = 1e-09 "
                             r"\(J_g rank 2 of 3\): the arms are at a singular configuration") as info:
        ctrl.compute_terms(Q_STRETCHED, np.zeros(6))
    assert isinstance(info.value, RuntimeError)
    with pytest.raises(bimanual.SingularConfigurationError, match=r"J_g rank 2 of 3"):
        ctrl.step(Q_STRETCHED, np.zeros(6), np.array([0.0, T_o[1, 3], 0.0]), ZERO3, ZERO3)


def test_near_singular_is_finite_or_raises():
    """Approaching the singular grasp, the results stay finite until the rank check fires."""
    system, T_o = stretched_system(base_x_a=0.0, base_x_b=0.0)
    for eps in (1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        q = Q_STRETCHED + eps * np.array([1.0, -1.0, 0.5, -1.0, 1.0, -0.5])
        ctrl = bimanual.Controller(system)
        try:
            ctrl.step(q, np.zeros(6), np.array([0.0, T_o[1, 3], 0.0]), ZERO3, ZERO3)
        except bimanual.SingularConfigurationError as e:
            assert re.search(r"rank|pivot", str(e))
            continue
        assert np.all(np.isfinite(ctrl.tau)) and np.all(np.isfinite(ctrl.lambda_c))


def test_insufficient_actuation():
    system = bimanual.paper_planar_system("paper")
    system.actuation = np.eye(6)[:2]
    with invalid(r"^S: expected at least nv - k = 3 actuators, got 2$"):
        bimanual.Controller(system)


# --- formerly known defects, now regression tests -------------------------------------


def test_planar_pose_des_accepts_a_list(paper, ctrl):
    q0 = paper.reference_configuration
    ctrl.step(q0, np.zeros(6), [0.0, 0.9, 0.0], ZERO3, ZERO3)
    expected = bimanual.Controller(paper).step(q0, np.zeros(6), np.array([0.0, 0.9, 0.0]), ZERO3, ZERO3)
    assert_close(ctrl.tau, expected, 0.0, "tau from a list pose_des")


@pytest.mark.parametrize("pose, shape", [(3.0, r"\(\)"), (np.eye(4), r"\(4, 4\)")],
                         ids=["number", "matrix"])
def test_planar_pose_des_of_the_wrong_shape(paper, ctrl, pose, shape):
    with invalid(r"^pose_des: expected a planar z = \(x, y, theta\) of shape \(3,\), got "
                 r"(3\.0 \()?dtype float64, shape " + shape + r"\)?$"):
        ctrl.step(paper.reference_configuration, np.zeros(6), pose, ZERO3, ZERO3)


@pytest.mark.parametrize("case", ["planar size", "spatial rotation"])
def test_pose_des_messages_name_pose_des(case):
    if case == "planar size":
        system = bimanual.paper_planar_system("paper")
        pose, k = np.zeros(2), 3
    else:
        system = baxter_system()
        pose, k = 2.0 * np.eye(4), 6
    c = bimanual.Controller(system)
    with invalid(r"^pose_des\b"):
        c.step(system.reference_configuration, np.zeros(system.nv), pose, np.zeros(k), np.zeros(k))


def test_spatial_pose_des_not_a_rotation_is_rejected():
    system = baxter_system()
    c = bimanual.Controller(system)
    pose = np.eye(4)
    pose[:3, :3] *= 2.0
    with invalid(r"^pose_des: expected a rotation matrix, got max \|R\^T R - I\| = 3$"):
        c.step(system.reference_configuration, np.zeros(14), pose, np.zeros(6), np.zeros(6))


def test_call_order_error_belongs_to_the_library(ctrl):
    with pytest.raises(bimanual.BimanualError, match=r"compute_terms"):
        ctrl.torque(np.zeros(6))


def test_call_order_error_is_raised(ctrl):
    with pytest.raises(RuntimeError, match=r"call computeTerms\(q, v\) first|compute_terms"):
        ctrl.torque(np.zeros(6))
    with pytest.raises(RuntimeError, match=r"call computeTerms\(q, v\) first|compute_terms"):
        ctrl.desired_acceleration(Z0, ZERO3, ZERO3)


# Reference functions without input checks: a wrong size reads out of bounds in Eigen (release
# build, no asserts), so these run in a separate interpreter.
UNCHECKED_CALLS = {
    "weighted_pseudo_inverse: W size": "bimanual.weighted_pseudo_inverse(np.eye(3), np.eye(2))",
    "weighted_pseudo_inverse: W not SPD": "bimanual.weighted_pseudo_inverse(np.eye(3), -np.eye(3))",
    "weighted_pseudo_inverse: NaN in A": "bimanual.weighted_pseudo_inverse(np.array([[1.0, np.nan]]), np.eye(2))",
    "projector_dynamically_consistent: M_hat size": (
        "bimanual.projector_dynamically_consistent(np.ones((3, 6)), np.eye(4))"),
    "torque_with_projector: P size": (
        "bimanual.torque_with_projector(np.eye(3), np.eye(6), np.eye(6), np.zeros(6), "
        "np.zeros(6), np.eye(6), np.zeros(6))"),
    "log3: not a rotation": "bimanual.log3(2.0 * np.eye(3))",
    "log3: NaN": "bimanual.log3(np.full((3, 3), np.nan))",
    # empty matrices crashed inside Eigen's decompositions
    "projector_pseudo_inverse: (0, 0)": "bimanual.projector_pseudo_inverse(np.zeros((0, 0)))",
    "projector_pseudo_inverse: (3, 0)": "bimanual.projector_pseudo_inverse(np.zeros((3, 0)))",
    "weighted_pseudo_inverse: empty": "bimanual.weighted_pseudo_inverse(np.zeros((0, 0)), np.eye(0))",
    "projector_dynamically_consistent: empty": (
        "bimanual.projector_dynamically_consistent(np.zeros((0, 3)), np.eye(3))"),
    "torque_with_projector: empty": (
        "bimanual.torque_with_projector(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), "
        "np.zeros(0), np.zeros(0), np.zeros((0, 0)), np.zeros(0))"),
    # a delay of 10^8 periods allocated gigabytes before failing
    "ModelFreeController: delay_steps 10^8": (
        "bimanual.ModelFreeController(bimanual.paper_planar_system(), delay_steps=10**8)"),
}


@pytest.fixture(scope="module")
def unchecked_outcomes():
    return dict(zip(UNCHECKED_CALLS, run_isolated(UNCHECKED_CALLS.values())))


@pytest.mark.parametrize("case", list(UNCHECKED_CALLS))
def test_reference_functions_reject_bad_input(unchecked_outcomes, case):
    outcome = unchecked_outcomes[case]
    assert not outcome.get("crashed"), outcome["message"]
    assert outcome["error"] == "InvalidArgumentError", (
        f"{UNCHECKED_CALLS[case]} returned {outcome['result']}"
    )
