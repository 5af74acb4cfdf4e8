"""Tracking a reference robot with a unicycle or differential-drive robot.

Error transform (docs/THEORY.md §10.2; Kanayama et al., ICRA 1990): the pose error in the
robot's frame::

    e = R(theta) (x_r - x, y_r - y, theta_r - theta),   e3 wrapped to (-pi, pi]

with commands ``v = v_r cos e3 - u1`` and ``w = w_r - u2``; then
``e1' = w e2 + u1``, ``e2' = -w e1 + v_r sin e3``, ``e3' = u2``.  Three laws:

``"linear"``
    ``u1 = -k1 e1``, ``u2 = -k2 sign(v_r) e2 - k3 e3`` with ``k1 = k3 = 2 zeta a``,
    ``k2 = (a^2 - w_r^2)/|v_r|``: the linearised error system has the characteristic
    polynomial ``(s + 2 zeta a)(s^2 + 2 zeta a s + a^2)``.  Needs ``|v_r| > 0`` and
    ``a > |w_r|``; for code generation ``|v_r|`` is bounded below by ``V_EPS``.
``"scaled"``
    The same with ``a = sqrt(w_r^2 + b v_r^2)``: ``k1 = k3 = 2 zeta a``,
    ``k2 = b |v_r|``, defined at rest.
``"lyapunov"``
    ``u1 = -k1 e1``, ``u2 = -k4 v_r (sin e3 / e3) e2 - k3 e3`` with the scaled ``k1``,
    ``k3`` and ``k4 = b``; ``V = k4/2 (e1^2 + e2^2) + e3^2/2`` has
    ``V' = -k1 k4 e1^2 - k3 e3^2 <= 0``.

:func:`tracking_controller` samples a law every ``Ts`` as a Discrete partition (no
states: a pure function of its inputs and parameters, ready for code generation) whose
outputs are wheel-speed commands, scaled down together when one would exceed the wheel
limit so the commanded curvature is kept.  :func:`diff_drive_tracking` closes the loop
with the continuous differential-drive plant.

Input ranges (the controller's guard clamps to them, :mod:`mbd.guard`), from the robot's
wheel-speed limit ``omega_max`` (:data:`DIFF_DRIVE_DATA`): speeds within its top speed
``R omega_max`` (1 m/s) and turn rates within its top turn rate ``2 R omega_max / b``
(6.7 rad/s), which no reference it can follow exceeds; positions within the workspace
when one is given (a planning map's bounds), else within what the top speed covers in
the longest run of a generated target (:data:`LONGEST_RUN`, 1e9 s), and the unwrapped
headings within what the top turn rate turns in that time.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca

from mbd.models.vehicles.mobile_robots import (
    DIFF_DRIVE_DATA,
    DIFF_DRIVE_EQUATIONS,
    diff_drive_parameters,
    diff_drive_partition,
    wheel_speeds,
)
from mbd.models.vehicles.trajectories import REFERENCE_INPUTS, ReferenceTrajectory, figure_eight
from mbd.system import Discrete, ModelError, Parameter, Signal, System

__all__ = [
    "CONTROLLERS",
    "LONGEST_RUN",
    "V_EPS",
    "UnknownController",
    "controller_parameters",
    "diff_drive_tracking",
    "lyapunov_function",
    "tracking_commands",
    "tracking_controller",
    "tracking_errors",
    "tracking_law",
]

CONTROLLERS = ("linear", "scaled", "lyapunov")
#: Lower bound on |v_r| in the linear law's k2 = (a^2 - w_r^2)/|v_r| [m/s].
V_EPS = 1e-3
#: A sin(e3)/e3 evaluated as its Taylor polynomial below this |e3| [rad].
SINC_EPS = 1e-4

DEFAULT_GAINS = {"zeta": 0.7, "a": 1.5, "b_gain": 20.0}

#: The longest run of a generated target [s] (``<model>_rt --duration`` at most 1e9 s):
#: the bound on how far poses can drift, for the input ranges.
LONGEST_RUN = 1e9


class UnknownController(ModelError, LookupError):
    """A tracking-controller kind that does not exist."""


def _check_kind(kind: str) -> None:
    if kind not in CONTROLLERS:
        raise UnknownController(
            f"tracking controller '{kind}' is unknown; choose one of {', '.join(CONTROLLERS)}"
        )


def tracking_errors(pose: Any, ref: Any) -> ca.SX:
    """``(e1, e2, e3)`` from ``pose = (x, y, theta)`` and ``ref = (x_r, y_r, theta_r)``."""
    dx, dy, dth = ref[0] - pose[0], ref[1] - pose[1], ref[2] - pose[2]
    c, s = ca.cos(pose[2]), ca.sin(pose[2])
    return ca.vertcat(c * dx + s * dy, -s * dx + c * dy, ca.atan2(ca.sin(dth), ca.cos(dth)))


def _sinc(e: Any) -> Any:
    return ca.if_else(ca.fabs(e) < SINC_EPS, 1 - e**2 / 6, ca.sin(e) / e)


def tracking_law(kind: str, e: Any, v_r: Any, w_r: Any, gains: Mapping[str, Any]) -> tuple:
    """The feedback ``(u1, u2)`` of controller ``kind`` (see the module docstring).

    ``gains`` holds ``zeta`` and ``a`` (linear) or ``zeta`` and ``b_gain`` (scaled,
    lyapunov).
    """
    _check_kind(kind)
    zeta = gains["zeta"]
    e1, e2, e3 = e[0], e[1], e[2]
    if kind == "linear":
        a = gains["a"]
        k1 = k3 = 2 * zeta * a
        k2 = (a**2 - w_r**2) / ca.fmax(ca.fabs(v_r), V_EPS)
        return -k1 * e1, -k2 * ca.sign(v_r) * e2 - k3 * e3
    b = gains["b_gain"]
    k1 = k3 = 2 * zeta * ca.sqrt(w_r**2 + b * v_r**2)
    if kind == "scaled":
        return -k1 * e1, -b * v_r * e2 - k3 * e3
    return -k1 * e1, -b * v_r * _sinc(e3) * e2 - k3 * e3


def tracking_commands(
    kind: str, pose: Any, ref: Any, v_r: Any, w_r: Any, gains: Mapping[str, Any]
) -> tuple[Any, Any, ca.SX]:
    """Unicycle commands ``(v, w)`` and the errors ``e`` for a pose and a reference."""
    e = tracking_errors(pose, ref)
    u1, u2 = tracking_law(kind, e, v_r, w_r, gains)
    return v_r * ca.cos(e[2]) - u1, w_r - u2, e


def lyapunov_function(e: Any, b_gain: Any) -> Any:
    """``V = b/2 (e1^2 + e2^2) + e3^2/2`` of the nonlinear law."""
    return b_gain / 2 * (e[0] ** 2 + e[1] ** 2) + e[2] ** 2 / 2


def controller_parameters(kind: str, **gains: float) -> list[Parameter]:
    """Tunable gain parameters of controller ``kind`` (defaults: zeta 0.7, a 1.5, b 20)."""
    _check_kind(kind)
    unknown = set(gains) - set(DEFAULT_GAINS)
    if unknown:
        raise UnknownController(
            f"tracking controller '{kind}': unknown gains {sorted(unknown)}; "
            f"it takes {', '.join(DEFAULT_GAINS)}"
        )
    g = {**DEFAULT_GAINS, **gains}
    out = [Parameter("zeta", g["zeta"], "", "closed-loop damping", 0.0)]
    if kind == "linear":
        out.append(Parameter("a", g["a"], "1/s", "closed-loop natural frequency", 0.0))
    else:
        out.append(Parameter("b_gain", g["b_gain"], "1/m^2", "velocity-scaling gain b", 0.0))
    return out


def _input_ranges(
    data: Mapping[str, float], workspace: tuple[tuple[float, float], ...] | None
) -> dict[str, dict[str, float]]:
    """``min``/``max`` of each controller input (see the module docstring)."""
    v_max = data["R"] * data["omega_max"]
    w_max = 2 * v_max / data["b"]
    if workspace is None:
        reach = v_max * LONGEST_RUN
        workspace = ((-reach, reach), (-reach, reach))
    (x_lo, x_hi), (y_lo, y_hi) = workspace
    heading = {"min": -w_max * LONGEST_RUN, "max": w_max * LONGEST_RUN}
    x, y = {"min": x_lo, "max": x_hi}, {"min": y_lo, "max": y_hi}
    return {
        "x_r": x,
        "y_r": y,
        "theta_r": heading,
        "v_r": {"min": -v_max, "max": v_max},
        "w_r": {"min": -w_max, "max": w_max},
        "x_meas": x,
        "y_meas": y,
        "theta_meas": heading,
    }


def tracking_controller(
    kind: str,
    Ts: float,
    p: ca.SX,
    index: Mapping[str, int],
    omega_max: float,
    workspace: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> Discrete:
    """The sampled tracking controller for a differential drive, as a Discrete partition.

    Inputs: the reference ``x_r, y_r, theta_r, v_r, w_r`` and the measured pose
    ``x_meas, y_meas, theta_meas``, with the ranges of the module docstring
    (``workspace``: ``((x_min, x_max), (y_min, y_max))`` [m] the robot moves in).
    Outputs: ``omega_l_cmd``, ``omega_r_cmd`` (limited to ``+-omega_max``, safe value
    0 = stop), ``v_cmd``, ``w_cmd``, the errors ``e1, e2, e3`` and (lyapunov) ``V``.
    ``p`` is the system's parameter vector and ``index`` the positions of ``R``, ``b``,
    ``omega_max`` and the gains in it.
    """
    _check_kind(kind)
    u = ca.SX.sym("u", 8)
    ref, v_r, w_r, pose = u[0:3], u[3], u[4], u[5:8]
    gains = {n: p[i] for n, i in index.items() if n in DEFAULT_GAINS}
    v, w, e = tracking_commands(kind, pose, ref, v_r, w_r, gains)
    R, b, wmax = (p[index[n]] for n in ("R", "b", "omega_max"))
    om_l, om_r = wheel_speeds(v, w, R, b)
    scale = ca.fmax(1, ca.fmax(ca.fabs(om_l), ca.fabs(om_r)) / wmax)
    om_l, om_r = om_l / scale, om_r / scale
    outs = [om_l, om_r, v, w, e[0], e[1], e[2]]
    lim = {"min": -omega_max, "max": omega_max, "safe": 0.0}
    out_sigs = [
        Signal("omega_l_cmd", "rad/s", description="left wheel speed command", **lim),
        Signal("omega_r_cmd", "rad/s", description="right wheel speed command", **lim),
        Signal("v_cmd", "m/s", description="unicycle speed before wheel limits", safe=0.0),
        Signal("w_cmd", "rad/s", description="unicycle turn rate before wheel limits", safe=0.0),
        Signal("e1", "m", description="along-track error (robot frame)"),
        Signal("e2", "m", description="cross-track error (robot frame)"),
        Signal("e3", "rad", description="heading error"),
    ]
    if kind == "lyapunov":
        outs.append(lyapunov_function(e, gains["b_gain"]))
        out_sigs.append(Signal("V", "", description="Lyapunov function"))
    rng = _input_ranges({**DIFF_DRIVE_DATA, "omega_max": omega_max}, workspace)
    ref_sigs = [
        Signal("x_r", "m", description="reference x", **rng["x_r"]),
        Signal("y_r", "m", description="reference y", **rng["y_r"]),
        Signal("theta_r", "rad", description="reference heading (unwrapped)", **rng["theta_r"]),
        Signal("v_r", "m/s", description="reference speed", **rng["v_r"]),
        Signal("w_r", "rad/s", description="reference turn rate", **rng["w_r"]),
    ]
    meas = [
        Signal(n, unit, **rng[n])
        for n, unit in (("x_meas", "m"), ("y_meas", "m"), ("theta_meas", "rad"))
    ]
    return Discrete.from_sx(
        Ts=Ts,
        states=[],
        inputs=ref_sigs + meas,
        outputs=out_sigs,
        z=None,
        u=u,
        p=p,
        z_next=None,
        y=ca.vertcat(*outs),
    )


def diff_drive_tracking(
    kind: str = "lyapunov",
    Ts: float = 0.01,
    reference: ReferenceTrajectory | None = None,
    start: tuple[float, float, float] = (-0.3, 0.3, 0.5),
    workspace: tuple[tuple[float, float], tuple[float, float]] | None = None,
    **gains: float,
) -> System:
    """Closed loop: differential-drive plant (continuous) and sampled tracking controller.

    The reference robot's pose and velocities are external inputs; their default time
    series (``reference``, a figure-eight of 60 s by default) are in
    ``metadata["stimuli"]``.  ``start`` is the robot's initial pose, ``workspace`` the
    area it moves in (the range of the position inputs, see :func:`tracking_controller`).
    """
    _check_kind(kind)
    if not Ts > 0:
        raise ModelError(f"diff_drive_tracking: sample period Ts must be > 0, got {Ts}")
    params = diff_drive_parameters() + controller_parameters(kind, **gains)
    p = ca.SX.sym("p", len(params))
    index = {q.name: i for i, q in enumerate(params)}
    plant = diff_drive_partition(p, index, start)
    ctrl = tracking_controller(kind, Ts, p, index, DIFF_DRIVE_DATA["omega_max"], workspace)
    ref = reference or figure_eight()
    return System(
        "diff_drive_tracking",
        parameters=params,
        continuous=plant,
        discrete=ctrl,
        description=f"differential-drive robot tracking a reference robot ({kind} law, "
        f"Ts = {Ts:g} s)",
        metadata={
            "stimuli": ref.stimuli(),
            "controller": kind,
            "reference_inputs": list(REFERENCE_INPUTS),
            "equations": {
                "continuous": DIFF_DRIVE_EQUATIONS,
                "discrete": [
                    "e = R(theta) (x_r - x, y_r - y, wrap(theta_r - theta))",
                    "v = v_r cos e3 - u1,  w = w_r - u2   (law: " + kind + ")",
                    "omega_l,r = (v -+ w b/2)/R, scaled to |omega| <= omega_max",
                ],
            },
        },
    )
