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
