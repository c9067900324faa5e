"""The figures of a sweep (``bimanual sweep``): each metric over the axes, and the success map.

- grid sweeps: one numeric axis, each metric's curve (median over repeats, 10-90 % band when a
  grid point has several runs), one line per group; two axes, a heat map per metric;
- random sweeps: each metric against each numeric axis, the runs as dots, the median and the
  10-90 % band in bins; the success rate over two axes in bins (one panel per group), with the
  runs that did not end (an error, a divergence, a crash) marked.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from bimanual.report.style import COLORS, save, subplots

DPI = 110
MAX_PANELS = 8  # axes per metric figure


def _numeric(rows: List[dict], column: str) -> bool:
    vals = [r.get(column) for r in rows if r.get(column) is not None]
    return bool(vals) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def numeric_axes(rows: List[dict], labels: List[str]) -> List[str]:
    return [a for a in labels if _numeric(rows, f"axis:{a}")]


def _values(rows, column):
    return np.array([np.nan if r.get(column) is None else float(r[column]) for r in rows])


def _metric_label(m) -> str:
    return f"{m.name} [{m.unit}]" if m.unit else m.name


def _binned(x, y, edges):
    """Per bin: centre, median, 10 % and 90 % quantiles (bins without data dropped)."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (x >= lo) & (x <= hi) & np.isfinite(y)
        if np.count_nonzero(sel) >= 1:
            q = np.quantile(y[sel], [0.1, 0.5, 0.9])
            out.append((0.5 * (lo + hi), q[1], q[0], q[2]))
    return np.array(out).reshape(-1, 4)


def _edges(x, bins: int, log: bool = False):
    """Bin edges over the values (log-spaced for an axis drawn or spaced in log)."""
    x = x[np.isfinite(x)]
    lo, hi = (float(np.min(x)), float(np.max(x))) if x.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    if log and lo > 0:
        return np.geomspace(lo, hi, bins + 1)
    return np.linspace(lo, hi, bins + 1)


def categorical_axes(rows: List[dict], labels: List[str]) -> List[str]:
    """Axes whose values are names (a choice of tables, labelled values)."""
    out = []
    for a in labels:
        vals = [r.get(f"axis:{a}") for r in rows if r.get(f"axis:{a}") is not None]
        if vals and all(isinstance(v, str) for v in vals) and len(set(vals)) <= 12:
            out.append(a)
    return out


def grid_curves(rows, metrics, axis: str, groups: List[str], out: Path) -> Optional[str]:
    """Each metric against one grid axis: median over the runs of a grid point, 10-90 % band."""
    n = len(metrics)
    if not n:
        return None
    cols = min(n, 3)
    fig, axs = subplots((n + cols - 1) // cols, cols, figsize=(4.2 * cols, 3.0 * ((n + cols - 1) // cols)),
                        squeeze=False)
    for i, m in enumerate(metrics):
        ax = axs[i // cols][i % cols]
        for gi, g in enumerate(groups):
            sub = [r for r in rows if r["group"] == g and r["status"] == "ok"]
            x, y = _values(sub, f"axis:{axis}"), _values(sub, f"metric:{m.name}")
            xs = np.unique(x[np.isfinite(x)])
            if not xs.size:
                continue
            q = np.array([np.nanquantile(y[x == v], [0.1, 0.5, 0.9]) if np.any(np.isfinite(y[x == v]))
                          else [np.nan] * 3 for v in xs])
            c = COLORS[gi % len(COLORS)]
            ax.plot(xs, q[:, 1], "o-", color=c, ms=3, label=g if len(groups) > 1 else None)
            if any(np.count_nonzero(x == v) > 1 for v in xs):
                ax.fill_between(xs, q[:, 0], q[:, 2], color=c, alpha=0.2, lw=0)
        ax.set_xlabel(axis)
        ax.set_ylabel(_metric_label(m))
        if xs.size and xs.min() > 0 and xs.max() / xs.min() > 8:
            ax.set_xscale("log")
        if len(groups) > 1:
            ax.legend()
    for j in range(n, axs.size):
        axs[j // cols][j % cols].set_visible(False)
    return save(fig, out, "metrics.png", DPI)


def heat_maps(rows, metrics, axes2: List[str], out: Path) -> Optional[str]:
    """Each metric's median over two grid axes."""
    a, b = axes2
    ok = [r for r in rows if r["status"] == "ok"]
    xa, xb = np.unique(_values(ok, f"axis:{a}")), np.unique(_values(ok, f"axis:{b}"))
    xa, xb = xa[np.isfinite(xa)], xb[np.isfinite(xb)]
    if not (xa.size and xb.size and metrics):
        return None
    n = len(metrics)
    cols = min(n, 3)
    fig, axs = subplots((n + cols - 1) // cols, cols, figsize=(4.4 * cols, 3.4 * ((n + cols - 1) // cols)),
                        squeeze=False)
    va, vb = _values(ok, f"axis:{a}"), _values(ok, f"axis:{b}")
    for i, m in enumerate(metrics):
        ax = axs[i // cols][i % cols]
        y = _values(ok, f"metric:{m.name}")
        z = np.full((xb.size, xa.size), np.nan)
        for ia, u in enumerate(xa):
            for ib, w in enumerate(xb):
                sel = (va == u) & (vb == w) & np.isfinite(y)
                if np.any(sel):
                    z[ib, ia] = np.median(y[sel])
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(xa.size), [f"{v:g}" for v in xa], rotation=45)
        ax.set_yticks(range(xb.size), [f"{v:g}" for v in xb])
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title(_metric_label(m), fontsize=8)
        fig.colorbar(im, ax=ax)
    for j in range(n, axs.size):
        axs[j // cols][j % cols].set_visible(False)
    return save(fig, out, "heat_maps.png", DPI)


def _categories(ax, ok, a: str, m, groups: List[str]) -> None:
    """A named axis: per name and group, the median and the 10-90 % range of the metric."""
    names = sorted({r[f"axis:{a}"] for r in ok if r.get(f"axis:{a}") is not None})
    width = 0.8 / max(len(groups), 1)
    for gi, g in enumerate(groups):
        c = COLORS[gi % len(COLORS)]
        for ni, name in enumerate(names):
            y = _values([r for r in ok if r["group"] == g and r.get(f"axis:{a}") == name],
                        f"metric:{m.name}")
            y = y[np.isfinite(y)]
            if not y.size:
                continue
            x = ni + (gi - (len(groups) - 1) / 2) * width
            q = np.quantile(y, [0.1, 0.5, 0.9])
            ax.plot(np.full(y.size, x), y, ".", color=c, ms=2, alpha=0.25)
            ax.errorbar([x], [q[1]], yerr=[[q[1] - q[0]], [q[2] - q[1]]], fmt="o", color=c,
                        ms=4, capsize=3, label=g if (ni == 0 and len(groups) > 1) else None)
    ax.set_xticks(range(len(names)), names, rotation=20, fontsize=7)
    ax.set_xlabel(a, fontsize=8)


def spread(rows, metrics, axes: List[str], groups: List[str], bins: int, out: Path,
           named: List[str] = (), log: frozenset = frozenset()) -> List[str]:
    """Random sweeps: per metric, one panel per named axis (median and range per name) and per
    numeric axis (dots, binned median, band)."""
    files = []
    ok = [r for r in rows if r["status"] == "ok"]
    panels = [(a, True) for a in named] + [(a, False) for a in axes]
    panels = panels[:MAX_PANELS + len(named)]
    if not (ok and panels):
        return files
    for mi, m in enumerate(metrics):
        cols = min(len(panels), 4)
        nrow = (len(panels) + cols - 1) // cols
        fig, axs = subplots(nrow, cols, figsize=(3.4 * cols, 2.8 * nrow), squeeze=False)
        for i, (a, is_named) in enumerate(panels):
            ax = axs[i // cols][i % cols]
            if i % cols == 0:
                ax.set_ylabel(_metric_label(m), fontsize=8)
            if is_named:
                _categories(ax, ok, a, m, groups)
                if len(groups) > 1 and i == 0:
                    ax.legend()
                continue
            for gi, g in enumerate(groups):
                sub = [r for r in ok if r["group"] == g]
                x, y = _values(sub, f"axis:{a}"), _values(sub, f"metric:{m.name}")
                if not np.any(np.isfinite(x) & np.isfinite(y)):
                    continue
                c = COLORS[gi % len(COLORS)]
                ax.plot(x, y, ".", color=c, ms=2, alpha=0.35)
                b = _binned(x, y, _edges(x, bins, a in log))
                if b.size:
                    ax.plot(b[:, 0], b[:, 1], "-", color=c, lw=1.5,
                            label=g if len(groups) > 1 else None)
                    ax.fill_between(b[:, 0], b[:, 2], b[:, 3], color=c, alpha=0.2, lw=0)
            ax.set_xlabel(a, fontsize=8)
            if a in log:
                ax.set_xscale("log")
            if len(groups) > 1 and i == 0:
                ax.legend()
        for j in range(len(panels), axs.size):
            axs[j // cols][j % cols].set_visible(False)
        fig.suptitle(f"{m.name}: the runs, the median and the 10-90 % band in {bins} bins",
                     fontsize=9)
        files.append(save(fig, out, f"metric_{mi + 1}.png", DPI))
    return files


def _map_cells(x, bins: int):
    """A map's cells along one axis: (each run's coordinate, cell edges, ticks or None). An axis
    that takes few values (a rate on whole plant steps) gets a cell per value, drawn evenly with
    the values as ticks; another, ``bins`` even bins of its values."""
    v = np.unique(x[np.isfinite(x)])
    if 1 < v.size <= 2 * bins:
        where = np.searchsorted(v, x).astype(float)
        where[~np.isfinite(x)] = np.nan
        return where, np.arange(v.size + 1) - 0.5, (np.arange(v.size), [f"{u:.4g}" for u in v])
    return x, _edges(x, bins), None


def success_map(rows, axes2: List[str], groups: List[str], bins: int, out: Path) -> Optional[str]:
    """The fraction of runs that succeed in bins of two axes (one panel per group); the runs that
    did not end normally as red crosses."""
    a, b = axes2
    fig, axs = subplots(1, len(groups), figsize=(4.4 * len(groups), 3.6), squeeze=False)
    drawn = False
    for gi, g in enumerate(groups):
        ax = axs[0][gi]
        sub = [r for r in rows if r["group"] == g]
        if not sub:
            ax.set_visible(False)
            continue
        x, y = _values(sub, f"axis:{a}"), _values(sub, f"axis:{b}")
        s = np.array([bool(r["success"]) for r in sub])
        if not np.any(np.isfinite(x) & np.isfinite(y)):
            ax.set_visible(False)
            continue
        x, ex, tx = _map_cells(x, bins)
        y, ey, ty = _map_cells(y, bins)
        nx, ny = len(ex) - 1, len(ey) - 1
        rate = np.full((ny, nx), np.nan)
        count = np.zeros((ny, nx), dtype=int)
        ix = np.clip(np.searchsorted(ex, x, side="right") - 1, 0, nx - 1)
        iy = np.clip(np.searchsorted(ey, y, side="right") - 1, 0, ny - 1)
        for i in range(nx):
            for j in range(ny):
                sel = (ix == i) & (iy == j) & np.isfinite(x) & np.isfinite(y)
                count[j, i] = np.count_nonzero(sel)
                if count[j, i]:
                    rate[j, i] = np.mean(s[sel])
        im = ax.pcolormesh(ex, ey, np.ma.masked_invalid(rate), cmap="RdYlGn", vmin=0, vmax=1)
        for i in range(nx):
            for j in range(ny):
                if count[j, i]:
                    ax.text(0.5 * (ex[i] + ex[i + 1]), 0.5 * (ey[j] + ey[j + 1]),
                            f"{100 * rate[j, i]:.0f}%\n{count[j, i]}", ha="center", va="center",
                            fontsize=6)
        if tx:
            ax.set_xticks(*tx, fontsize=7)
        if ty:
            ax.set_yticks(*ty, fontsize=7)
        bad = np.array([r["status"] != "ok" for r in sub])
        if np.any(bad):  # spread within their cell so that each can be seen
            jitter = np.random.default_rng(0).uniform(-0.3, 0.3, size=(2, int(np.sum(bad))))
            ax.plot(x[bad] + (jitter[0] if tx else 0), y[bad] + (jitter[1] if ty else 0), "x",
                    color="tab:red", ms=5, mew=1.5)
        ax.set_xlabel(a, fontsize=8)
        ax.set_ylabel(b, fontsize=8)
        ax.set_title(f"{g}: {np.mean(s) * 100:.1f} % of {len(sub)} runs succeed"
                     + (f"; x: {int(np.sum(bad))} did not end" if np.any(bad) else ""), fontsize=8)
        ax.grid(False)
        fig.colorbar(im, ax=ax, label="success rate")
        drawn = True
    if not drawn:
        import matplotlib.pyplot as plt

        plt.close(fig)
        return None
    return save(fig, out, "success_map.png", DPI)


def write_figures(sweep, rows: List[dict], out: Path) -> Dict[str, object]:
    """The figures of a sweep, by role: {"metrics": [...], "success_map": name or None}."""
    out = Path(out)
    metrics = list(sweep.spec.metrics)
    groups = [g.name for g in sweep.groups]
    labels = sweep.axis_labels
    num_axes = numeric_axes(rows, labels)
    all_grid = all(a.grid for g in sweep.groups for a in g.axes)
    files: Dict[str, object] = {"metrics": [], "success_map": None}
    pair = list(sweep.spec.report.map) or num_axes[:2]
    if all_grid and len(num_axes) == 1:
        f = grid_curves(rows, metrics, num_axes[0], groups, out)
        files["metrics"] = [f] if f else []
    elif all_grid and len(num_axes) == 2:
        f = heat_maps(rows, metrics, num_axes, out)
        files["metrics"] = [f] if f else []
    else:
        log = frozenset(a.label for g in sweep.groups for a in g.axes
                        if a.kind in ("loguniform", "logrange"))
        files["metrics"] = spread(rows, metrics, num_axes, groups, sweep.spec.report.bins, out,
                                  categorical_axes(rows, labels), log)
    if sweep.spec.success and len(pair) == 2 and all(p in num_axes for p in pair):
        files["success_map"] = success_map(rows, pair, groups, sweep.spec.report.bins, out)
    return files
