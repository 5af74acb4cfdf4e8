"""A hand-made model whose event iteration cycles: the Python event loop and the compiled
engine resolve it by the same rule (mbd.event_simulation._Run.resolve_cycle)."""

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
