"""Closed-form references of the event models (derivations in ``test_hybrid.py``)."""

import math

import numpy as np


def ball_impacts(h0, e, g, n):
    t1 = math.sqrt(2 * h0 / g)
    v1 = g * t1
    times = [t1 + 2 * v1 / g * sum(e**j for j in range(1, k)) for k in range(1, n + 1)]
    speeds = [e ** (k - 1) * v1 for k in range(1, n + 1)]
    return np.array(times), np.array(speeds), t1 * (1 + 2 * e / (1 - e))


def stick_slip_phases(m, k, F_s, F_c, v_b, x, v, mode, stop):
    """[(t_start, t_end, mode, x_start, v_start)] of the analytic solution (see above)."""
    w = math.sqrt(k / m)
    phases, t = [], 0.0
    while t < stop:
        if mode == 0:
            tau = (F_s / k - x) / v_b
            phases.append((t, t + tau, 0, x, v))
            t, x, v, mode = t + tau, F_s / k, v_b, -1
            continue
        assert mode == -1, "the chosen parameters never slide forward"
        xc = F_c / k
        xi0, v0 = x - xc, v
        amp, delta = math.hypot(v0, xi0 * w), math.atan2(-xi0 * w, v0)
        base = math.acos(v_b / amp)
        roots = [(delta + s * base + 2 * math.pi * n) / w for s in (1, -1) for n in range(-2, 3)]
        tau = min(r for r in roots if r > 1e-12 / w)
        phases.append((t, t + tau, -1, x, v))
        x = xc + xi0 * math.cos(w * tau) + v0 / w * math.sin(w * tau)
        t, v = t + tau, v_b
        assert abs(k * x) <= F_s
        mode = 0
    return phases


def slip_state(m, k, F_c, phase, t):
    """Position during a backward-slip ``phase`` (a harmonic oscillation about F_c / k)."""
    w, (t0, _, _, x0, v0) = math.sqrt(k / m), phase
    xc = F_c / k
    tau = t - t0
    return xc + (x0 - xc) * np.cos(w * tau) + v0 / w * np.sin(w * tau)


def assert_stick_slip_result(res, values, stop, slip_atol=1e-8):
    """``res`` (a simulation of ``stick_slip`` with parameter ``values``, from rest, up to
    ``stop``) equals the analytic solution: switch times and phase durations to 1e-6, the
    mode sequence, stuck phases moving with the belt (1e-9) below the static limit, slip
    phases on the oscillation of :func:`slip_state` (``slip_atol``) at the Coulomb force."""
    m, k, F_s, F_c, v_b = (values[n] for n in ("m", "k", "F_s", "F_c", "v_belt"))
    phases = stick_slip_phases(m, k, F_s, F_c, v_b, 0.0, 0.0, -1, stop)
    switches = [ev for ev in res.events if ev.modes_after != ev.modes_before]
    ends = [p[1] for p in phases if p[1] < stop]
    assert len(switches) == len(ends) >= 7
    np.testing.assert_allclose([ev.t for ev in switches], ends, rtol=1e-6)
    # phase durations too (a shifted start would pass the times only by luck)
    np.testing.assert_allclose(
        np.diff([ev.t for ev in switches]), np.diff(ends), rtol=1e-6, atol=1e-9
    )
    assert [ev.modes_after["friction_mode"] for ev in switches] == [
        p[2] for p in phases[1 : len(switches) + 1]
    ]
    t = res.t
    for phase in phases:
        t0, t1, mode, x0, _ = phase
        inside = (t > t0 + 1e-9) & (t < min(t1, stop) - 1e-9)
        assert inside.any() and np.all(res["friction_mode"][inside] == mode)
        if mode == 0:  # stuck: moves with the belt
            assert np.max(np.abs(res["v"][inside] - v_b)) <= 1e-9
            np.testing.assert_allclose(res["x"][inside], x0 + v_b * (t[inside] - t0), atol=1e-9)
            assert np.all(np.abs(res["friction"][inside]) <= F_s)
        else:
            exact = slip_state(m, k, F_c, phase, t[inside])
            np.testing.assert_allclose(res["x"][inside], exact, atol=slip_atol)
            assert np.all(res["v_rel"][inside] < 0) and np.all(res["friction"][inside] == F_c)
