"""Design of a joint's three-loop servo cascade from motor and load data and a spec.

The loops are designed from the inside out (docs/THEORY.md §7.3), for the cascade of
:mod:`mbd.models.robots.servo`:

1. Mechanics at the joint: ``J = J_load + N^2 J_m``, ``b = b_load + N^2 b_m + F_v``
   (the Coulomb and Stribeck parts of friction are left to the integrators).
2. Position and velocity loops together: with an ideal current loop the error
   polynomial is ``J s^3 + (b + K_pv) s^2 + K_iv s + K_iv K_pp``; it is placed at the
   prototype ``(s + w)(s^2 + 2 zeta w s + w^2)``, giving
   ``K_pv = (1 + 2 zeta) w J - b``, ``K_iv = (1 + 2 zeta) w^2 J``,
   ``K_pp = w / (1 + 2 zeta)``.  ``zeta`` is found by bisection so that the prototype's
   step overshoot is a fraction of the allowed one, ``w`` so that its -3 dB bandwidth
   (and 2 % settling time) beat the spec with a margin.  The overshoot is checked to
   within :data:`OVERSHOOT_TOLERANCE`.
3. Current loop: PI cancelling the armature pole, ``K_pi = L w_i``, ``K_ii = R w_i``
   (closed loop ``w_i / (s + w_i)``), ``w_i = separation * w`` unless given.

The result is then verified on the full linear loop (armature, back-EMF feed-forward,
current PI, and with ``Ts`` the zero-order-hold plant and the forward-Euler discrete
controller) with python-control: bandwidth, step overshoot and settling time, and gain
and phase margins with the loop broken at the motor voltage.  A design that misses the
spec raises :class:`TuningError` naming what failed.

Example
-------
>>> from mbd.models.robots.servo import DCDrive
>>> d = tune_cascade(DCDrive(), J_load=1.0, spec=ServoSpec(bandwidth=20.0, overshoot=0.05))
>>> d.metrics["bandwidth"] >= 20.0 and d.metrics["overshoot"] <= 0.05
True
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import control
import numpy as np
from scipy.optimize import brentq
from scipy.signal import cont2discrete, lfilter

from mbd.models.robots.servo import CascadeGains, DCDrive
from mbd.system import ModelError

__all__ = [
    "ServoDesign",
    "ServoSpec",
    "TuningError",
    "cascade_closed_loop",
    "cascade_loop_at_actuator",
    "tune_cascade",
]

#: The prototype is designed with this much headroom against the spec.
DESIGN_MARGIN = {"overshoot": 0.6, "bandwidth": 1.15, "settling_time": 1.15}


#: Overshoot below this (fraction) counts as none: sampling leaves a trace of it.
OVERSHOOT_TOLERANCE = 1e-3


class TuningError(ModelError):
    """A servo specification that the cascade cannot meet with the given drive."""


@dataclass(frozen=True)
class ServoSpec:
    """What the joint's position loop ``q_ref -> q`` must achieve.

    Parameters
    ----------
    bandwidth:
        Minimum -3 dB bandwidth [rad/s].
    overshoot:
        Maximum step overshoot (fraction, 0.05 = 5 %).
    settling_time:
        Maximum 2 % settling time [s] (optional).
    current_bandwidth:
        Current-loop bandwidth [rad/s] (default ``separation`` times the outer poles).
    separation:
        Ratio of current-loop bandwidth to the outer loops' pole magnitude.
    """

    bandwidth: float
    overshoot: float = 0.05
    settling_time: float | None = None
    current_bandwidth: float | None = None
    separation: float = 8.0


@dataclass(frozen=True)
class ServoDesign:
    """Gains, the verified metrics and the linear closed loop ``q_ref -> q``."""

    gains: CascadeGains
    metrics: dict[str, float]
    closed_loop: Any


def _prototype(zeta: float, w: float = 1.0) -> control.TransferFunction:
    return control.tf([w**3], np.polymul([1, w], [1, 2 * zeta * w, w**2]))


@lru_cache(maxsize=64)
def _prototype_overshoot(zeta: float) -> float:
    """Step overshoot of the unit prototype (its exact zero-order-hold samples every 10 ms)."""
    num, den, _ = cont2discrete(([1.0], np.polymul([1, 1], [1, 2 * zeta, 1])), 0.01, "zoh")
    y = lfilter(num.ravel(), den, np.ones(4000))  # 40 time constants
    return max(0.0, float(y.max()) - 1.0)


@lru_cache(maxsize=64)
def _zeta_for_overshoot(target: float) -> float:
    """Smallest prototype damping whose step overshoot is at most ``target``."""
    lo, hi = 0.05, 1.0  # overshoot decreases with zeta; 0 at zeta = 1 (triple pole)
    if target <= 0:
        return hi
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _prototype_overshoot(mid) <= target else (mid, hi)
    return hi


def _bandwidth(sys: Any) -> float:
    """First frequency [rad/s] where the gain drops 3 dB below its DC value."""
    top = np.pi / sys.dt if sys.dt else 1e4 * max(1.0, float(np.max(np.abs(control.poles(sys)))))
    w = np.logspace(-3, np.log10(top), 400, endpoint=False)
    mag = np.abs(control.frequency_response(sys, w).complex).ravel()
    thr = mag[0] * 10 ** (-3 / 20)
    below = np.flatnonzero(mag < thr)
    if below.size == 0:
        return float("inf")
    k = below[0]

    def excess(x: float) -> float:
        return float(np.abs(control.frequency_response(sys, [x]).complex).ravel()[0]) - thr

    return float(brentq(excess, w[k - 1], w[k], xtol=1e-12, rtol=1e-12))


def _mechanics(drive: DCDrive, J_load: float, b_load: float) -> tuple[float, float]:
    return J_load + drive.reflected_inertia, b_load + drive.N**2 * drive.b_m + drive.F_v


def _matrices(drive: DCDrive, J_load: float, gains: CascadeGains, b_load: float):
    """Linear plant (u -> q, qd, i) and controller ([r, q, qd, i] -> u) matrices."""
    d, g = drive, gains
    J, b = _mechanics(d, J_load, b_load)
    A = np.array(
        [[0.0, 1.0, 0.0], [0.0, -b / J, d.N * d.k_t / J], [0.0, -d.k_e * d.N / d.L, -d.R / d.L]]
    )
    B = np.array([[0.0], [0.0], [1.0 / d.L]])
    c = 1.0 / (d.N * d.k_t)
    Ac = np.array([[0.0, 0.0], [g.K_ii * c, 0.0]])
    Bc = np.array(
        [
            [g.K_iv * g.K_pp, -g.K_iv * g.K_pp, -g.K_iv, 0.0],
            [0.0, 0.0, -g.K_ii * g.K_pv * c, -g.K_ii],
        ]
    )
    Cc = np.array([[g.K_pi * c, 1.0]])
    Dc = np.array([[0.0, 0.0, -g.K_pi * g.K_pv * c + d.k_e * d.N, -g.K_pi]])
    return A, B, Ac, Bc, Cc, Dc


def _discretize(A, B, Ac, Bc, Ts):
    P = control.c2d(control.ss(A, B, np.eye(3), 0), Ts, "zoh")
    return P.A, P.B, np.eye(2) + Ts * Ac, Ts * Bc


def cascade_closed_loop(
    drive: DCDrive,
    J_load: float,
    gains: CascadeGains,
    *,
    Ts: float | None = None,
    b_load: float = 0.0,
) -> control.StateSpace:
    """Linear closed loop ``q_ref -> q`` (continuous, or discrete with period ``Ts``).

    States ``q, qd, i, I_v, I_i``; saturation and Coulomb friction are not in the model.
    """
    A, B, Ac, Bc, Cc, Dc = _matrices(drive, J_load, gains, b_load)
    if Ts is not None:
        A, B, Ac, Bc = _discretize(A, B, Ac, Bc, Ts)
    Acl = np.block([[A + B @ Dc[:, 1:], B @ Cc], [Bc[:, 1:], Ac]])
    Bcl = np.vstack([B @ Dc[:, :1], Bc[:, :1]])
    Ccl = np.array([[1.0, 0, 0, 0, 0]])
    return control.ss(Acl, Bcl, Ccl, 0, 0 if Ts is None else Ts)


def cascade_loop_at_actuator(
    drive: DCDrive,
    J_load: float,
    gains: CascadeGains,
    *,
    Ts: float | None = None,
    b_load: float = 0.0,
) -> control.StateSpace:
    """Open loop broken at the motor voltage (negative-feedback convention), for margins."""
    A, B, Ac, Bc, Cc, Dc = _matrices(drive, J_load, gains, b_load)
    dt = 0
    if Ts is not None:
        A, B, Ac, Bc = _discretize(A, B, Ac, Bc, Ts)
        dt = Ts
    P = control.ss(A, B, np.eye(3), np.zeros((3, 1)), dt)
    K = control.ss(Ac, Bc[:, 1:], Cc, Dc[:, 1:], dt)
    return -control.series(P, K)


def _step_metrics(sys: Any) -> tuple[float, float, float]:
    """Overshoot (fraction), 2 % settling time and 10-90 % rise time of the unit step.

    Uses the exact zero-order-hold samples of the response, computed in one ``lfilter``
    call (a continuous system is sampled at 4000 points over 12 slowest time constants).
    """
    poles = control.poles(sys)
    if sys.dt:
        dt, D = sys.dt, sys
        slow = np.max(np.abs(poles))
        n = int(min(2e5, 12 / max(1e-9, -np.log(slow)))) if slow < 1 else 20000
    else:  # step samples are exact at any dt: take 4000 over 12 slowest time constants
        n = 4000
        dt = 12 / (np.min(np.abs(poles.real)) * n)
        D = control.c2d(sys, dt, "zoh")
    tf = control.ss2tf(D)
    y = lfilter(np.asarray(tf.num[0][0], float), np.asarray(tf.den[0][0], float), np.ones(n))
    t = dt * np.arange(1, n + 1)
    final = float(np.real(control.dcgain(sys)))
    overshoot = max(0.0, (float(y.max()) - final) / abs(final))
    outside = np.flatnonzero(np.abs(y - final) > 0.02 * abs(final))
    settling = float(t[min(outside[-1] + 1, n - 1)]) if outside.size else 0.0
    rise = float(t[np.argmax(y >= 0.9 * final)] - t[np.argmax(y >= 0.1 * final)])
    return overshoot, settling, rise


def _metrics(cl: Any, loop: Any) -> dict[str, float]:
    overshoot, settling, rise = _step_metrics(cl)
    gm, pm = (np.atleast_1d(v) for v in control.stability_margins(loop, returnall=True)[:2])
    top = np.pi / loop.dt if loop.dt else 1e5
    w = np.logspace(-2, np.log10(top), 500, endpoint=False)
    sm = np.abs(1 + control.frequency_response(loop, w).complex).ravel()
    poles = control.poles(cl)
    stable = bool(np.all(np.abs(poles) < 1)) if cl.dt else bool(np.all(poles.real < 0))
    upper, lower = gm[gm > 1], gm[gm < 1]
    return {
        "bandwidth": _bandwidth(cl),
        "overshoot": overshoot,
        "settling_time": settling,
        "rise_time": rise,
        "gain_margin": float(upper.min()) if upper.size else float("inf"),
        "gain_margin_lower": float(lower.max()) if lower.size else 0.0,
        "phase_margin_deg": float(pm.min()) if pm.size else float("inf"),
        "stability_margin": float(sm.min()),
        "stable": float(stable),
    }


def tune_cascade(
    drive: DCDrive,
    J_load: float,
    spec: ServoSpec,
    *,
    Ts: float | None = None,
    b_load: float = 0.0,
    joint: str = "joint",
) -> ServoDesign:
    """Design the cascade of one joint to meet ``spec``; see the module docstring.

    Parameters
    ----------
    drive:
        Motor, gear and friction data.
    J_load, b_load:
        Load inertia and viscous damping at the joint (e.g. the diagonal of the arm's
        mass matrix at a typical or worst-case configuration).
    spec:
        Bandwidth, overshoot and settling requirements of ``q_ref -> q``.
    Ts:
        Controller sample period [s] for a discrete design (default: continuous).
    joint:
        The joint's name for messages.
    """
    where = f"servo tuning of joint '{joint}'"
    if not spec.bandwidth > 0 or not 0 <= spec.overshoot < 1:
        raise TuningError(f"{where}: need bandwidth > 0 and 0 <= overshoot < 1, got {spec}")
    J, b = _mechanics(drive, J_load, b_load)
    zeta = _zeta_for_overshoot(DESIGN_MARGIN["overshoot"] * spec.overshoot)
    unit = _prototype(zeta)
    w = DESIGN_MARGIN["bandwidth"] * spec.bandwidth / _bandwidth(unit)
    if spec.settling_time is not None:
        ts_unit = _step_metrics(control.tf2ss(unit))[1]
        w = max(w, DESIGN_MARGIN["settling_time"] * ts_unit / spec.settling_time)
    w_i = spec.current_bandwidth or spec.separation * w
    if Ts is not None and w_i * Ts > 0.5:
        raise TuningError(
            f"{where}: the current loop needs {w_i:.4g} rad/s, too fast for Ts = {Ts:g} s "
            f"(w_i Ts = {w_i * Ts:.3g} > 0.5); lower the bandwidth or the separation, or "
            f"sample faster"
        )
    K_pv = (1 + 2 * zeta) * w * J - b
    if K_pv <= 0:
        raise TuningError(
            f"{where}: the joint's own damping b = {b:g} already exceeds the spec's "
            f"(1 + 2 zeta) w J = {(1 + 2 * zeta) * w * J:g}; ask for a higher bandwidth"
        )
    gains = CascadeGains(
        K_pp=w / (1 + 2 * zeta),
        K_pv=K_pv,
        K_iv=(1 + 2 * zeta) * w**2 * J,
        K_pi=drive.L * w_i,
        K_ii=drive.R * w_i,
    )
    cl = cascade_closed_loop(drive, J_load, gains, Ts=Ts, b_load=b_load)
    metrics = _metrics(cl, cascade_loop_at_actuator(drive, J_load, gains, Ts=Ts, b_load=b_load))
    metrics.update({"zeta": zeta, "omega": w, "current_bandwidth": w_i})
    failed = []
    if not metrics["stable"]:
        failed.append("the closed loop is unstable")
    if metrics["bandwidth"] < spec.bandwidth:
        failed.append(f"bandwidth {metrics['bandwidth']:.4g} < {spec.bandwidth:g} rad/s")
    if metrics["overshoot"] > spec.overshoot + OVERSHOOT_TOLERANCE:
        failed.append(f"overshoot {metrics['overshoot']:.3%} > {spec.overshoot:.3%}")
    if spec.settling_time is not None and metrics["settling_time"] > spec.settling_time:
        failed.append(f"settling time {metrics['settling_time']:.4g} > {spec.settling_time:g} s")
    if failed:
        raise TuningError(
            f"{where}: the verified loop misses the spec: {'; '.join(failed)} (current loop "
            f"{w_i:.4g} rad/s, outer poles {w:.4g} rad/s); raise the separation or Ts rate, "
            f"or relax the spec"
        )
    return ServoDesign(gains, metrics, cl)
