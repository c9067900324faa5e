"""What the robot's drivers deliver: wrist force/torque sensors and joint encoders ([sensors]).

``WristSensors`` turns the ideal readings of each sample, the wrench lambda_i that the object
applies on hand i (2, k: force, then moment, the controller's frame and sign; the MuJoCo plant's
``extras["ft_ideal"]``, ``bimanual.sim.mujoco_plant``), into the driver's output. A sample taken
at time t, for each sensor that exists (``wrists``):

1. ``y = ideal + bias + drift t + noise``: bias (k) constant, drift (k) per second from t = 0,
   white noise of std ``noise_force`` on the force axes and ``noise_moment`` on the moment axes;
2. saturation: each axis clipped to +- ``range_force`` / ``range_moment``, flagged
   (``saturated``);
3. the fault of ``fault_sensor`` from ``fault_time_s`` on (one of): ``bias_jump`` adds
   ``fault_size``; ``drift`` adds ``fault_size (t - fault_time_s)``; ``saturation`` clips to
   +- ``fault_size`` instead of the range; ``dropout`` delivers nothing; ``stuck`` repeats the
   last sample taken before the fault;
4. latency: the sample arrives round(``latency_s`` / period) samples later (a ring buffer);
   before the first one arrives nothing does;
5. on arrival it is lost with probability ``dropout_probability``, and always inside
   [``dropout_start_s``, ``dropout_end_s``).

A sample that does not arrive is a NaN row, flagged (``dropped``); a wrist without a sensor is
a NaN row, not flagged. ``Encoders`` read q: ``round((q + noise) / resolution) resolution``.

Both draw from numpy Generators seeded by ``[sensors] seed`` (two independent streams of one
SeedSequence), so a run is reproducible; ``reset()`` starts them again.
"""

from __future__ import annotations

import math

import numpy as np

from bimanual._core import InvalidArgumentError
from bimanual.sim.settings import SensorSettings


def axis_vector(values, k: int, name: str) -> np.ndarray:
    """(k) a setting written as nothing (0), one number (every axis) or k numbers."""
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size not in (0, 1, k):
        raise InvalidArgumentError(f"{name}: expected one number or k = {k} (force, then moment), "
                                   f"got {values.size}")
    if not np.all(np.isfinite(values)):
        raise InvalidArgumentError(f"{name}: expected finite numbers, got {values.tolist()}")
    return np.zeros(k) if values.size == 0 else np.broadcast_to(values, (k,)).copy()


def force_axes(k: int) -> np.ndarray:
    """(k) bool: the force axes of a task-space wrench (planar (f_x, f_y, m_z), spatial (f, m))."""
    return np.arange(k) < (2 if k == 3 else 3)


def _nonnegative(settings: SensorSettings, *names: str) -> None:
    for name in names:
        x = getattr(settings, name)
        if not (isinstance(x, (int, float)) and x >= 0 and not math.isnan(x)):
            raise InvalidArgumentError(f"{name}: expected a number >= 0, got {x!r}")


class WristSensors:
    """The two wrists' force/torque drivers (see the module docstring). ``read(t, ideal)`` once
    per sample, in time order, at the control rate ``rate_hz``."""

    def __init__(self, settings: SensorSettings, k: int, rate_hz: float):
        s = settings
        self.settings, self.k = s, int(k)
        _nonnegative(s, "noise_force", "noise_moment", "latency_s", "dropout_probability")
        if s.dropout_probability > 1:
            raise InvalidArgumentError(f"dropout_probability: expected a probability in [0, 1], "
                                       f"got {s.dropout_probability!r}")
        if not (s.range_force > 0 and s.range_moment > 0):
            raise InvalidArgumentError(f"range_force, range_moment: expected > 0, got "
                                       f"{s.range_force!r}, {s.range_moment!r}")
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise InvalidArgumentError(f"rate_hz: expected a positive rate, got {rate_hz!r}")
        self.present = np.array([s.wrists in ("a", "both"), s.wrists in ("b", "both")])  # (2)
        self.fault_row = "ab".index(s.fault_sensor) if s.fault_kind != "none" else -1
        if self.fault_row >= 0 and not self.present[self.fault_row]:
            raise InvalidArgumentError(f"fault_sensor: expected a wrist with a sensor (wrists = "
                                       f"{s.wrists!r}), got {s.fault_sensor!r}")
        force = force_axes(self.k)
        self.std = np.where(force, s.noise_force, s.noise_moment)  # (k)
        self.range = np.where(force, s.range_force, s.range_moment)  # (k)
        self.bias = axis_vector(s.bias, self.k, "bias")
        self.drift = axis_vector(s.drift, self.k, "drift")
        self.fault_size = axis_vector(s.fault_size, self.k, "fault_size")
        if s.fault_kind == "saturation" and not np.all(self.fault_size > 0):
            raise InvalidArgumentError(f"fault_size: expected the new range, numbers > 0, got "
                                       f"{self.fault_size.tolist()}")
        self.latency = int(round(s.latency_s * rate_hz))  #: [samples]
        self.reset()

    def reset(self) -> None:
        self._noise, self._loss = (np.random.default_rng(q)
                                   for q in np.random.SeedSequence(self.settings.seed).spawn(2))
        # samples on their way: (value (2, k), saturated (2)); None: nothing was taken yet
        self._line = [None] * (self.latency + 1)
        self._i = 0
        self._stuck = None  # the sample the stuck sensor repeats

    def _take(self, t: float, ideal: np.ndarray) -> tuple:
        """The sample taken at t: steps 1-3 of the module docstring."""
        s, k = self.settings, self.k
        y = ideal + self.bias + self.drift * t + self.std * self._noise.standard_normal((2, k))
        limit = np.broadcast_to(self.range, (2, k)).copy()
        missing = ~self.present
        j = self.fault_row
        active = j >= 0 and t >= s.fault_time_s
        if active:
            if s.fault_kind == "bias_jump":
                y[j] += self.fault_size
            elif s.fault_kind == "drift":
                y[j] += self.fault_size * (t - s.fault_time_s)
            elif s.fault_kind == "saturation":
                limit[j] = self.fault_size
            elif s.fault_kind == "dropout":
                missing = missing.copy()
                missing[j] = True
        saturated = np.any(np.abs(y) > limit, axis=1)
        y = np.clip(y, -limit, limit)
        if j >= 0 and s.fault_kind == "stuck":
            if not active or self._stuck is None:  # a fault at the first sample freezes that one
                self._stuck = (y[j].copy(), bool(saturated[j]))
            if active:
                y[j], saturated[j] = self._stuck
        y[missing] = np.nan
        return y, saturated & self.present, missing & self.present, bool(active)

    def read(self, t: float, ideal: np.ndarray) -> dict:
        """The driver's output at time t [s] for the ideal readings ``ideal`` (2, k) of that time:
        ``ft_measured`` (2, k) (NaN: nothing arrived), ``ft_saturated`` (2) and ``ft_dropped`` (2)
        bool, ``ft_fault_active`` (bool: the fault has started)."""
        ideal = np.asarray(ideal, dtype=float)
        if ideal.shape != (2, self.k):
            raise InvalidArgumentError(f"ideal: expected shape (2, {self.k}), got {ideal.shape}")
        s = self.settings
        sample = self._take(t, ideal)
        self._line[self._i] = sample
        self._i = (self._i + 1) % len(self._line)
        arrived = self._line[self._i]  # taken ``latency`` samples ago (the oldest on its way)
        if arrived is None:
            y, saturated = np.full((2, self.k), np.nan), np.zeros(2, bool)
            dropped = self.present.copy()
        else:
            y, saturated, dropped = arrived[0].copy(), arrived[1].copy(), arrived[2].copy()
        lost = self._loss.random(2) < s.dropout_probability  # drawn every sample: reproducible
        if s.dropout_start_s <= t < s.dropout_end_s:
            lost[:] = True
        lost &= self.present
        y[lost] = np.nan
        return {"ft_measured": y, "ft_saturated": saturated, "ft_dropped": dropped | lost,
                "ft_fault_active": sample[3]}


class Encoders:
    """Joint encoders: ``read(q)`` gives round((q + noise) / resolution) resolution, white noise of
    std ``encoder_noise`` [rad]; resolution 0: no rounding."""

    def __init__(self, settings: SensorSettings):
        _nonnegative(settings, "encoder_noise", "encoder_resolution")
        self.std = float(settings.encoder_noise)  # [rad]
        self.resolution = float(settings.encoder_resolution)  # [rad / count]
        self.seed = settings.seed
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(np.random.SeedSequence(self.seed).spawn(3)[2])

    def read(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        y = q + self.std * self._rng.standard_normal(q.shape) if self.std > 0 else q.copy()
        return np.round(y / self.resolution) * self.resolution if self.resolution > 0 else y


class Sensors:
    """The run loop's sensors of one setup: ``period(t, q, ideal)`` gives the log's extras of one
    control period (``bimanual.sim.run``): the wrist sensors (if any) at the end of the hold and
    the encoders' ``q_measured`` at its start."""

    def __init__(self, settings: SensorSettings, k: int, rate_hz: float):
        self.wrists = WristSensors(settings, k, rate_hz) if settings.wrists != "none" else None
        self.encoders = Encoders(settings)

    def period(self, t_end: float, q: np.ndarray, ideal: np.ndarray) -> dict:
        out = {"q_measured": self.encoders.read(q)}
        if self.wrists is not None:
            out.update(self.wrists.read(t_end, ideal))
        return out
