"""Report figures for Gamma-stability results (PNG or SVG, chosen by the file suffix).

- :func:`plot_parameter_plane`: the box, the grid verdicts, the real/complex/infinite root
  boundaries, the scaled box ``k*`` and the critical and worst points (one parameter:
  the Gamma margin along the parameter with its crossings);
- :func:`plot_value_sets`: value sets along the boundary of Gamma, normalised, with the
  origin marked (zero exclusion);
- :func:`plot_report`: both side by side.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from scipy.spatial import ConvexHull, QhullError

from mbd.analysis.boundary import BoundaryResult
from mbd.analysis.gamma import GammaResult
from mbd.analysis.zero_exclusion import ValueSets
from mbd.errors import MbdError

__all__ = ["PlotError", "plot_parameter_plane", "plot_report", "plot_value_sets"]

_COLOURS = {"real": "tab:blue", "complex": "tab:red", "infinite": "tab:purple"}
_LABELS = {
    "real": "real-root boundary",
    "complex": "complex-root boundary",
    "infinite": "infinite-root boundary",
}


class PlotError(MbdError, ValueError):
    """A plot that cannot be written as asked."""


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg"):
        raise PlotError(f"plot file '{path}': use a .png or .svg file name")
    fig.savefig(path, dpi=150, bbox_inches="tight")
    return path


def _plane(ax, result: GammaResult, boundary: BoundaryResult | None) -> None:
    sw = result.sweep
    box = boundary.box if boundary is not None else None
    names = boundary.plane if boundary is not None else ()
    if sw is not None and sw.verdicts is not None and sw.verdicts.ndim == 2 and len(names) == 2:
        ext = [sw.axes[0][0], sw.axes[0][-1], sw.axes[1][0], sw.axes[1][-1]]
        ax.imshow(
            np.where(sw.verdicts.T, 1.0, 0.0),
            origin="lower",
            extent=ext,
            aspect="auto",
            cmap="RdYlGn",
            vmin=-0.5,
            vmax=1.5,
            alpha=0.35,
            interpolation="nearest",
        )
    seen = set()
    if boundary is not None:
        for c in boundary.curves:
            if not len(c.points):
                continue
            style = "-" if c.connected else "."
            ax.plot(
                c.points[:, 0],
                c.points[:, 1],
                style,
                ms=2,
                color=_COLOURS[c.kind],
                label=None if c.kind in seen else _LABELS[c.kind],
            )
            seen.add(c.kind)
    if box is not None:
        ax.add_patch(
            Rectangle(box.lo, *(box.hi - box.lo), fill=False, lw=2, color="k", label="box Q")
        )
        k = result.margin
        if np.isfinite(k) and 0 < k <= 3 and not result.capped:
            kb = box.scaled(k)
            label = f"proved k >= {k:.4g}"
            ax.add_patch(
                Rectangle(kb.lo, *(kb.hi - kb.lo), fill=False, ls="--", color="0.3", label=label)
            )
        window = box.scaled(2.0)
        ax.set_xlim(window.lo[0], window.hi[0])
        ax.set_ylim(window.lo[1], window.hi[1])
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
    if result.critical and len(names) == 2:
        ax.plot(
            result.critical[names[0]],
            result.critical[names[1]],
            "k*",
            ms=12,
            label="critical point",
        )
    if result.worst and len(names) == 2 and all(n in result.worst for n in names):
        ax.plot(result.worst[names[0]], result.worst[names[1]], "kx", ms=9, label="worst point")
    ax.legend(loc="best", fontsize=7)


def _line(ax, result: GammaResult, boundary: BoundaryResult | None) -> None:
    sw = result.sweep
    name = boundary.plane[0] if boundary is not None else "q"
    if sw is not None and sw.margins is not None and sw.margins.ndim == 1:
        ax.plot(sw.axes[0], sw.margins, color="k", lw=1.5, label="Gamma margin")
    ax.axhline(0.0, color="0.5", lw=0.8)
    if boundary is not None:
        b = boundary.box
        ax.axvspan(b.lo[0], b.hi[0], color="tab:green", alpha=0.15, label="box Q")
        for c in boundary.crossings:
            ax.axvline(
                c.q[0],
                color=_COLOURS.get(c.kind, "k"),
                ls="--",
                label=f"{_LABELS.get(c.kind, c.kind)} {name} = {c.q[0]:.6g}",
            )
    ax.set_xlabel(name)
    ax.set_ylabel("smallest root margin")
    ax.legend(loc="best", fontsize=7)


def plot_parameter_plane(
    result: GammaResult, path: str | Path, boundary: BoundaryResult | None = None
) -> Path:
    """Write the parameter-plane figure (``boundary``: a slice, default the result's)."""
    fig = Figure(figsize=(6.5, 5))
    _draw_plane(fig.add_subplot(), result, boundary or result.boundary)
    return _save(fig, path)


def _draw_plane(ax, result, boundary) -> None:
    if boundary is not None and len(boundary.plane) == 1:
        _line(ax, result, boundary)
    else:
        _plane(ax, result, boundary)
    verdict = {True: "Gamma-stable on Q (proved)", False: "NOT Gamma-stable on Q"}.get(
        result.stable, "Gamma-stability on Q unknown"
    )
    title = f"{verdict}: {result.region}"
    if boundary is not None and boundary.fixed:
        title += "\nslice " + ", ".join(f"{k} = {v:g}" for k, v in boundary.fixed.items())
    ax.set_title(title, fontsize=9)


def plot_value_sets(vs: ValueSets, path: str | Path, ax=None) -> Path | None:
    """Write (or draw on ``ax``) the value sets, each scaled to fit the unit disc (the
    scaling does not move the origin, so exclusion reads off directly)."""
    fig = None
    if ax is None:
        fig = Figure(figsize=(6, 5))
        ax = fig.add_subplot()
    n = vs.values.shape[1]
    scale = 1.0 / np.maximum(np.abs(vs.values).max(axis=1), 1e-300)
    for i in range(0, len(vs.s), max(1, len(vs.s) // 60)):
        v = vs.values[i] * scale[i]
        if vs.rigorous and n <= 64:
            v = _hull(v)
            ax.plot(
                v.real, v.imag, "-", lw=0.8, color="tab:red" if not vs.excluded[i] else "tab:blue"
            )
        else:
            ax.plot(v.real, v.imag, ".", ms=1, color="tab:blue")
    ax.plot([0], [0], "k+", ms=14, mew=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("Re P(s*, Q) (scaled)")
    ax.set_ylabel("Im P(s*, Q) (scaled)")
    ax.set_title(
        "value sets along the Gamma boundary: "
        + ("0 excluded" if vs.zero_excluded else "0 NOT excluded"),
        fontsize=9,
    )
    return _save(fig, path) if fig is not None else None


def _hull(v: np.ndarray) -> np.ndarray:
    """Closed convex-hull polygon of complex points (a segment if they are collinear)."""
    pts = np.stack([v.real, v.imag], 1)
    try:
        idx = ConvexHull(pts).vertices
    except QhullError:
        idx = np.argsort(v.real + 1e-3 * v.imag)[[0, -1]]
    return np.r_[v[idx], v[idx][:1]]


def plot_report(
    result: GammaResult,
    vs: ValueSets | None,
    path: str | Path,
    boundary: BoundaryResult | None = None,
) -> Path:
    """Parameter plane (or margin curve) and value sets side by side."""
    fig = Figure(figsize=(12, 5))
    ax1 = fig.add_subplot(1, 2 if vs is not None else 1, 1)
    _draw_plane(ax1, result, boundary or result.boundary)
    if vs is not None:
        plot_value_sets(vs, path, ax=fig.add_subplot(1, 2, 2))
    if len(result.polynomial) <= 120:
        fig.suptitle(result.polynomial, fontsize=8)
    return _save(fig, path)
