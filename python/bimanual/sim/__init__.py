"""Simulation: the plants, the one closed loop, its log and its metrics.

``run(setup)`` drives a plant (``PinocchioPlant`` or ``MujocoPlant``, both ``Plant``s) with a
controller of the core and returns a ``Log``; ``metrics`` turns a log into numbers.
"""

from bimanual.sim.log import Log
from bimanual.sim.plant import PeriodRecord, Plant, PlantState, SimulationDiverged, substeps
from bimanual.sim.run import control_periods, make_controller, make_plant, plant_steps, run
from bimanual.sim.settings import (
    ControllerSettings,
    GraspSettings,
    ModelFreeSettings,
    MujocoPlantSettings,
    PinocchioPlantSettings,
    PlantSettings,
)
from bimanual.sim.setup import Setup

__all__ = ["ControllerSettings", "GraspSettings", "Log", "ModelFreeSettings", "MujocoPlantSettings",
           "PeriodRecord", "PinocchioPlantSettings", "Plant", "PlantSettings", "PlantState", "Setup",
           "SimulationDiverged", "control_periods", "make_controller", "make_plant", "plant_steps", "run",
           "substeps"]
