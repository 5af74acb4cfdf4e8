"""Timed reference trajectories of a reference robot: pose and velocities over time.

Theory and sources: docs/THEORY.md §10.

A :class:`ReferenceTrajectory` holds ``(x_r, y_r, theta_r, v_r, w_r)`` sampled on a
time grid, consistent with the unicycle model (``x_r' = v_r cos theta_r`` and so on);
``theta_r`` is unwrapped so that linear interpolation between samples is meaningful.
:meth:`ReferenceTrajectory.stimuli` gives the form that ``System.metadata["stimuli"]``
and :func:`mbd.simulation.simulate` take.  Analytic references (circle, figure-eight)
live here; Dubins and Reeds-Shepp paths turn into trajectories in
:mod:`mbd.models.vehicles.paths`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbd.system import ModelError

__all__ = [
    "REFERENCE_INPUTS",
    "ReferenceTrajectory",
    "ReferenceTrajectoryError",
    "circle",
    "figure_eight",
]

#: Input names of a tracking controller that a reference trajectory drives.
REFERENCE_INPUTS = ("x_r", "y_r", "theta_r", "v_r", "w_r")


class ReferenceTrajectoryError(ModelError):
    """A reference trajectory that cannot be built as asked."""


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Samples ``t`` [s] of the reference pose and velocities (NumPy arrays)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    w: np.ndarray

    def stimuli(self) -> dict[str, dict[str, list[float]]]:
        """``{name: {"t": [...], "value": [...]}}`` for the inputs ``x_r`` ... ``w_r``."""
        t = [float(a) for a in self.t]
        cols = (self.x, self.y, self.theta, self.v, self.w)
        return {n: {"t": t, "value": [float(a) for a in c]} for n, c in zip(REFERENCE_INPUTS, cols)}

    def at(self, t: float) -> tuple[float, float, float, float, float]:
        """The reference ``(x, y, theta, v, w)`` at time ``t`` (linear interpolation)."""
        cols = (self.x, self.y, self.theta, self.v, self.w)
        return tuple(float(np.interp(t, self.t, c)) for c in cols)  # type: ignore[return-value]


def _grid(duration: float, dt: float) -> np.ndarray:
    if not (duration > 0 and dt > 0):
        raise ReferenceTrajectoryError(f"duration ({duration}) and dt ({dt}) must be > 0")
    return np.arange(int(round(duration / dt)) + 1) * dt


def circle(
    radius: float = 1.0,
    speed: float = 0.3,
    duration: float = 60.0,
    dt: float = 0.01,
    center: tuple[float, float] = (0.0, 0.0),
) -> ReferenceTrajectory:
    """Counter-clockwise circle (``radius > 0``) starting at ``center + (radius, 0)``."""
    if radius == 0:
        raise ReferenceTrajectoryError("circle: radius must be nonzero")
    t = _grid(duration, dt)
    w = speed / radius
    th = w * t + np.pi / 2
    x = center[0] + radius * np.cos(w * t)
    y = center[1] + radius * np.sin(w * t)
    return ReferenceTrajectory(t, x, y, th, np.full_like(t, speed), np.full_like(t, w))


def figure_eight(
    size: float = 1.5, period: float = 30.0, duration: float = 60.0, dt: float = 0.01
) -> ReferenceTrajectory:
    """Lemniscate of Gerono ``x = A sin(W t)``, ``y = A/2 sin(2 W t)``, ``W = 2 pi / period``.

    The speed never vanishes (``x'`` and ``y'`` have no common zero), so the turn rate
    ``w = (x' y'' - y' x'') / v^2`` is defined everywhere.
    """
    t = _grid(duration, dt)
    W = 2 * np.pi / period
    xd = size * W * np.cos(W * t)
    yd = size * W * np.cos(2 * W * t)
    xdd = -size * W**2 * np.sin(W * t)
    ydd = -2 * size * W**2 * np.sin(2 * W * t)
    v = np.hypot(xd, yd)
    th = np.unwrap(np.arctan2(yd, xd))
    w = (xd * ydd - yd * xdd) / v**2
    x = size * np.sin(W * t)
    y = size / 2 * np.sin(2 * W * t)
    return ReferenceTrajectory(t, x, y, th, v, w)
