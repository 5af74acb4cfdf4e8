"""Hand-made models whose event iteration cycles: the Python event loop and the compiled
engine resolve them by the same rule (mbd.event_simulation._Run.resolve_cycle)."""

import casadi as ca

from mbd.events import Indicator, hybrid_continuous
from mbd.system import Signal, System


def coupled_modes(frustrated=False):
    """x' = 1 from x = -1, the relation c = (x > 0) and two modes a, b with relations of
    each other (a mixed Boolean system), w' = a - 2 b.

    Coupled: a = (1.5 - a - b - 2 (1 - c) > 0), b = (c - a - 0.5 > 0).  Before t = 1 the
    only consistent set is a = b = 0; after it, a = 1, b = 0 is the only one (by hand:
    (0, 0) gives (1, 1), which gives (0, 0), and (0, 1) gives a = 1), so w = max(0, t - 1).
    Frustrated: a = (c - b - 0.5 > 0), b = (a - 0.5 > 0), which after t = 1 no set solves.
    """
    x, m = ca.SX.sym("x", 2), ca.SX.sym("m", 3)
    a, b, c = m[0], m[1], m[2]

    def holds(e):
        return ca.if_else(e > 0, 1.0, 0.0)

    c_next = holds(x[0])
    if frustrated:
        a_next, b_next = holds(c - b - 0.5), holds(a - 0.5)
    else:
        a_next, b_next = holds(1.5 - a - b - 2 * (1 - c)), holds(c - a - 0.5)
    cont = hybrid_continuous(
        states=[Signal("x", start=-1.0), Signal("w")], inputs=[], outputs=["w_out"],
        modes=["a", "b", "c"], indicators=[Indicator("x_zero")], x=x, u=None, p=None, m=m,
        xdot=ca.vertcat(1.0, a - 2 * b), y=x[1], zc=x[0],
        m_next=ca.vertcat(a_next, b_next, c_next),
    )  # fmt: skip
    return System("coupled", continuous=cont)


def diode_like(delta=1e-9):
    """x' = -1 from x = 1 and one mode d whose indicator moves with it, as an ideal
    diode's curve parameter does: s = x + (2 d - 1) delta, d = (s < 0).  Where s of d = 0
    crosses (t = 1 - delta), d = 0 gives 1 and d = 1 gives 0: no consistent set, and the
    crossing's set d = 1 is taken; w' = d, so w = max(0, t - (1 - delta))."""
    x, d = ca.SX.sym("x", 2), ca.SX.sym("d")
    s = x[0] + (2 * d - 1) * delta
    cont = hybrid_continuous(
        states=[Signal("x", start=1.0), Signal("w")], inputs=[], outputs=["w_out"],
        modes=["d"], indicators=[Indicator("s")], x=x, u=None, p=None, m=d,
        xdot=ca.vertcat(-1.0, d), y=x[1], zc=s, m_next=ca.if_else(s < 0, 1.0, 0.0),
    )  # fmt: skip
    return System("diode_like", continuous=cont)


def flipping_modes(n=7):
    """n modes that all flip at every pass of the event iteration once x' = 1 from x = -1
    crosses zero: a cycle through 2^n combinations, more than the search takes for n = 7."""
    x, m = ca.SX.sym("x"), ca.SX.sym("m", n)
    on = ca.if_else(x > 0, 1.0, 0.0)
    cont = hybrid_continuous(
        states=[Signal("x", start=-1.0)], inputs=[], outputs=["y"],
        modes=[f"m{i}" for i in range(n)], indicators=[Indicator("x_zero")], x=x, u=None,
        p=None, m=m, xdot=1.0, y=x, zc=x, m_next=on * (1 - m) + (1 - on) * m,
    )  # fmt: skip
    return System("flipping", continuous=cont)
