"""The plan of a sweep: one plain-data ``Task`` per run, in a fixed order.

A task is what a Dask worker receives (the core's objects do not pickle): the base scenario's
document, its overrides and a seed. The seed comes from the sweep's seed, the group and the run's
index; the random draws of a run come from it alone, so a run is reproducible from its task and a
plan from its file. A drawn control rate is moved to the nearest rate whose period is a whole
number of plant steps.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from bimanual.sim.settings import PlantSettings
from bimanual.study.overrides import parse_override
from bimanual.study.sweep_file import Axis, Group, Sweep, flatten
from bimanual.study.toml_text import value as toml_value

RATE_KEY = "controller.rate_hz"
STEP_KEY = "plant.step_s"


@dataclass(frozen=True)
class Task:
    """One run, as plain data (what a Dask worker receives; the core's objects do not pickle)."""
    run_id: str
    group: str
    index: int
    seed: int
    scenario: str  # the base scenario's path (errors name it; relative URDFs start there)
    doc: dict
    overrides: Tuple[str, ...]
    axes: Dict[str, Any]  # axis label -> the run's value (a table's choice: its label)
    horizon_s: Optional[float] = None
    short: bool = False
    timeout_s: float = 900.0
    memory_gb: float = 4.0
    entry: str = "bimanual.study.sweep_child:run_scenario"

    def as_dict(self) -> dict:
        return {"run_id": self.run_id, "group": self.group, "index": self.index, "seed": self.seed,
                "scenario": self.scenario, "doc": self.doc, "overrides": list(self.overrides),
                "axes": self.axes, "horizon_s": self.horizon_s, "short": self.short,
                "timeout_s": self.timeout_s, "memory_gb": self.memory_gb, "entry": self.entry}

    @property
    def digest(self) -> str:
        """A hash of what the run computes (not of its limits): resume reruns a changed run."""
        what = {k: v for k, v in self.as_dict().items() if k not in ("timeout_s", "memory_gb")}
        text = json.dumps(what, sort_keys=True, default=str, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# --- planning --------------------------------------------------------------------------------------
def _label_of(axis: Axis, i: int, v) -> Any:
    if axis.labels:
        return axis.labels[i]
    if isinstance(v, dict):  # a table: "type=model_free, cost=torque"
        return ", ".join(f"{k}={x}" for k, x in flatten("", v))
    return v


def _draw(axis: Axis, rng: np.random.Generator):
    """(value, label) of a random axis."""
    n = axis.size
    if axis.kind == "choice":
        i = int(rng.integers(len(axis.params)))
        return axis.params[i], _label_of(axis, i, axis.params[i])
    if axis.kind == "ball":
        d = rng.normal(size=n)
        d /= max(np.linalg.norm(d), 1e-300)
        x = d * axis.params * rng.random() ** (1.0 / n)
    elif axis.kind == "uniform":
        x = rng.uniform(axis.params[0], axis.params[1], size=n)
    elif axis.kind == "loguniform":
        x = np.exp(rng.uniform(math.log(axis.params[0]), math.log(axis.params[1]), size=n))
    else:
        x = rng.normal(axis.params[0], axis.params[1], size=n)
    v = float(x[0]) if n == 1 and axis.kind != "ball" else [float(c) for c in x]
    return v, v


def _plant_step(doc: dict, overrides: List[str]) -> float:
    step = doc.get("plant", {}).get("step_s", PlantSettings().step_s) \
        if isinstance(doc.get("plant", {}), dict) else PlantSettings().step_s
    for text in overrides:
        names, value = parse_override(text)
        if ".".join(names) == STEP_KEY:
            step = value
    return float(step) if isinstance(step, (int, float)) and not isinstance(step, bool) else math.nan


def snap_rate(rate: float, step: float) -> float:
    """The rate nearest ``rate`` whose period is a whole number (>= 1) of plant steps."""
    if not (math.isfinite(rate) and rate > 0 and math.isfinite(step) and step > 0):
        return rate
    n = max(1, round(1.0 / (rate * step)))
    return 1.0 / (n * step)


def run_seed(sweep_seed: int, group: int, index: int) -> int:
    return int(np.random.SeedSequence([sweep_seed, group, index]).generate_state(1)[0])


def plan_group(sweep: Sweep, gi: int, g: Group, short: bool = False,
               limit: Optional[int] = None) -> List[Task]:
    spec = sweep.spec
    grid_axes = [a for a in g.axes if a.grid]
    random_axes = [a for a in g.axes if not a.grid]
    points = itertools.product(*[list(enumerate(a.params)) for a in grid_axes])
    tasks: List[Task] = []
    index = 0
    for point in points:
        for _ in range(g.runs):
            if limit is not None and len(tasks) >= limit:
                return tasks
            seed = run_seed(spec.seed, gi, index)
            rng = np.random.default_rng(seed)
            overrides = list(g.set)
            values: Dict[str, Any] = {}
            chosen = [(a, v, _label_of(a, i, v)) for a, (i, v) in zip(grid_axes, point)]
            chosen += [(a, *_draw(a, rng)) for a in random_axes]
            step = _plant_step(g.doc, overrides + [f"{k}={toml_value(x)}" for a, v, _ in chosen
                                                   for k, x in flatten(a.key, v)])
            for a, v, label in chosen:
                if a.key == RATE_KEY and not a.grid and isinstance(v, float):
                    v = label = snap_rate(v, step)
                overrides += [f"{k}={toml_value(x)}" for k, x in flatten(a.key, v)]
                values[a.label] = label
            overrides += [f"{k}={seed}" for k in spec.seed_keys]
            tasks.append(Task(run_id=f"{g.name}-{index:05d}", group=g.name, index=index,
                              seed=seed, scenario=str(g.scenario), doc=g.doc,
                              overrides=tuple(overrides), axes=values, horizon_s=spec.horizon_s,
                              short=short, timeout_s=spec.timeout_s, memory_gb=spec.memory_gb))
            index += 1
    return tasks


def plan(sweep: Sweep, short: bool = False) -> List[Task]:
    """Every run of the sweep, in a fixed order."""
    out: List[Task] = []
    for gi, g in enumerate(sweep.groups):
        out += plan_group(sweep, gi, g, short)
    return out
