"""The plant protocol: what the closed loop asks of a simulated robot holding the object.

A plant is an independent physics model of the arms and the object (it must not share the
controller's formulation, DESIGN.md). The loop only:

1. ``reset(q)``: the arms at rest at q, the object where grasp a puts it;
2. ``state()``: the arms' (q, v) and the object's CoM pose at the current time;
3. ``hold(tau, n_steps)``: apply tau for ``n_steps`` fine steps (a zero-order hold over one control
   period) and return a ``PeriodRecord`` of what happened.

Forces are per contact (``contact_names``), each a k-vector in the task space of the system
(planar (f_x, f_y, m_z), spatial (f, m)): the force and moment that the object applies on the
hand, world-aligned at the grasp point, linear part first — the controller's frame and sign.
Later additions (sensor readings, slip, external disturbances, a floating base) go into
``PeriodRecord.extras`` and ``PlantState.extras`` without changing the loop: the MuJoCo plant's
surface grasps put each pad's wrench, normal force and slip there, and ``dropped``, which ends the
run (``bimanual.sim.mujoco_plant``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

try:  # typing.Protocol with runtime checks (Python >= 3.8)
    from typing import Protocol, runtime_checkable
except ImportError:  # pragma: no cover
    from typing_extensions import Protocol, runtime_checkable  # type: ignore


class SimulationDiverged(RuntimeError):
    """The plant's state stopped being a simulation of the robot (non-finite values, or the
    engine's own warning): a physical failure of the run, not a bad input."""


@dataclass
class PlantState:
    """The plant at one instant."""

    t: float  #: [s] since reset
    q: np.ndarray  #: (nq) the arms' configuration
    v: np.ndarray  #: (nv) the arms' velocity
    T_o: np.ndarray  #: (4, 4) the object's CoM frame (planar systems: rotation about z)
    extras: dict = field(default_factory=dict)


@dataclass
class PeriodRecord:
    """What the plant saw during one hold of a torque (one control period)."""

    lambda_after: np.ndarray  #: (n_contacts, k) right after the torque update (state of t_k, new tau)
    lambda_end: np.ndarray  #: (n_contacts, k) at the end of the hold (state of t_(k+1), same tau)
    a_after: np.ndarray  #: (nv) the arms' acceleration right after the update
    a_end: np.ndarray  #: (nv) ... at the end of the hold
    a_mean: np.ndarray  #: (nv) (v(t_(k+1)) - v(t_k)) / period: what encoders would give
    closure_position: float  #: [m] largest weld mismatch over the period
    closure_orientation: float  #: [rad]
    extras: dict = field(default_factory=dict)


@runtime_checkable
class Plant(Protocol):
    """Implemented by ``PinocchioPlant`` and ``MujocoPlant`` (tests check both)."""

    name: str
    step_s: float  #: fine integration step [s]
    contact_names: tuple  #: ("a", "b"): one entry per contact of the forces

    def reset(self, q: np.ndarray) -> None: ...

    def state(self) -> PlantState: ...

    def hold(self, tau: np.ndarray, n_steps: int) -> PeriodRecord: ...


#: Plant steps per control period, at most: a 1 kHz loop over a 0.1 us step. More is not a finer
#: plant but a run that never ends (a step of 1e-9 s would mean a million steps per period).
MAX_SUBSTEPS = 10_000
#: Plant steps of one run, at most: about an hour of the Pinocchio plant (RK4) on one core.
MAX_PLANT_STEPS = 10_000_000
#: Memory of one run's log, at most [bytes]: it is allocated before the run starts.
MAX_LOG_BYTES = 2 * 1024 ** 3


def substeps(rate_hz: float, step_s: float) -> int:
    """Plant steps per control period, or 0 if the period is not a whole number (>= 1) of steps."""
    if not (np.isfinite(rate_hz) and np.isfinite(step_s) and rate_hz > 0 and step_s > 0):
        return 0
    n = round(1.0 / (rate_hz * step_s))
    return int(n) if n >= 1 and abs(n * step_s * rate_hz - 1.0) < 1e-9 else 0
