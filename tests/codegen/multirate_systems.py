"""A multi-rate test controller that records its own schedule, and that schedule by hand."""

from __future__ import annotations

import casadi as ca
import numpy as np

from mbd.system import Continuous, Discrete, RateGroup, Signal, System

__all__ = ["HAND", "TS", "check_schedule", "counting_controller", "counting_loop"]

TS = 1e-3


def counting_controller(rates=None) -> System:
    """A controller that records its own schedule.

    ``k`` counts base ticks (group ``fast``, every tick); groups ``a`` (every 2 from tick 1)
    and ``b`` (every 5 from tick 2) store the tick they last ran at (``last_*``) and how
    often they ran (``runs_*``).  ``y_b = k + 100 runs_a`` reads group ``a``'s state at a
    tick both run (7, 17, ...): it must be the value from the tick's start.
    """
    k, la, ra, lb, rb, u = (ca.SX.sym(n) for n in ("k", "la", "ra", "lb", "rb", "u"))
    rates = rates or [
        RateGroup("fast", 1, 0, states=["k"], outputs=["y_fast"]),
        RateGroup("a", 2, 1, states=["last_a", "runs_a"], outputs=["y_a"]),
        RateGroup("b", 5, 2, states=["last_b", "runs_b"], outputs=["y_b"]),
    ]
    disc = Discrete.from_sx(
        Ts=TS,
        states=[
            Signal("k"),
            Signal("last_a", start=-1.0),
            Signal("runs_a"),
            Signal("last_b", start=-1.0),
            Signal("runs_b"),
        ],  # fmt: skip
        inputs=["u"],
        outputs=[Signal("y_fast"), Signal("y_a", start=-3.0), Signal("y_b", start=-5.0)],
        z=[k, la, ra, lb, rb],
        u=u,
        p=[],
        z_next=[k + 1, k, ra + 1, k, rb + 1],
        y=[k, 10 * k + u, k + 100 * ra],
        rates=rates,
    )
    return System("counting", discrete=disc)


# The schedule computed by hand from the periods and offsets, ticks 0..12:
# a runs at 1, 3, 5, 7, 9, 11; b at 2, 7, 12.  Recorded states are those at a tick's
# start (before its update), outputs those after the tick's groups ran.
HAND = {
    "k": list(range(13)),
    "last_a": [-1, -1, 1, 1, 3, 3, 5, 5, 7, 7, 9, 9, 11],
    "runs_a": [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6],
    "last_b": [-1, -1, -1, 2, 2, 2, 2, 2, 7, 7, 7, 7, 7],
    "runs_b": [0, 0, 0, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2],
    "y_fast": list(range(13)),
    "y_a": [-3, 10.5, 10.5, 30.5, 30.5, 50.5, 50.5, 70.5, 70.5, 90.5, 90.5, 110.5, 110.5],
    "y_b": [-5, -5, 102, 102, 102, 102, 102, 307, 307, 307, 307, 307, 612],
}


def check_schedule(res) -> None:
    for name, want in HAND.items():
        np.testing.assert_array_equal(res[name], np.asarray(want, dtype=float), err_msg=name)


def counting_loop(rates=None) -> System:
    """:func:`counting_controller` in a closed loop, for sessions that need a plant: the
    plant takes the three outputs and measures a constant ``u = 0.5``."""
    ctrl = counting_controller(rates).discrete
    x = ca.SX.sym("x")
    y = [ca.SX.sym(n) for n in ("y_fast", "y_a", "y_b")]
    plant = Continuous.from_sx(
        states=[Signal("x", start=0.5)], inputs=["y_fast", "y_a", "y_b"], outputs=["u"],
        x=x, u=y, p=[], xdot=0 * (y[0] + y[1] + y[2]), y=x,
    )  # fmt: skip
    return System("counting_loop", continuous=plant, discrete=ctrl)
