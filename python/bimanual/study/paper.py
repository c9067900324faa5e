"""The simulation study of [Shahbazi] section IV: variants, runs, rate sweep and summary.

Two named variants:

- ``paper``: the printed text (q0 as printed, gravity on, no joint damping). What the text leaves
  open is an assumption of ours, listed in ``ASSUMED``: arm bases at (+-0.25, 0), the triangle's
  corners, k_p = 200, k_d = 40, the direction and size of gravity. The plant's force is compared
  right after each torque update, and the model-free estimate (19) takes q-ddot at t - L itself
  (right after the torque update at t - L), which is how eq. (19) reads.
- ``authors``: what appear to be the authors' original settings: third joints of q0 at -pi/6 and
  +pi/6, third link's inertia computed with 1.5 kg, gravity off, viscous joint damping 2 N m s/rad
  in model and plant, forces sampled and the model-free previous q-ddot taken at the end of each
  hold interval.

Runs: case 1 (min 1/2 tau^T tau, W = I), case 2 (min 1/2 lambda^T lambda, W_lambda = I), the
object-model-free controller (case 1's cost, M_bar_o = diag(1 kg, 1 kg, 0.1 kg m^2), CoM assumed
midway between the grasp points) at several loop rates, with each q-ddot sampling of eq. (19) and
each first estimate. Every run is ``bimanual.sim.run`` on the Pinocchio plant.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from bimanual._core import InvalidArgumentError, PlanarPaperParameters, SystemModel
from bimanual.sim import plant_steps
from bimanual.sim import run as sim_run
from bimanual.sim.plant import substeps
from bimanual.sim.settings import (
    IMPERFECTION_KEYS,
    INITIAL_ESTIMATES,
    TDE_ACCELERATIONS,
    ControllerSettings,
    ModelFreeSettings,
    PlantSettings,
)
from bimanual.sim.setup import Setup
from bimanual.sim.spatial import planar_pose
from bimanual.sim.trajectory import PiecewiseQuintic
from bimanual.study.paper_record import FORCE_SAMPLING, run_record
from bimanual.systems import paper_planar_system

SCHEMA = 2  #: 2: the force metrics carry the variant's sampling instant (see run_record)
VARIANTS = ("paper", "authors")

#: What the paper states, for the report's comparison (section IV-B).
PAPER_CLAIMS = {
    "model_free_worst_error_pct_200hz": 24.6,  # "the least accuracy, in the y component"
    "model_free_worst_error_pct_1000hz": 7.1,
    "model_free_worst_component": "y",
}

TRIANGLE = ((0.0, 0.9, 0.0), (-0.5, 0.5, math.pi / 3), (0.5, 0.5, -math.pi / 3))
SWEEP_RATES_HZ = (100.0, 125.0, 160.0, 200.0, 250.0, 400.0, 500.0, 800.0, 1000.0, 2000.0)

#: Settings the paper does not print: our assumptions (the report marks them).
ASSUMED = ("base_x_a", "base_x_b", "corners", "gravity", "kp", "kd", "damping", "link_inertia_mass",
           "tde_acceleration", "force_sampling", "model_free_initial_estimate", "plant")


#: The one home of the planar system's numbers is the core (PlanarPaperParameters); of the
#: controllers' defaults, bimanual.sim.settings. The study's fields start from them.
_SYSTEM = {"paper": PlanarPaperParameters.paper(), "authors": PlanarPaperParameters.authors()}
_P, _C, _MF = _SYSTEM["paper"], ControllerSettings(), ModelFreeSettings()


def _system_fields(variant: str) -> dict:
    """The PlanarPaperParameters of a variant as VariantSettings fields."""
    p = _SYSTEM[variant]
    return {"base_x_a": p.base_x_a, "base_x_b": p.base_x_b, "q0": tuple(np.asarray(p.q0).tolist()),
            "link_mass": tuple(p.link_mass), "link_inertia_mass": tuple(p.link_inertia_mass),
            "link_length": tuple(p.link_length), "link_width": p.link_width,
            "object_mass": p.object_mass, "object_izz": p.object_izz,
            "object_z0": tuple(np.asarray(p.object_z0).tolist()), "gravity": p.gravity,
            "damping": p.damping}


@dataclass(frozen=True)
class VariantSettings:
    """Everything a reproduction depends on. Units in the comments; angles in radians."""

    name: str = "paper"
    # --- the planar system (PlanarPaperParameters; defaults: its paper() values) ---
    base_x_a: float = _P.base_x_a  #: arm a's base (x, 0), the "right arm" of Figs. 4, 5, 9 [m]
    base_x_b: float = _P.base_x_b  #: arm b's base [m]
    q0: tuple = tuple(np.asarray(_P.q0).tolist())  #: initial joint positions, arm a then b [rad]
    link_mass: tuple = tuple(_P.link_mass)  #: [kg]
    link_inertia_mass: tuple = tuple(_P.link_inertia_mass)  #: masses the links' I_zz use [kg]
    link_length: tuple = tuple(_P.link_length)  #: [m]
    link_width: float = _P.link_width  #: w of the cuboid links [m]
    object_mass: float = _P.object_mass  #: m_o [kg]
    object_izz: float = _P.object_izz  #: I_zz,o [kg m^2]
    object_z0: tuple = tuple(np.asarray(_P.object_z0).tolist())  #: pose at q0 (x [m], y [m], theta [rad])
    gravity: float = _P.gravity  #: along -y [m/s^2]
    damping: float = _P.damping  #: viscous joint damping, model and plant [N m s/rad]
    # --- the reference (Fig. 2): a closed triangle of quintic segments ---
    corners: tuple = TRIANGLE  #: (x [m], y [m], theta [rad]) corners, starting at z_o,0
    duration_s: float = 4.5  #: whole triangle, three equal sides [s]
    horizon_s: float | None = None  #: simulated time; None = duration_s [s]
    # --- the controllers ---
    kp: float = _C.kp  #: object PD of eq. (21) [1/s^2]
    kd: float = _C.kd  #: [1/s]
    control_rate_hz: float = _C.rate_hz  #: rate of cases 1 and 2 [Hz]
    model_free_rates_hz: tuple = (200.0, 1000.0)  #: the two model-free runs [Hz]
    model_free_mass: float = _MF.mass  #: M_bar_o = diag(m, m, I) [kg]
    model_free_inertia: tuple = _MF.inertia  #: inertia diagonal; the plane uses zz [kg m^2]
    delay_steps: int = _MF.delay_steps  #: L in control periods (L = 5 ms at 200 Hz)
    tde_acceleration: str = _MF.tde_acceleration  #: q-ddot(t - L) of eq. (19): TDE_ACCELERATIONS
    model_free_initial_estimate: str = _MF.initial_estimate  #: H before the first estimate
    force_sampling: str = "after_update"  #: when the plant's true force is compared
    sweep_rates_hz: tuple = SWEEP_RATES_HZ  #: model-free force prediction error vs rate [Hz]
    # --- the plant ---
    plant: PlantSettings = field(default_factory=PlantSettings)
    # --- outputs ---
    gif_frames: int = 60  #: frames of motion.gif
    gif_dpi: int = 80
    figure_dpi: int = 120

    def validate(self) -> None:
        for key, value, choices in (("name", self.name, VARIANTS),
                                    ("force_sampling", self.force_sampling, FORCE_SAMPLING),
                                    ("tde_acceleration", self.tde_acceleration, TDE_ACCELERATIONS),
                                    ("model_free_initial_estimate", self.model_free_initial_estimate,
                                     INITIAL_ESTIMATES)):
            if value not in choices:
                raise InvalidArgumentError(f"{key}: expected one of {choices}, got {value!r}")
        for rate in (self.control_rate_hz, *self.model_free_rates_hz, *self.sweep_rates_hz):
            if substeps(rate, self.plant.step_s) < 1:
                raise InvalidArgumentError(
                    f"control rate {rate} Hz: expected a period that is a whole number (>= 1) of "
                    f"plant steps of {self.plant.step_s} s")

    @property
    def horizon(self) -> float:
        return self.duration_s if self.horizon_s is None else self.horizon_s

    def fast(self) -> "VariantSettings":
        """The test mode: the first side of the triangle only, fewer sweep points, small GIF."""
        return replace(self, horizon_s=self.duration_s / 3, sweep_rates_hz=(100.0, 200.0, 1000.0, 2000.0),
                       gif_frames=12, gif_dpi=40, figure_dpi=60)

    def system(self) -> SystemModel:
        """The planar system of these settings (every parameter passed explicitly)."""
        return paper_planar_system(
            "paper",
            base_x_a=self.base_x_a, base_x_b=self.base_x_b, q0=np.array(self.q0, dtype=float),
            link_mass=list(self.link_mass), link_inertia_mass=list(self.link_inertia_mass),
            link_length=list(self.link_length), link_width=self.link_width,
            object_mass=self.object_mass, object_izz=self.object_izz,
            object_z0=np.array(self.object_z0, dtype=float), gravity=self.gravity,
            damping=self.damping)

    def reference(self) -> PiecewiseQuintic:
        return PiecewiseQuintic.closed_loop(self.corners, self.duration_s)


def variant_settings(name: str, fast: bool = False) -> VariantSettings:
    if name == "paper":
        s = VariantSettings(name="paper")
    elif name == "authors":
        s = VariantSettings(name="authors", **_system_fields("authors"),
                            tde_acceleration="end_of_hold", force_sampling="end_of_hold")
    else:
        raise InvalidArgumentError(f"variant: expected one of {VARIANTS}, got {name!r}")
    return s.fast() if fast else s


@dataclass(frozen=True)
class PlannedRun:
    kind: str  #: "case1", "case2" or "model_free"
    rate_hz: float
    tde_acceleration: str
    initial_estimate: str

    @property
    def key(self) -> str:
        return f"model_free_{int(round(self.rate_hz))}hz" if self.kind == "model_free" else self.kind


def setup_of(settings: VariantSettings, run: PlannedRun) -> Setup:
    """The setup of one run of the study: the same object a scenario file would give."""
    controller = ControllerSettings(
        type="model_free" if run.kind == "model_free" else "full_model",
        cost="contact_force" if run.kind == "case2" else "torque",
        rate_hz=run.rate_hz, kp=settings.kp, kd=settings.kd,
        model_free=ModelFreeSettings(mass=settings.model_free_mass,
                                     inertia=tuple(settings.model_free_inertia),
                                     delay_steps=settings.delay_steps,
                                     initial_estimate=run.initial_estimate,
                                     tde_acceleration=run.tde_acceleration))
    system = settings.system()
    return Setup(name=f"planar_paper_{settings.name}_{run.key}", system=system,
                 q0=np.asarray(system.reference_configuration), reference=settings.reference(),
                 T_o0=planar_pose(settings.object_z0), controller=controller, plant=settings.plant,
                 horizon_s=settings.horizon)


def planned_runs(settings: VariantSettings) -> list[PlannedRun]:
    """The two cases, the model-free rates and the sweep under the variant's q-ddot sampling and
    first estimate; then the model-free rates under the other samplings and first estimates."""
    tde, ie = settings.tde_acceleration, settings.model_free_initial_estimate
    runs = [PlannedRun("case1", settings.control_rate_hz, tde, ie),
            PlannedRun("case2", settings.control_rate_hz, tde, ie)]
    rates = sorted(set(settings.model_free_rates_hz) | set(settings.sweep_rates_hz))
    runs += [PlannedRun("model_free", r, tde, ie) for r in rates]
    runs += [PlannedRun("model_free", r, other, ie) for r in settings.model_free_rates_hz
             for other in TDE_ACCELERATIONS if other != tde]
    runs += [PlannedRun("model_free", r, tde, other) for r in settings.model_free_rates_hz
             for other in INITIAL_ESTIMATES if other != ie]
    return runs


def plant_steps_of(settings: VariantSettings) -> int:
    """Plant steps of all the runs (for a progress bar)."""
    return sum(plant_steps(setup_of(settings, r)) for r in planned_runs(settings))


def _error_record(s: dict) -> dict:
    keys = [f"force_prediction_error_pct_{m}" for m in FORCE_SAMPLING]
    keys += [f"force_prediction_error_max_pct_{m}" for m in FORCE_SAMPLING]
    return {**{k: s[k] for k in keys}, "tracking_error_max": s["tracking_error_max"]}


def run_variant(settings: VariantSettings, progress: Callable[[int], None] | None = None,
                on_run: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """All runs of one variant. Returns (the summary as in summary.json, logs by key).

    The logs hold the headline runs ("case1", "case2", "model_free_<rate>hz") and, under
    ("initial_estimate", rate, choice), the model-free runs of each first estimate."""
    settings.validate()
    wall0 = time.perf_counter()
    tde, ie = settings.tde_acceleration, settings.model_free_initial_estimate
    logs: dict = {}
    records: dict[PlannedRun, dict] = {}
    for run in planned_runs(settings):
        if on_run is not None:
            extra = [x for x, own in ((f"q-ddot {run.tde_acceleration}", run.tde_acceleration == tde),
                                      (f"H0 {run.initial_estimate}", run.initial_estimate == ie)) if not own]
            on_run(", ".join([run.key, *extra]))
        log = sim_run(setup_of(settings, run), progress=progress)
        records[run] = run_record(log, settings.force_sampling)
        headline = run.tde_acceleration == tde and run.initial_estimate == ie
        if headline and (run.kind != "model_free" or run.rate_hz in settings.model_free_rates_hz):
            logs[run.key] = log
        if run.kind == "model_free" and run.tde_acceleration == tde and run.rate_hz in settings.model_free_rates_hz:
            logs[("initial_estimate", run.rate_hz, run.initial_estimate)] = log
    own = {r: rec for r, rec in records.items() if r.tde_acceleration == tde and r.initial_estimate == ie}
    runs = {r.key: rec for r, rec in own.items()
            if r.kind != "model_free" or r.rate_hz in settings.model_free_rates_hz}
    sweep = [{"control_rate_hz": float(r.rate_hz),
              "force_prediction_error_pct": rec["force_prediction_error_pct"],
              "force_prediction_error_max_pct": rec["force_prediction_error_max_pct"],
              **_error_record(rec)}
             for r, rec in sorted(own.items(), key=lambda x: x[0].rate_hz)
             if r.kind == "model_free" and r.rate_hz in settings.sweep_rates_hz]
    tde_comparison = [{"control_rate_hz": float(r.rate_hz), "tde_acceleration": r.tde_acceleration,
                       **_error_record(rec)}
                      for r, rec in records.items() if r.kind == "model_free" and r.initial_estimate == ie
                      and r.rate_hz in settings.model_free_rates_hz]
    tde_comparison.sort(key=lambda x: (x["control_rate_hz"], TDE_ACCELERATIONS.index(x["tde_acceleration"])))
    initial = [{"control_rate_hz": float(r.rate_hz), "initial_estimate": r.initial_estimate,
                **_error_record(rec),
                **{f"{key}{suffix}": rec[f"{key}{suffix}"]
                   for key in ("force_prediction_error_max_time_s", "startup_force_error_max")
                   for suffix in ("", *(f"_{m}" for m in FORCE_SAMPLING))}}
               for r, rec in records.items() if r.kind == "model_free" and r.tde_acceleration == tde
               and r.rate_hz in settings.model_free_rates_hz]
    initial.sort(key=lambda x: (x["control_rate_hz"], INITIAL_ESTIMATES.index(x["initial_estimate"])))
    summary = {
        "schema": SCHEMA,
        "variant": settings.name,
        "runs": runs,
        "rate_sweep": sweep,
        "tde_comparison": tde_comparison,
        "initial_estimate_comparison": initial,
        "fast": settings.horizon_s is not None,
        "settings": settings_dict(settings),
        "assumed_settings": list(ASSUMED),
        "paper_claims": dict(PAPER_CLAIMS),
        "simulation_wall_time_s": time.perf_counter() - wall0,
    }
    return summary, logs


def settings_dict(settings: VariantSettings) -> dict:
    d = asdict(settings)
    plant = d["plant"]
    fields = PlantSettings.__dataclass_fields__
    for name in IMPERFECTION_KEYS:  # the ideal plant's (the study's): as the record was before
        if plant[name] == fields[name].default:
            del plant[name]
    # schema 1's flat plant keys, then the nested settings of the one PlantSettings
    d["plant"] = {"step_s": plant["step_s"], **plant["pinocchio"], **plant}
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
