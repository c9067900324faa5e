"""Array arguments as a Python user expects (issue 9, item 5): anything numpy converts to a real
float64 array (lists, tuples, float32, integers, Fortran order, big-endian, non-contiguous views) is
accepted with the same result as the float64 array of the same values; strings, complex numbers,
object arrays and None are rejected with an InvalidArgumentError naming the argument, the expected
and the received dtype and shape; numpy scalars are numbers."""

import numpy as np
import pytest

import bimanual
from bimanual import _core
from conftest import baxter_system

ZERO3 = np.zeros(3)


def variants(x):
    """Forms of the float64 array `x` that numpy converts to it (name, value): each converts to
    np.asarray(value, dtype=float64), which the result must match bit for bit."""
    x = np.asarray(x, dtype=np.float64)
    out = [
        ("list", x.tolist()),
        ("tuple", tuple(map(tuple, x)) if x.ndim == 2 else tuple(x)),
        ("float32", x.astype(np.float32)),
        ("big-endian", x.astype(">f8")),
        ("non-contiguous", np.repeat(x, 2, axis=-1)[..., ::2]),
        ("read-only", np.frombuffer(x.tobytes(), dtype=np.float64).reshape(x.shape)),
    ]
    if x.ndim == 2:
        out.append(("fortran", np.asfortranarray(x)))
    if np.all(x == np.round(x)):
        out.append(("int64", x.astype(np.int64)))
        out.append(("int32", x.astype(np.int32)))
    return out


def invalid(pattern):
    return pytest.raises(bimanual.InvalidArgumentError, match=pattern)


def planar_step_args(system):
    return {"q": system.reference_configuration, "v": np.zeros(6),
            "pose_des": np.array([0.0, 0.9, 0.0]), "v_des": ZERO3, "vdot_des": ZERO3}


def spatial_step_args(system, controller):
    controller.compute_terms(system.reference_configuration, np.zeros(system.nv))
    pose = np.eye(4)
    pose[:3, :3] = controller.terms()["R_o"]
    pose[:3, 3] = controller.terms()["p_o"] + [0.01, 0.0, 0.0]
    return {"q": system.reference_configuration, "v": np.full(system.nv, 0.01),
            "pose_des": pose, "v_des": np.zeros(6), "vdot_des": np.zeros(6)}


@pytest.mark.parametrize("arg", ["q", "v", "pose_des", "v_des", "vdot_des"])
def test_spatial_step_accepts_what_numpy_converts(arg):
    system = baxter_system()
    ctrl = bimanual.Controller(system)
    args = spatial_step_args(system, ctrl)
    for name, value in variants(args[arg]):
        given = dict(args, **{arg: value})
        same = dict(args, **{arg: np.asarray(value, dtype=np.float64)})
        expected = bimanual.Controller(system).step(**same)
        tau = ctrl.step(**given)
        np.testing.assert_array_equal(tau, expected, err_msg=f"{arg} given as {name}")


@pytest.mark.parametrize("arg", ["q", "v", "pose_des", "v_des", "vdot_des"])
def test_planar_step_accepts_what_numpy_converts(arg):
    system = bimanual.paper_planar_system("paper")
    ctrl = bimanual.Controller(system)
    args = planar_step_args(system)
    for name, value in variants(args[arg]):
        expected = bimanual.Controller(system).step(
            **dict(args, **{arg: np.asarray(value, dtype=np.float64)}))
        np.testing.assert_array_equal(ctrl.step(**dict(args, **{arg: value})), expected,
                                      err_msg=f"{arg} given as {name}")


BAD = [
    ("str", "abc", r"got 'abc' \(dtype <U3, shape \(\)\)$"),
    ("list of str", ["a", "b", "c"], r"got \['a', 'b', 'c'\] \(dtype <U1, shape \(3,\)\)$"),
    ("complex", np.zeros(6, dtype=complex), r"got dtype complex128, shape \(6,\)$"),
    ("object", np.array([0.0, None, 1.0], dtype=object), r"got dtype object, shape \(3,\)$"),
    ("None", None, r"got None$"),
    ("ragged", [[1.0, 2.0], [3.0]], r"got \[\[1\.0, 2\.0\], \[3\.0\]\], which numpy cannot convert to an array$"),
]


@pytest.mark.parametrize("arg", ["q", "v", "pose_des", "v_des", "vdot_des"])
@pytest.mark.parametrize("kind, bad, received", BAD, ids=[b[0] for b in BAD])
def test_step_rejects_what_is_not_real_numbers(arg, kind, bad, received):
    system = bimanual.paper_planar_system("paper")
    ctrl = bimanual.Controller(system)
    args = dict(planar_step_args(system), **{arg: bad})
    with invalid(rf"^{arg}: expected .*shape \(\d,\), {received}"):
        ctrl.step(**args)


@pytest.mark.parametrize("kind, bad, received", BAD, ids=[b[0] for b in BAD])
def test_model_free_and_free_functions_name_the_argument(kind, bad, received):
    system = bimanual.paper_planar_system("paper")
    mf = bimanual.ModelFreeController(system)
    args = planar_step_args(system)
    with invalid(rf"^a_measured: expected .*{received}"):
        mf.step(*args.values(), bad)
    with invalid(rf"^J_g: expected .*{received}"):
        _core.projector_pseudo_inverse(bad)
    with invalid(rf"^W: expected .*{received}"):
        _core.weighted_pseudo_inverse(np.eye(3), bad)
    with invalid(rf"^R: expected .*{received}"):
        _core.log3(bad)
    with invalid(rf"^damping: expected .*{received}"):
        system.damping = bad
    if bad is not None:  # None is W_tau's default
        with invalid(rf"^W_tau: expected .*{received}"):
            bimanual.Controller(system, W_tau=bad)
    with invalid(rf"^inertia: expected .*"):
        bimanual.ObjectModel().inertia = bad


def test_wrong_number_of_dimensions_names_the_shapes():
    system = bimanual.paper_planar_system("paper")
    ctrl = bimanual.Controller(system)
    with invalid(r"^q: expected real numbers of shape \(6,\), got dtype float64, shape \(6, 1\)$"):
        ctrl.step(**dict(planar_step_args(system), q=np.zeros((6, 1))))
    with invalid(r"^W_tau: expected real numbers of shape \(6, 6\), got dtype float64, "
                 r"shape \(36,\)$"):
        bimanual.Controller(system, W_tau=np.ones(36))


def test_numpy_scalars_are_numbers():
    system = bimanual.paper_planar_system("paper")
    args = planar_step_args(system)
    expected = bimanual.Controller(system, kp=200.0, kd=3.0).step(**args)
    for kp, kd in [(np.float32(200), np.int64(3)), (np.float64(200), np.int32(3)),
                   (np.array(200.0), 3), (200, np.uint8(3))]:
        tau = bimanual.Controller(system, kp=kp, kd=kd).step(**args)
        np.testing.assert_array_equal(tau, expected, err_msg=f"kp={kp!r}, kd={kd!r}")
    mf = bimanual.ModelFreeController(system, kp=np.float32(200), kd=np.int64(3),
                                      delay_steps=np.int64(2))
    assert mf.delay_steps == 2
    o = bimanual.ObjectModel()
    o.mass = np.float32(2.5)
    assert o.mass == 2.5
    with invalid(r"^kp: expected a number or a 3x3 matrix, got 1j \(dtype complex128, shape \(\)\)$"):
        bimanual.Controller(system, kp=1j)
    with invalid(r"^kd: expected a number or a 3x3 matrix, got None$"):
        bimanual.Controller(system, kd=None)
    with invalid(r"^kp: expected a number or a 3x3 matrix, got 'stiff' \(str\)$"):
        bimanual.Controller(system, kp="stiff")


def test_setters_factories_and_fields_accept_lists():
    system = bimanual.paper_planar_system("paper")
    system.damping = [1, 1, 1, 2, 2, 2]
    np.testing.assert_array_equal(system.damping, [1, 1, 1, 2, 2, 2])
    system.gravity = (0, -9.81, 0)
    np.testing.assert_array_equal(system.gravity, [0, -9.81, 0])
    system.actuation = np.eye(6, dtype=np.int32)[::-1]
    np.testing.assert_array_equal(system.actuation, np.eye(6)[::-1])
    q0 = system.reference_configuration
    system.reference_configuration = q0.astype(">f8")
    np.testing.assert_array_equal(system.reference_configuration, q0)
    a, b = system.hand_poses(q0.tolist())
    np.testing.assert_array_equal(a, system.hand_poses(q0)[0])
    o = bimanual.ObjectModel()
    o.inertia = [[1, 0, 0], [0, 2, 0], [0, 0, 2]]
    o.grasp_a = np.asfortranarray(np.eye(4))
    np.testing.assert_array_equal(o.inertia, np.diag([1.0, 2.0, 2.0]))
    o2 = bimanual.ObjectModel.planar(2, 0.1, [0.2, 0, 0], (-0.2, 0, np.pi))
    o3 = bimanual.ObjectModel.planar(2.0, 0.1, np.array([0.2, 0, 0]), np.array([-0.2, 0, np.pi]))
    np.testing.assert_array_equal(o2.grasp_b, o3.grasp_b)
    with invalid(r"^inertia: expected a 3x3 matrix, got 2x2$"):
        o.inertia = np.eye(2)


def test_free_functions_accept_lists_and_float32():
    J = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.25]])
    expected = _core.projector_pseudo_inverse(J)
    np.testing.assert_array_equal(_core.projector_pseudo_inverse(J.tolist()), expected)
    np.testing.assert_array_equal(_core.projector_pseudo_inverse(np.asfortranarray(J)), expected)
    np.testing.assert_array_equal(_core.weighted_pseudo_inverse(J, np.eye(3, dtype=int)),
                                  _core.weighted_pseudo_inverse(J, np.eye(3)))
    np.testing.assert_array_equal(_core.log3(np.eye(3, dtype=np.float32)), np.zeros(3))
