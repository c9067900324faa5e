"""The time series of one closed-loop run: one row per control step k, at t_k = k / rate.

Forces are stored per contact (``contact_names``; today the two grasps "a" and "b"), each in the
task space of the system (k = 3 in the plane: (f_x, f_y, m_z); k = 6 in space: (f, m)): the force
and moment of the object on the hand, world-aligned at the grasp point, linear part first
[N, N m]. Arrays are NaN-poisoned at creation, so a value the loop did not write cannot pass for
a result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bimanual.sim.spatial import planar_coordinates


@dataclass
class Log:
    name: str
    plant: str  #: "pinocchio" or "mujoco"
    controller: str  #: "full_model" or "model_free"
    cost: str  #: "torque" or "contact_force"
    control_rate_hz: float
    plant_step_s: float
    planar: bool
    contact_names: tuple
    t: np.ndarray  #: (N) [s]
    T_des: np.ndarray  #: (N, 4, 4) the reference of the object's CoM frame
    T_o: np.ndarray  #: (N, 4, 4) the plant's object CoM frame at t_k
    pose_error: np.ndarray  #: (N, k) planar (x, y, theta wrapped); spatial (p_des - p, log3(R_des R^T))
    controlled_point_error: np.ndarray  #: (N, k) error of the frame the controller tracks
    q: np.ndarray  #: (N, nq)
    v: np.ndarray  #: (N, nv)
    tau: np.ndarray  #: (N, nu) [N m]
    lambda_hat: np.ndarray  #: (N, nc, k) the controller's force: eqs. (12), (2); model-free: (14)
    lambda_m_hat: np.ndarray  #: (N, nc, k) its motion-inducing part, eq. (16)
    lambda_s_hat: np.ndarray  #: (N, nc, k) its squeeze part
    lambda_after: np.ndarray  #: (N, nc, k) the plant's force right after the torque update at t_k
    lambda_end: np.ndarray  #: (N, nc, k) ... at the end of the hold, t_(k+1)^-
    G: np.ndarray  #: (N, nc, k, k) the grasp matrix blocks G_oi of eq. (3) at the plant's state
    closure_position: np.ndarray  #: (N) largest weld mismatch over the period [m]
    closure_orientation: np.ndarray  #: (N) [rad]
    valid: np.ndarray  #: (N) bool: steps the prediction error counts (model-free: estimate ready)
    wall_time_s: float = 0.0
    extras: dict = field(default_factory=dict)  #: the plants' PeriodRecord.extras, a list per key
    stopped: str = ""  #: why the run ended before its horizon ("": it did not)
    #: per-run records of the monitor (``bimanual.sim.monitoring``): injected events, the
    #: detections, the identification's summary
    records: dict = field(default_factory=dict)

    @classmethod
    def empty(cls, n: int, nq: int, nv: int, nu: int, k: int, contact_names: tuple, **meta) -> "Log":
        nc = len(contact_names)
        f = lambda *shape: np.full((n, *shape), np.nan)  # noqa: E731
        return cls(contact_names=tuple(contact_names), t=f(), T_des=f(4, 4), T_o=f(4, 4),
                   pose_error=f(k), controlled_point_error=f(k), q=f(nq), v=f(nv), tau=f(nu),
                   lambda_hat=f(nc, k), lambda_m_hat=f(nc, k), lambda_s_hat=f(nc, k),
                   lambda_after=f(nc, k), lambda_end=f(nc, k), G=f(nc, k, k), closure_position=f(),
                   closure_orientation=f(), valid=np.ones(n, dtype=bool), **meta)

    @staticmethod
    def bytes_per_step(nq: int, nv: int, nu: int, k: int, nc: int) -> int:
        """Memory of one row of the arrays ``empty`` allocates [bytes]."""
        floats = 1 + 2 * 16 + 2 * k + nq + nv + nu + 5 * nc * k + nc * k * k + 2
        return 8 * floats + 1

    def truncate(self, n: int) -> None:
        """Keep the first n rows (a run that stopped early)."""
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray) and value.shape[:1] == self.t.shape[:1] and name != "t":
                setattr(self, name, value[:n])
        self.t = self.t[:n]
        self.extras = {key: values[:n] for key, values in self.extras.items()}

    # --- views -------------------------------------------------------------------------------
    @property
    def k(self) -> int:
        return self.pose_error.shape[1]

    @property
    def p_o(self) -> np.ndarray:
        """(N, 3) the object's CoM [m]."""
        return self.T_o[:, :3, 3]

    @property
    def z_o(self) -> np.ndarray:
        """(N, 3) planar (x, y, theta) of the object's CoM frame."""
        return np.array([planar_coordinates(T) for T in self.T_o])

    @property
    def z_des(self) -> np.ndarray:
        return np.array([planar_coordinates(T) for T in self.T_des])

    def force(self, sampling: str) -> np.ndarray:
        """(N, nc, k) the plant's force sampled "after_update" or at the "end_of_hold"."""
        if sampling == "after_update":
            return self.lambda_after
        if sampling == "end_of_hold":
            return self.lambda_end
        raise ValueError(f"sampling: expected 'after_update' or 'end_of_hold', got {sampling!r}")
