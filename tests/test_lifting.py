"""Linearisation of multi-rate models over one frame (mbd.lifting).

The case is a two-rate PI controller: the proportional path and the command every base
tick ``T``, the integrator every second tick.  By hand (docs/THEORY.md §1.9), alone
around a plant model of its own (a discrete first-order lag in the fast group) and closed
around a continuous first-order plant, whose zero-order-hold discretisation python-control
computes (``control.c2d``).  The nonlinear versions (a saturating actuator, a cubic
spring) decay near their equilibrium at the rate of the frame map's spectral radius.
"""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest

from mbd.simulation import simulate
from mbd.system import Continuous, Discrete, Parameter, RateGroup, Signal, System

T, A_LAG, B_LAG, KP, KI = 0.1, 0.9, 0.5, 0.8, 0.3
PLANT_A, PLANT_B, CUBIC = 1.0, 2.0, 0.5


def _rates():
    return [
        RateGroup("fast", 1, 0, states=("xp",), outputs=("y",)),
        RateGroup("slow", 2, 0, states=("zi",), outputs=("w",)),
    ]


def two_rate_loop(nonlinear: bool = False) -> System:
    """A discrete lag ``xp+ = a xp + b act(u)`` (fast), ``u = kp (r - xp) + zi``, and its
    integrator ``zi+ = zi + ki (r - xp)`` (slow); outputs ``y = xp`` (fast), ``w = zi``
    (slow, held between its ticks).  ``act`` is ``tanh`` when nonlinear (slope 1 at 0)."""
    z, r, p = ca.SX.sym("z", 2), ca.SX.sym("r"), ca.SX.sym("p", 4)
    a, b, kp, ki = p[0], p[1], p[2], p[3]
    u = kp * (r - z[0]) + z[1]
    act = ca.tanh(u) if nonlinear else u
    disc = Discrete.from_sx(
        Ts=T, states=[Signal("xp"), Signal("zi")], inputs=[Signal("r")],
        outputs=[Signal("y"), Signal("w")], z=z, u=r, p=p,
        z_next=ca.vertcat(a * z[0] + b * act, z[1] + ki * (r - z[0])),
        y=ca.vertcat(z[0], z[1]), rates=_rates(),
    )  # fmt: skip
    params = [Parameter(n, v) for n, v in (("a", A_LAG), ("b", B_LAG), ("kp", KP), ("ki", KI))]
    return System("two_rate_loop", parameters=params, discrete=disc)


def pi_around_plant(nonlinear: bool = False) -> System:
    """``x' = -a x - c x^3 + b u`` (``c = 0`` when linear), ``y = x``, under the two-rate PI
    ``u = kp (r - y) + zi`` (fast), ``zi+ = zi + ki (r - y)`` (slow)."""
    x, u, pc = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p", 5)
    cubic = pc[4] if nonlinear else 0.0
    plant = Continuous.from_sx(
        states=[Signal("x")], inputs=[Signal("u")], outputs=[Signal("y")], x=x, u=u, p=pc,
        xdot=-pc[0] * x - cubic * x**3 + pc[1] * u, y=x,
    )  # fmt: skip
    zi, ud = ca.SX.sym("zi"), ca.SX.sym("ud", 2)  # r, y
    e = ud[0] - ud[1]
    disc = Discrete.from_sx(
        Ts=T, states=[Signal("zi")], inputs=[Signal("r"), Signal("y")], outputs=[Signal("u")],
        z=zi, u=ud, p=pc, z_next=zi + pc[3] * e, y=pc[2] * e + zi,
        rates=[RateGroup("fast", 1, 0, outputs=("u",)), RateGroup("slow", 2, 0, states=("zi",))],
    )  # fmt: skip
    params = [
        Parameter(n, v)
        for n, v in (("a", PLANT_A), ("b", PLANT_B), ("kp", KP), ("ki", KI), ("c", CUBIC))
    ]
    return System("pi_plant", parameters=params, continuous=plant, discrete=disc)


def test_the_lifted_controller_is_the_frame_map_worked_by_hand():
    lifted = two_rate_loop().frame_linearization()
    alpha = A_LAG - B_LAG * KP
    # tick 0: both groups; tick 1: the fast one, the integrator (and w) held
    A = [[alpha**2 - B_LAG * KI, alpha * B_LAG + B_LAG, 0.0], [-KI, 1.0, 0.0], [0.0, 1.0, 0.0]]
    B = [[alpha * B_LAG * KP + B_LAG * KI, B_LAG * KP], [KI, 0.0], [0.0, 0.0]]
    # y_0 = xp_0, w_0 = zi_0, y_1 = xp_1, w_1 = zi_0 (held)
    C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [alpha, B_LAG, 0.0], [0.0, 1.0, 0.0]]
    D = [[0.0, 0.0], [0.0, 0.0], [B_LAG * KP, 0.0], [0.0, 0.0]]
    for got, want in zip((lifted.A, lifted.B, lifted.C, lifted.D), (A, B, C, D)):
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-15)
    assert lifted.dt == pytest.approx(2 * T) and lifted.ticks == 2
    assert lifted.states == ("xp", "zi", "hold(w)")
    assert lifted.inputs == ("r[0]", "r[1]")
    assert lifted.outputs == ("y[0]", "w[0]", "y[1]", "w[1]")


def test_linearize_of_a_multi_rate_controller_is_the_lifted_system():
    sys_ = two_rate_loop()
    ss = sys_.linearize()
    lifted = sys_.frame_linearization()
    assert isinstance(ss, control.StateSpace) and ss.dt == pytest.approx(2 * T)
    np.testing.assert_array_equal(ss.A, lifted.A)
    assert ss.input_labels == ["r[0]", "r[1]"]
    # the lifted step response is the model's own simulation, sampled per tick
    res = simulate(sys_, 20 * T, dt=T, inputs={"r": 1.0}, z0=[0.0, 0.0])
    frames = 10
    resp = control.forced_response(ss, T=np.arange(frames) * 2 * T, U=np.ones((2, frames)))
    y = np.asarray(resp.outputs)
    np.testing.assert_allclose(y[0], res["y"][0 : 2 * frames : 2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(y[2], res["y"][1 : 2 * frames : 2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(y[3], res["w"][1 : 2 * frames : 2], rtol=1e-12, atol=1e-14)


def _zoh_by_python_control():
    d = control.c2d(control.ss(-PLANT_A, PLANT_B, 1.0, 0.0), T, method="zoh")
    return float(d.A[0, 0]), float(d.B[0, 0])


def test_the_closed_loop_frame_map_against_python_controls_discretisation():
    ad, bd = _zoh_by_python_control()
    # on [x, zi, hold(u)]: u = kp (r - x) + zi every tick, zi += ki (r - x) at even ticks
    even = np.array([[ad - bd * KP, bd, 0.0], [-KI, 1.0, 0.0], [-KP, 1.0, 0.0]])
    odd = np.array([[ad - bd * KP, bd, 0.0], [0.0, 1.0, 0.0], [-KP, 1.0, 0.0]])
    lifted = pi_around_plant().frame_linearization(x0=[0.0], z0=[0.0], u0={"r": 0.0})
    np.testing.assert_allclose(lifted.A, odd @ even, rtol=1e-12, atol=1e-14)
    assert lifted.states == ("x", "zi", "hold(u)") and lifted.dt == pytest.approx(2 * T)
    # the reference input of each tick: B's columns r[0], r[1]
    b_even, b_odd = np.array([bd * KP, KI, KP]), np.array([bd * KP, 0.0, KP])
    np.testing.assert_allclose(lifted.B[:, 0], odd @ b_even, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(lifted.B[:, 1], b_odd, rtol=1e-12, atol=1e-14)


def _decay_per_frame(lifted, samples: np.ndarray, first: int, last: int) -> tuple[float, float]:
    """The spectral radius of the frame map, and the decay per frame of the samples (the
    state at each frame's start) along its dominant mode: the dominant left eigenvector
    ``l`` of ``A`` gives ``l . xi_(j+1) = lambda l . xi_j`` in the linear model, so
    ``|l . xi|`` decays by exactly ``|lambda|`` per frame, a complex pair included.  ``l``
    is zero on the held outputs, which no later tick reads before it writes them."""
    values, vectors = np.linalg.eig(lifted.A.T)
    k = int(np.argmax(np.abs(values)))
    left = vectors[:, k]
    assert np.allclose(left[samples.shape[1] :], 0.0, atol=1e-12)
    along = np.abs(samples @ left[: samples.shape[1]])
    return float(np.abs(values[k])), float((along[last] / along[first]) ** (1 / (last - first)))


@pytest.mark.parametrize("model", [two_rate_loop, pi_around_plant])
def test_the_nonlinear_model_decays_at_the_frame_maps_spectral_radius(model):
    lifted = model().frame_linearization()
    nonlinear = model(nonlinear=True)
    frames = 30
    if nonlinear.continuous is None:
        res = simulate(nonlinear, 2 * frames * T, dt=T, inputs={"r": 0.0}, z0=[1e-4, 0.0])
        states = np.column_stack([res["xp"], res["zi"]])
    else:
        res = simulate(nonlinear, 2 * frames * T, dt=T / 100, inputs={"r": 0.0}, x0=[1e-4])
        states = np.column_stack([res["x"], res["zi"]])
    at_frames = states[np.isclose(np.mod(res.t + 1e-12, 2 * T), 0.0, atol=1e-9)]
    rho, measured = _decay_per_frame(lifted, at_frames, 5, frames)
    assert 0.3 < rho < 0.95  # a decay to measure
    assert measured == pytest.approx(rho, rel=1e-4), (measured, rho, lifted.poles)
