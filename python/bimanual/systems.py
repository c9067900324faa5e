"""Ready-made systems and the bridge to Pinocchio's Python package."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bimanual import _core
from bimanual._core import (
    ArgumentTypeError,
    BimanualError,
    InvalidArgumentError,
    ObjectModel,
    PlanarPaperParameters,
    SystemModel,
    TaskSpace,
    paper_planar_system_from,
)

PAPER_VARIANTS = ("paper", "authors")


#: Parameters of the planar system that are lengths or masses: finite and > 0 (a link of zero
#: width has no inertia about z, a massless or zero-length link no dynamics to speak of).
_POSITIVE_PARAMETERS = ("link_mass", "link_inertia_mass", "link_length", "link_width",
                        "object_mass", "object_izz")


#: Largest magnitude of any number of a model or input (the core's kInputBound): products of up
#: to three of them, such as a mass times a squared length, stay finite.
INPUT_BOUND = _core.INPUT_BOUND


def real_array(name: str, value, shape: tuple | None = None, positive: bool = False) -> np.ndarray:
    """``value`` as a float64 array of real finite numbers of magnitude <= INPUT_BOUND (and
    > 0 if ``positive``), of ``shape`` if given; otherwise InvalidArgumentError naming ``name``
    (ArgumentTypeError for something that is not real numbers)."""
    try:
        x = np.asarray(value)
    except Exception:  # noqa: BLE001 - numpy refuses ragged or odd objects
        x = np.asarray([], dtype=object)
    if x.dtype.kind not in "biuf" or (x.size == 0 and shape is None):
        raise ArgumentTypeError(f"{name}: expected real numbers, got {value!r}"[:200])
    x = x.astype(float)
    if shape is not None and x.shape != tuple(shape):
        raise InvalidArgumentError(f"{name}: expected shape {tuple(shape)}, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InvalidArgumentError(f"{name}: expected finite values, got {value!r}"[:200])
    if np.any(np.abs(x) > INPUT_BOUND):
        raise InvalidArgumentError(f"{name}: expected |x| <= {INPUT_BOUND:g} (larger values "
                                   f"overflow the dynamics), got {value!r}"[:200])
    if positive and not np.all(x > 0):
        raise InvalidArgumentError(f"{name}: expected positive values, got {value!r}"[:200])
    return x


def _check_parameter(name: str, value) -> None:
    """A PlanarPaperParameters override: real finite numbers (lengths and masses > 0)."""
    real_array(name, value, positive=name in _POSITIVE_PARAMETERS)


def paper_planar_system(variant: str = "paper", **overrides) -> SystemModel:
    """The planar system of [Shahbazi] section IV, with q0 as its reference configuration.

    variant: "paper" (the printed text) or "authors" (what appear to be the authors' settings:
    q0's third joints at -pi/6, +pi/6, third link inertia from 1.5 kg, no gravity, joint damping
    2 N m s/rad). Keyword overrides set PlanarPaperParameters fields, e.g. ``gravity=0.0``.
    """
    if variant == "paper":
        params = PlanarPaperParameters.paper()
    elif variant == "authors":
        params = PlanarPaperParameters.authors()
    else:
        raise InvalidArgumentError(
            f"variant: expected one of {PAPER_VARIANTS}, got {variant!r}"
        )
    for name, value in overrides.items():
        if not hasattr(params, name) or name.startswith("_"):
            fields = sorted(n for n in dir(params) if not n.startswith("_") and n not in ("paper", "authors"))
            raise InvalidArgumentError(f"{name}: unknown parameter; expected one of {fields}")
        _check_parameter(name, value)
        setattr(params, name, value)
    if not overrides:
        return paper_planar_system_from(params)
    try:
        system = paper_planar_system_from(params)
        _check_regular_at_reference(system)
        return system
    except BimanualError as e:  # the overrides made a system the core refuses: name them
        given = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
        raise InvalidArgumentError(f"{', '.join(overrides)}: the system with {given} is "
                                   f"not valid: {e}"[:600]) from e


def _check_regular_at_reference(system: SystemModel) -> None:
    """One step at rest at the reference configuration (q0): raises SingularConfigurationError
    where the method is undefined there (e.g. a link of zero length)."""
    from bimanual._core import Controller

    c = Controller(system)
    q, v = system.reference_configuration, np.zeros(system.nv)
    c.compute_terms(q, v)
    z = np.zeros(system.k)
    c.step(q, v, c.terms()["z_o"], z, z)


def example_robot_data_dir() -> Path:
    """The `robots` folder of the example-robot-data package (URDFs ship inside the wheel)."""
    for entry in sys.path:
        candidate = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    raise InvalidArgumentError(
        "example-robot-data: expected the package's robots folder under "
        "<site-packages>/cmeel.prefix/share, found none; pip install example-robot-data"
    )


#: Baxter's joints that are not its arms' 14: locked at zero.
BAXTER_LOCKED_JOINTS = (
    "head_pan",
    "l_gripper_l_finger_joint",
    "l_gripper_r_finger_joint",
    "r_gripper_l_finger_joint",
    "r_gripper_r_finger_joint",
)

#: A two-handed holding posture of Baxter's arms in front of the robot, by joint name [rad].
BAXTER_HOLD_POSTURE = {
    "right_s0": 0.55, "right_s1": -0.55, "right_e0": 0.35, "right_e1": 1.25,
    "right_w0": -0.25, "right_w1": 0.85, "right_w2": 0.15,
    "left_s0": -0.55, "left_s1": -0.55, "left_e0": -0.35, "left_e1": 1.25,
    "left_w0": 0.25, "left_w1": 0.85, "left_w2": -0.15,
}


def configuration_from_names(system: SystemModel, values: dict[str, float]) -> np.ndarray:
    """The configuration q (nq) of a system of 1-DoF joints from joint names to angles."""
    names = system.joint_names
    missing = sorted(set(names) - set(values))
    unknown = sorted(set(values) - set(names))
    if missing or unknown or system.nq != len(names):
        raise InvalidArgumentError(
            f"values: expected one angle for each joint {names}, missing {missing}, unknown {unknown}"
        )
    return np.array([values[n] for n in names], dtype=float)


def baxter_box_system(
    q: np.ndarray | None = None,
    mass: float = 2.0,
    size: tuple[float, float, float] = (0.3, 0.2, 0.2),
) -> SystemModel:
    """Baxter's two arms (n = 14, spatial, k = 6) holding a solid box.

    Arm a is the right arm (grasp frame ``right_gripper``), arm b the left (``left_gripper``). The box's
    CoM sits midway between the hands at configuration ``q`` (default BAXTER_HOLD_POSTURE) with the
    world's orientation; the grasp placements follow from that pose, so the chain closes at q,
    which becomes the reference configuration.
    """
    mass = float(real_array("mass", mass, shape=(), positive=True))
    size = real_array("size", size, shape=(3,), positive=True)
    urdf = example_robot_data_dir() / "baxter_description" / "urdf" / "baxter.urdf"
    placeholder = ObjectModel()
    system = SystemModel.from_urdf_file(
        str(urdf), "right_gripper", "left_gripper", TaskSpace.SPATIAL, placeholder,
        list(BAXTER_LOCKED_JOINTS),
    )
    if q is None:
        q = configuration_from_names(system, BAXTER_HOLD_POSTURE)
    q = real_array("q", q, shape=(system.nq,))
    T_a, T_b = system.hand_poses(q)
    T_o = np.eye(4)
    T_o[:3, 3] = 0.5 * (T_a[:3, 3] + T_b[:3, 3])
    import pinocchio

    inertia = pinocchio.Inertia.FromBox(float(mass), *(float(x) for x in size)).inertia
    try:
        system.object = ObjectModel.from_poses(mass, inertia, T_o, T_a, T_b)
    except InvalidArgumentError as e:  # e.g. a box too light or too thin for a positive inertia
        raise InvalidArgumentError(f"mass, size: a box of {mass:g} kg and {tuple(size)} m is not "
                                   f"a valid object: {e}") from e
    system.reference_configuration = q
    return system


def from_pinocchio(model, frame_a: str, frame_b: str, task_space: TaskSpace,
                   obj: ObjectModel) -> SystemModel:
    """Build a SystemModel from a ``pinocchio.Model`` held in Python (the ``pin`` package).

    The model crosses into the C++ core as Pinocchio's Boost text archive
    (``model.saveToString()``): a one-time copy at construction whose cost grows with the model
    (time it with ``python examples/pinocchio_interop.py``); nothing of it happens in the loop.
    """
    if not hasattr(model, "saveToString"):
        raise InvalidArgumentError(
            f"model: expected a pinocchio.Model, got {type(model).__name__}"
        )
    return SystemModel.from_serialized_robot(model.saveToString(), frame_a, frame_b, task_space, obj)


def copy_system(system: SystemModel) -> SystemModel:
    """An independent copy of a system (robot through Pinocchio's text archive, the object, S,
    damping, gravity, reference configuration, further grasps and world contacts), e.g. to give a
    controller a rough object."""
    copy = SystemModel.from_serialized_robot(system.serialized_robot(), system.frame_a,
                                             system.frame_b, system.task_space, system.object)
    copy.gravity = np.asarray(system.gravity)
    copy.damping = np.asarray(system.damping)
    copy.actuation = np.asarray(system.actuation)
    copy.reference_configuration = np.asarray(system.reference_configuration)
    for frame, placement, kind in system.extra_grasps:
        copy.add_grasp(frame, placement, kind)
    for c in system.world_contacts:
        copy.add_world_contact(c["frame"], c["type"], c["friction"], c["half_length_x"],
                               c["half_length_y"])
    return copy


def to_pinocchio(system: SystemModel):
    """The system's robot as a ``pinocchio.Model`` (a copy through the text archive)."""
    import pinocchio

    model = pinocchio.Model()
    model.loadFromString(system.serialized_robot())
    return model


def effort_limits(system) -> np.ndarray:
    """The robot's joint effort limits from its model (the URDF's ``<limit effort>``), one per
    actuator; needs S = I. A joint without an effort limit (0 in the model) is an error naming it."""
    S = np.asarray(system.actuation)
    selection = S.shape[0] <= S.shape[1] and np.all((S == 0) | (S == 1)) and np.all(
        S.sum(axis=1) == 1) and np.all(S.sum(axis=0) <= 1)
    if not selection:
        raise InvalidArgumentError("torque_limits: 'urdf' needs one actuator per actuated joint "
                                   f"(S = I, or rows of I as for a floating base), got S of shape "
                                   f"{S.shape}")
    model = to_pinocchio(system)
    dof = np.argmax(S, axis=1)  # the degree of freedom of each actuator
    upper = np.asarray(model.upperEffortLimit, dtype=float)[dof]
    names = [model.names[j] for j in range(1, model.njoints) for _ in range(model.joints[j].nv)]
    names = [names[i] for i in dof]
    missing = [n for n, u in zip(names, upper) if not (u > 0 and np.isfinite(u))]
    if missing:
        raise InvalidArgumentError("torque_limits: 'urdf' needs an effort limit > 0 on every joint, "
                                   f"the model has none on {', '.join(missing)}")
    return upper
