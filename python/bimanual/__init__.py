"""bimanual: analytic inverse dynamics and contact forces for two arms rigidly holding one object.

Implements Shahbazi, Lee, Caldwell, Tsagarakis, "Inverse Dynamics Control of Bimanual Object
Manipulation Using Orthogonal Decomposition: An Analytic Approach" (see docs/references.md).
"""

from bimanual._core import (
    ArgumentTypeError,
    BimanualError,
    CallOrderError,
    Check,
    Controller,
    CostKind,
    InitialEstimate,
    InvalidArgumentError,
    ModelFileError,
    ModelFreeController,
    ObjectModel,
    ObjectReference,
    PlanarPaperParameters,
    Route,
    SingularConfigurationError,
    Status,
    StepReport,
    SystemModel,
    TaskSpace,
    UnknownFrameError,
    force_split,
    grasp_matrix,
    log3,
    projector_dynamically_consistent,
    projector_pseudo_inverse,
    rough_object_midway,
    torque_with_projector,
    weighted_pseudo_inverse,
)
from bimanual.systems import (
    baxter_box_system,
    example_robot_data_dir,
    from_pinocchio,
    paper_planar_system,
    to_pinocchio,
)

__version__ = "0.1.0"

__all__ = [
    "BimanualError",
    "CallOrderError",
    "Controller",
    "CostKind",
    "InitialEstimate",
    "InvalidArgumentError",
    "ModelFileError",
    "ModelFreeController",
    "ObjectModel",
    "ObjectReference",
    "PlanarPaperParameters",
    "SingularConfigurationError",
    "SystemModel",
    "TaskSpace",
    "UnknownFrameError",
    "baxter_box_system",
    "example_robot_data_dir",
    "force_split",
    "from_pinocchio",
    "grasp_matrix",
    "log3",
    "paper_planar_system",
    "projector_dynamically_consistent",
    "projector_pseudo_inverse",
    "rough_object_midway",
    "to_pinocchio",
    "torque_with_projector",
    "weighted_pseudo_inverse",
]
