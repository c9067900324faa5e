"""The bridges to Pinocchio's Python package and to URDF: every route to a SystemModel gives the
same terms of section II."""

import numpy as np
import pinocchio as pin
import pytest

import bimanual
from bimanual.systems import BAXTER_LOCKED_JOINTS
from conftest import (
    SYSTEM_NAMES,
    assert_close,
    consistent_velocity,
    make_system,
)

BAXTER_URDF = bimanual.example_robot_data_dir() / "baxter_description" / "urdf" / "baxter.urdf"


def terms_at(system, q, v):
    ctrl = bimanual.Controller(system)
    ctrl.compute_terms(q, v)
    return ctrl.terms()


def assert_same_terms(a, b, q, v, atol=1e-12, label=""):
    ta, tb = terms_at(a, q, v), terms_at(b, q, v)
    assert ta.keys() == tb.keys()
    for key in ta:
        assert_close(np.asarray(tb[key]), np.asarray(ta[key]), atol, f"{label}{key}")


def copy_settings(src, dst):
    """What a pinocchio.Model does not carry: damping, actuation, reference configuration."""
    dst.damping = src.damping
    dst.actuation = src.actuation
    dst.reference_configuration = src.reference_configuration
    return dst


def test_baxter_box_system_is_the_documented_system():
    """baxter_box_system follows its docstring: 14 arm joints, spatial, grasp frames of the
    model, box CoM midway between the hands with the world's orientation, chain closed at the
    reference configuration."""
    system = bimanual.baxter_box_system()
    assert system.frame_a in system.frame_names and system.frame_b in system.frame_names
    assert system.frame_a.startswith("right") and system.frame_b.startswith("left")
    assert (system.nq, system.nv, system.k, system.nu) == (14, 14, 6, 14)
    assert system.task_space == bimanual.TaskSpace.SPATIAL
    t = terms_at(system, system.reference_configuration, np.zeros(14))
    assert_close(t["p_o"], 0.5 * (t["p_a"] + t["p_b"]), 1e-12, "box CoM midway")
    assert_close(t["R_o"], np.eye(3), 1e-12, "box aligned with the world")
    assert t["closure_position_error"] < 1e-12 and t["closure_orientation_error"] < 1e-12
    assert_close(system.object.mass, 2.0, 0.0, "box mass")
    assert_close(np.asarray(system.object.inertia), 2.0 / 12 * np.diag([0.08, 0.13, 0.13]),
                 1e-15, "box inertia")


def test_baxter_default_posture_holds_the_box_in_front():
    system = bimanual.baxter_box_system()
    T_a, T_b = system.hand_poses(system.reference_configuration)
    assert T_a[0, 3] > 0.3 and T_b[0, 3] > 0.3, "hands in front of the robot"
    assert np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]) < 0.8, "hands a box's width apart"


@pytest.mark.parametrize("name", SYSTEM_NAMES)
def test_to_pinocchio_is_the_robot(name):
    system = make_system(name)
    model = bimanual.to_pinocchio(system)
    assert (model.nq, model.nv) == (system.nq, system.nv)
    assert list(model.names)[1:] == system.joint_names
    assert [f.name for f in model.frames] == system.frame_names
    assert_close(model.gravity.linear, system.gravity, 0.0, "gravity")


@pytest.mark.parametrize("name", SYSTEM_NAMES)
def test_from_pinocchio_round_trip_gives_the_same_terms(name):
    system = make_system(name)
    model = bimanual.to_pinocchio(system)
    again = bimanual.from_pinocchio(model, system.frame_a, system.frame_b, system.task_space,
                                    system.object)
    assert again.frame_a == system.frame_a and again.frame_b == system.frame_b
    copy_settings(system, again)
    q = system.reference_configuration
    v = consistent_velocity(system, q, np.random.default_rng(0))
    assert_same_terms(system, again, q, v, 0.0, "from_pinocchio: ")
    # A serialised robot string is the same route without the Python model in between.
    direct = bimanual.SystemModel.from_serialized_robot(
        system.serialized_robot(), system.frame_a, system.frame_b, system.task_space, system.object)
    copy_settings(system, direct)
    assert_same_terms(system, direct, q, v, 0.0, "from_serialized_robot: ")
    # Same torques.
    a = bimanual.Controller(system)
    b = bimanual.Controller(again)
    a.compute_terms(q, v)
    z = a.terms()["z_o"] if system.k == 3 else np.eye(4)
    if system.k == 6:
        z[:3, :3], z[:3, 3] = a.terms()["R_o"], a.terms()["p_o"]
    np.testing.assert_array_equal(a.step(q, v, z, np.zeros(system.k), np.zeros(system.k)),
                                  b.step(q, v, z, np.zeros(system.k), np.zeros(system.k)))


def test_from_pinocchio_of_a_modified_model():
    """A model edited in Python (heavier first link) crosses into the core with its change."""
    system = bimanual.paper_planar_system("paper")
    model = bimanual.to_pinocchio(system)
    inertia = model.inertias[1]
    model.inertias[1] = pin.Inertia(2.0 * inertia.mass, inertia.lever, 2.0 * inertia.inertia)
    heavy = bimanual.from_pinocchio(model, "a_hand", "b_hand", bimanual.TaskSpace.PLANAR,
                                    system.object)
    q = system.reference_configuration
    M = terms_at(heavy, q, np.zeros(6))["M"]
    data = model.createData()
    M_pin = pin.crba(model, data, q)
    assert_close(M, np.triu(M_pin) + np.triu(M_pin, 1).T, 1e-12, "M of the edited model")
    assert not np.allclose(M, terms_at(system, q, np.zeros(6))["M"])


def test_urdf_string_route_equals_file_route():
    """SystemModel.from_urdf_string(text) and from_urdf_file(path) give the same Baxter."""
    reference = bimanual.baxter_box_system()
    obj = reference.object
    args = (reference.frame_a, reference.frame_b, bimanual.TaskSpace.SPATIAL, obj,
            list(BAXTER_LOCKED_JOINTS))
    from_file = bimanual.SystemModel.from_urdf_file(str(BAXTER_URDF), *args)
    from_text = bimanual.SystemModel.from_urdf_string(BAXTER_URDF.read_text(), *args)
    assert from_text.joint_names == from_file.joint_names
    assert from_text.frame_names == from_file.frame_names
    assert from_text.serialized_robot() == from_file.serialized_robot()
    q = reference.reference_configuration
    v = consistent_velocity(reference, q, np.random.default_rng(1))
    assert_same_terms(from_file, from_text, q, v, 0.0, "URDF string vs file: ")


def test_pinocchio_reduced_model_equals_locked_urdf():
    """Loading Baxter with Pinocchio and locking the same joints (buildReducedModel) gives the
    core's URDF route: same joints, same terms."""
    reference = bimanual.baxter_box_system()
    full = pin.buildModelFromUrdf(str(BAXTER_URDF))
    locked = [full.getJointId(n) for n in BAXTER_LOCKED_JOINTS]
    reduced = pin.buildReducedModel(full, locked, pin.neutral(full))
    system = bimanual.from_pinocchio(reduced, reference.frame_a, reference.frame_b,
                                     bimanual.TaskSpace.SPATIAL, reference.object)
    assert system.joint_names == reference.joint_names
    q = reference.reference_configuration
    v = consistent_velocity(reference, q, np.random.default_rng(2))
    assert_same_terms(reference, system, q, v, 1e-12, "Pinocchio-reduced vs URDF-locked: ")


def test_baxter_closes_at_another_configuration():
    """The box can be closed at any configuration passed as q."""
    from bimanual.systems import BAXTER_HOLD_POSTURE, configuration_from_names

    q = configuration_from_names(bimanual.baxter_box_system(), BAXTER_HOLD_POSTURE)
    q = q + 0.1 * np.random.default_rng(3).uniform(-1, 1, 14)
    system = bimanual.baxter_box_system(q=q)
    assert_close(system.reference_configuration, q, 0.0, "reference configuration")
    t = terms_at(system, q, np.zeros(14))
    assert t["closure_position_error"] < 1e-12 and t["closure_orientation_error"] < 1e-12
