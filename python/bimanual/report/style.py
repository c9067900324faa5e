"""The one matplotlib setup of the reports, their save helper, number formatters and labels.

Importing this module selects matplotlib's Agg backend (files only, no display).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 7})

#: One colour per component or joint of a plot, in order.
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
#: The planar pose's components (x, y, theta): errors, and the rows of a planar force.
COMPONENTS = ("x", "y", "θ")
#: When the plant's force is compared with the prediction (``Log.force``).
SAMPLING_TEXT = {"after_update": "right after the torque update",
                 "end_of_hold": "at the end of the hold interval"}
SAMPLING_SHORT = {"after_update": "after update", "end_of_hold": "end of hold"}


def subplots(*args, **kwargs):
    """``plt.subplots`` with constrained layout (not an rc default: animations keep a fixed
    layout, and a figure without one would otherwise fall back to the rc default)."""
    kwargs.setdefault("layout", "constrained")
    return plt.subplots(*args, **kwargs)


def save(fig, out: Path, name: str, dpi: int) -> str:
    """Write ``fig`` to out/name, close it, return ``name``."""
    fig.savefig(Path(out) / name, dpi=dpi)
    plt.close(fig)
    return name


# --- numbers ---------------------------------------------------------------------------------
def num(x: float, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits, trailing zeros dropped; an exponent only outside
    [1e-3, 1e5). ``num(0.9999, 6)`` is "0.9999", ``num(0.9999)`` rounds to "1"."""
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    if 1e-3 <= abs(x) < 1e5:
        decimals = max(digits - 1 - int(math.floor(math.log10(abs(x)))), 0)
        text = f"{x:.{decimals}f}"
        text = text.rstrip("0").rstrip(".") if "." in text else text
        if float(text) != 0 and abs(float(text)) >= 1e5:  # rounded up past the range
            return num(float(text), digits)
        return text
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}e{int(exponent)}"


def vec(xs, digits: int = 3, scale: float = 1.0) -> str:
    """"(a, b, c)" of ``num(scale * x, digits)``."""
    return "(" + ", ".join(num(scale * float(x), digits) for x in np.ravel(xs)) + ")"


def planar_error(e) -> str:
    """A planar pose error (x [m], y [m], theta [rad]) as "… mm, … mm, …°"."""
    return f"{num(1000 * e[0])} mm, {num(1000 * e[1])} mm, {num(math.degrees(e[2]))}°"


def rate_label(rate_hz: float) -> str:
    """"200 Hz", "1 kHz"."""
    return f"{rate_hz / 1000:g} kHz" if rate_hz >= 1000 else f"{rate_hz:g} Hz"


def worst(values, names=COMPONENTS) -> tuple[float, str]:
    """The largest entry of ``values`` and the name of its component."""
    i = int(np.argmax(values))
    return float(values[i]), names[i]


# --- forces ----------------------------------------------------------------------------------
def force_components(k: int) -> tuple[str, ...]:
    """Names of the k components of one contact's force: planar (f_x, f_y, m_z), spatial (f, m)."""
    if k == 3:
        return ("f_x", "f_y", "m_z")
    if k == 6:
        return ("f_x", "f_y", "f_z", "m_x", "m_y", "m_z")
    raise ValueError(f"k: expected 3 (planar) or 6 (spatial), got {k}")


def force_unit(component: str) -> str:
    return "N" if component.startswith("f") else "N m"


def force_names(contact_names, k: int, units: bool = False) -> list[str]:
    """"a: f_x", ... contact by contact, the order of ``metrics.flat``; with units: "a: f_x [N]"."""
    return [f"{c}: {n}" + (f" [{force_unit(n)}]" if units else "")
            for c in contact_names for n in force_components(k)]


def tex(name: str) -> str:
    """Mathtext of "f_x" / "a: m_z": subscripts rendered."""
    head, _, comp = name.rpartition(" ")
    sym, _, sub = comp.partition("_")
    return f"{head} ${sym}_{{{sub}}}$".strip() if sub else name


# --- markdown --------------------------------------------------------------------------------
def table(header, rows) -> list[str]:
    """Lines of a markdown table."""
    return (["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
            + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows])
