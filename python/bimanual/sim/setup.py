"""What one closed-loop run needs: the system, its start, the object reference, the settings."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimanual._core import SystemModel, TaskSpace
from bimanual.sim.settings import (
    ControllerSettings,
    GraspSettings,
    IdentificationSettings,
    MonitorSettings,
    PlantSettings,
    SensorSettings,
)


@dataclass
class Setup:
    """A scenario file or a variant of the paper's study, turned into objects.

    ``reference.sample(t)`` gives (pose, v (k), vdot (k)): the object CoM's pose (planar: z =
    (x, y, theta); spatial: 4x4), world-aligned velocity and acceleration, linear part first, as
    ``Controller.step`` takes them.
    """

    name: str
    system: SystemModel  #: the true system: the plant's, and the full-model controller's
    q0: np.ndarray  #: (nq) initial configuration; the chain closes there
    reference: Any  #: PiecewiseQuintic (planar) or SE3Quintic (spatial)
    T_o0: np.ndarray  #: (4, 4) the object's CoM pose at q0
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    plant: PlantSettings = field(default_factory=PlantSettings)
    grasp: GraspSettings = field(default_factory=GraspSettings)  #: welds, or pads and friction
    monitor: MonitorSettings = field(default_factory=MonitorSettings)  #: fusion, residual tests
    identification: IdentificationSettings = field(default_factory=IdentificationSettings)
    sensors: SensorSettings = field(default_factory=SensorSettings)  #: wrist F/T, encoders
    horizon_s: float = 1.0  #: simulated time [s]
    urdf: Path | None = None  #: the robot's URDF (MuJoCo builds its model from it); None: built in
    q_locked: dict = field(default_factory=dict)  #: locked joint -> value [rad or m]
    object_size: tuple | None = None  #: box edge lengths, for drawing [m]
    contact_radii: tuple = ()  #: per world contact: a wheel's radius (MuJoCo's sphere) [m]
    description: str = ""

    @property
    def planar(self) -> bool:
        return self.system.task_space == TaskSpace.PLANAR

    @property
    def k(self) -> int:
        return int(self.system.k)
