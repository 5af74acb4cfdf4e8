"""Closed loops driven by planned references (library models for the catalog).

``diff_drive_planned``: a path planned on a standard map (default: balanced
bidirectional RRT on ``clutter``), shortcut, driven as spin-then-straight primitives of
the differential-drive robot (:func:`~mbd.planning.diff_drive_optimal.polyline_path`) and
tracked by the sampled Lyapunov controller of
:func:`~mbd.models.vehicles.diff_drive_tracking`; the map's bounds (its walls) are the
range of the controller's position inputs.
"""

from __future__ import annotations

from mbd.system import System

__all__ = ["diff_drive_planned"]


def diff_drive_planned(
    map_name: str = "clutter", seed: int = 0, wheel_speed: float = 0.5, Ts: float = 0.01
) -> System:
    """Differential-drive robot tracking an RRT path across the standard map ``map_name``.

    Parameters
    ----------
    seed:
        Seed of the planner.
    wheel_speed:
        Rim speed of the wheels along the reference [m/s] (below the robot's 1 m/s).
    Ts:
        Controller sample period [s].
    """
    from mbd.models.vehicles import diff_drive_tracking
    from mbd.models.vehicles.mobile_robots import DIFF_DRIVE_DATA
    from mbd.planning.diff_drive_optimal import polyline_path
    from mbd.planning.maps import standard_map
    from mbd.planning.plan import shortcut
    from mbd.planning.rrt import rrt_bidirectional

    m = standard_map(map_name)
    plan = rrt_bidirectional(m.space, m.start, m.goal, seed=seed)
    path = shortcut(m.space, plan.path)
    dd = polyline_path(path, 0.0, DIFF_DRIVE_DATA["b"] / 2)
    ref = dd.reference(wheel_speed=wheel_speed, dt=Ts, hold=2.0)
    walls = tuple(zip(m.space.lower.tolist(), m.space.upper.tolist()))
    tracking = diff_drive_tracking(
        "lyapunov", Ts=Ts, reference=ref, start=(*m.start, 0.0), workspace=walls
    )
    return tracking.replace(
        name="diff_drive_planned",
        description=f"differential drive tracking an RRT path (seed {seed}) across the "
        f"'{map_name}' map, sampled Lyapunov controller ({Ts:g} s)",
        metadata={
            **tracking.metadata,
            "duration": float(ref.t[-1]),
            "planned_path": path.tolist(),
            "map": map_name,
        },
    )
