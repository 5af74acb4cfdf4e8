"""Gridded Gamma-stability sweeps over a parameter box, vectorised and chunked.

Theory and sources: docs/THEORY.md §13.7.

The grid (``n`` points per axis) is walked in chunks of flat indices, so memory stays
constant however many points there are.  Each chunk evaluates the coefficients with NumPy,
gives root-free verdicts (:meth:`~mbd.analysis.regions.Region.stable`) and, when asked, the
Gamma margin per point (smallest root margin, from batched eigenvalues), and reduces to a
few numbers: the count of unstable points and the worst point.  With a Dask ``scheduler``
address the chunks run on that cluster (``distributed``); otherwise in this process.

Example
-------
>>> from mbd.analysis.polynomial import from_expression
>>> from mbd.analysis.regions import Hurwitz
>>> p = from_expression("(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1", ["q1"])
>>> r = sweep(p, Hurwitz(), ParameterBox.parse(["q1=0:1"]), n=11)
>>> r.stable, r.n_points
(True, 11)
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from mbd.analysis.box import ParameterBox
from mbd.analysis.polynomial import CharPoly
from mbd.analysis.regions import Region

__all__ = ["SweepResult", "grid_points", "sweep"]


@dataclass
class SweepResult:
    """Outcome of a gridded sweep.

    ``worst`` is the grid point of smallest Gamma margin (or, without margins, the first
    unstable point); ``critical_frequency`` is ``|Im|`` of its root closest to the boundary
    of Gamma.  ``verdicts``/``margins`` hold the full grid (shape ``n`` per axis) only when
    the grid is small enough to keep (``keep``).
    """

    stable: bool
    n_points: int
    n_unstable: int
    worst: dict[str, float] | None
    worst_margin: float
    critical_frequency: float
    axes: list[np.ndarray] = field(default_factory=list)
    verdicts: np.ndarray | None = None
    margins: np.ndarray | None = None


def grid_points(box: ParameterBox, n: int, start: int, stop: int) -> np.ndarray:
    """Rows ``start:stop`` of the flattened grid (C order), shape ``(stop - start, m)``."""
    return _grid_columns(box, n, start, stop).T


def _grid_columns(box: ParameterBox, n: int, start: int, stop: int) -> np.ndarray:
    axes = box.axes(n)
    shape = tuple(len(a) for a in axes)
    idx = np.unravel_index(np.arange(start, stop), shape)
    return np.stack([ax[i] for ax, i in zip(axes, idx)])


def _chunk(
    poly: CharPoly,
    region: Region,
    box: ParameterBox,
    n: int,
    start: int,
    stop: int,
    margins: bool,
    keep: bool,
) -> dict:
    q = _grid_columns(box, n, start, stop)
    c = poly.coefficient_columns(q)
    ok = region.stable_columns(c)
    out = {"start": start, "unstable": int((~ok).sum())}
    if margins:
        m, root = region.polynomial_margin(c.T)
        k = int(np.argmin(m))
        out.update(worst=q[:, k], margin=float(m[k]), root=complex(root[k]))
        if keep:
            out["margins"] = m
    elif out["unstable"]:
        k = int(np.flatnonzero(~ok)[0])
        out.update(worst=q[:, k], margin=-math.inf, root=complex("nan"))
    if keep:
        out["verdicts"] = ok
    return out


class _Progress:
    """A one-line text progress bar on stderr."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.done, self.enabled = total, 0, enabled
        self.t0 = time.perf_counter()

    def step(self, k: int) -> None:
        self.done += k
        if not self.enabled:
            return
        frac = self.done / self.total
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        bar = "#" * int(30 * frac)
        print(f"\r[{bar:<30}] {100 * frac:5.1f}%  {rate:.3g} points/s", end="", file=sys.stderr)
        if self.done >= self.total:
            print(file=sys.stderr)


def sweep(
    poly: CharPoly,
    region: Region,
    box: ParameterBox,
    n: int = 101,
    *,
    margins: bool = True,
    chunk: int = 1 << 16,
    scheduler: str | None = None,
    progress: bool = False,
    keep: int = 1 << 20,
) -> SweepResult:
    """Sweep ``n`` points per axis of ``box`` (``n**m`` verdicts).

    Parameters
    ----------
    poly, region, box:
        The polynomial, the Gamma region and the box (names must match ``poly.params``).
    n:
        Grid points per axis (>= 2).
    margins:
        Also compute the Gamma margin per point (eigenvalues: slower than verdicts).
    chunk:
        Points per chunk (the memory bound).
    scheduler:
        A Dask scheduler address (``tcp://host:port``): run the chunks there.
    progress:
        Print a progress bar on stderr.
    keep:
        Keep the full verdict (and margin) grid if it has at most this many points.
    """
    # Preconditions of the caller (analyse builds the box from poly.params, and the
    # command line checks --grid): a programmer's ValueError.
    if tuple(box.names) != tuple(poly.params):
        raise ValueError(f"box {box.names} does not match polynomial parameters {poly.params}")
    if n < 2:
        raise ValueError(f"grid: n = {n}, need at least 2 points per axis")
    axes = box.axes(n)
    total = int(np.prod([len(a) for a in axes]))
    store = total <= keep
    jobs = [(s, min(s + chunk, total)) for s in range(0, total, chunk)]
    bar = _Progress(total, progress)
    parts: list[dict] = []
    if scheduler is None:
        for s, e in jobs:
            parts.append(_chunk(poly, region, box, n, s, e, margins, store))
            bar.step(e - s)
    else:
        parts = _run_dask(scheduler, poly, region, box, n, jobs, margins, store, bar)
    return _reduce(parts, box, axes, total, store, margins, region)


def _run_dask(scheduler, poly, region, box, n, jobs, margins, store, bar) -> list[dict]:
    from distributed import as_completed

    from mbd.dask_client import connect

    with connect(scheduler) as client:
        [ctx] = client.scatter([(poly, region, box)], broadcast=True)
        window = 4 * max(1, len(client.nthreads()))
        pending = iter(jobs)
        futures = as_completed()
        for job in [j for _, j in zip(range(window), pending)]:
            futures.add(client.submit(_remote_chunk, ctx, n, *job, margins, store, pure=False))
        parts = []
        for fut in futures:
            part = fut.result()
            fut.release()
            bar.step(part.pop("size"))
            parts.append(part)
            job = next(pending, None)
            if job is not None:
                futures.add(client.submit(_remote_chunk, ctx, n, *job, margins, store, pure=False))
        return parts


def _remote_chunk(ctx, n, start, stop, margins, store) -> dict:
    poly, region, box = ctx
    out = _chunk(poly, region, box, n, start, stop, margins, store)
    out["size"] = stop - start
    return out


def _reduce(parts, box, axes, total, store, margins, region) -> SweepResult:
    parts.sort(key=lambda p: p["start"])
    unstable = sum(p["unstable"] for p in parts)
    worst = min((p for p in parts if "worst" in p), key=lambda p: p["margin"], default=None)
    shape = tuple(len(a) for a in axes)
    verdicts = np.concatenate([p["verdicts"] for p in parts]).reshape(shape) if store else None
    mgrid = (
        np.concatenate([p["margins"] for p in parts]).reshape(shape) if store and margins else None
    )
    if worst is None:
        return SweepResult(True, total, 0, None, math.nan, math.nan, axes, verdicts, mgrid)
    root = worst["root"]
    w = abs(np.angle(root)) if region.discrete else abs(root.imag)
    return SweepResult(
        unstable == 0,
        total,
        unstable,
        box.point(worst["worst"]),
        worst["margin"],
        float(w),
        axes,
        verdicts,
        mgrid,
    )
