"""Tracking controllers: designed poles, Lyapunov decrease, convergence of the closed loop.

The poles are checked on the real closed loop, not on the error equations of
docs/THEORY.md §10.2: the
robot and the reference robot both move by the unicycle kinematics, the controller
sees their poses, and the Jacobian of the error rate with respect to the error is formed
by the chain rule through the pose.
"""

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import load
from mbd.cli import main
from mbd.models.vehicles.mobile_robots import DIFF_DRIVE_DATA
from mbd.models.vehicles.tracking import (
    UnknownController,
    diff_drive_tracking,
    lyapunov_function,
    tracking_commands,
    tracking_errors,
    tracking_law,
)
from mbd.models.vehicles.trajectories import circle, figure_eight
from mbd.simulation import simulate

GAINS = {"zeta": 0.8, "a": 1.7, "b_gain": 12.0}


def unicycle(pose, v, w):
    return ca.vertcat(v * ca.cos(pose[2]), v * ca.sin(pose[2]), w)


def closed_loop_error_jacobian(kind, v_r, w_r, ref_pose=(0.4, -0.2, 0.7)):
    """d(e')/de at e = 0 for a reference robot moving with constant (v_r, w_r)."""
    pose = ca.SX.sym("pose", 3)
    ref = ca.SX.sym("ref", 3)
    v, w, _ = tracking_commands(kind, pose, ref, v_r, w_r, GAINS)
    e = tracking_errors(pose, ref)
    edot = ca.jtimes(e, pose, unicycle(pose, v, w)) + ca.jtimes(e, ref, unicycle(ref, v_r, w_r))
    f = ca.Function("J", [pose, ref], [edot, ca.jacobian(edot, pose), ca.jacobian(e, pose)])
    e_rate, d_edot, d_e = (np.array(m) for m in f(ref_pose, ref_pose))
    assert np.allclose(e_rate, 0, atol=1e-14)  # e = 0 is an equilibrium
    return d_edot @ np.linalg.inv(d_e)


def designed_poles(kind, v_r, w_r):
    z = GAINS["zeta"]
    a = GAINS["a"] if kind == "linear" else np.sqrt(w_r**2 + GAINS["b_gain"] * v_r**2)
    return np.roots(np.polymul([1, 2 * z * a], [1, 2 * z * a, a**2]))


@pytest.mark.parametrize("kind", ["linear", "scaled", "lyapunov"])
@pytest.mark.parametrize("v_r,w_r", [(0.3, 0.3), (1.0, -0.4), (-0.5, 0.2), (0.2, 0.0)])
def test_linearised_error_system_has_the_designed_poles(kind, v_r, w_r):
    J = closed_loop_error_jacobian(kind, v_r, w_r)
    got = np.sort_complex(np.linalg.eigvals(J))
    want = np.sort_complex(designed_poles(kind, v_r, w_r))
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9)
    # exactly the designed polynomial (coefficients, no eigenvalue sorting involved)
    np.testing.assert_allclose(np.poly(J), np.poly(want).real, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("kind", ["scaled", "lyapunov"])
def test_velocity_scaled_laws_are_defined_at_rest(kind):
    # turning on the spot: a = |w_r|; standing still: all gains vanish, no division
    J = closed_loop_error_jacobian(kind, 0.0, 0.5)
    np.testing.assert_allclose(np.poly(J), np.poly(designed_poles(kind, 0.0, 0.5)), atol=1e-12)
    u1, u2 = tracking_law(kind, ca.DM([0.1, 0.2, 0.3]), 0.0, 0.0, GAINS)
    assert float(u1) == 0.0 and float(u2) == 0.0


def test_lyapunov_derivative_along_the_true_kinematics():
    """V' through the real kinematics equals -k1 k4 e1^2 - k3 e3^2 at random states."""
    pose, ref = ca.SX.sym("pose", 3), ca.SX.sym("ref", 3)
    v_r, w_r = ca.SX.sym("v_r"), ca.SX.sym("w_r")
    v, w, e = tracking_commands("lyapunov", pose, ref, v_r, w_r, GAINS)
    V = lyapunov_function(e, GAINS["b_gain"])
    Vdot = ca.jtimes(V, pose, unicycle(pose, v, w)) + ca.jtimes(V, ref, unicycle(ref, v_r, w_r))
    f = ca.Function("f", [pose, ref, v_r, w_r], [Vdot, e])
    rng = np.random.default_rng(4)
    for _ in range(50):
        p, r = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        vr, wr = rng.uniform(-1, 1), rng.uniform(-1, 1)
        vd, ev = f(p, r, vr, wr)
        e1, _, e3 = np.array(ev).ravel()
        k = 2 * GAINS["zeta"] * np.sqrt(wr**2 + GAINS["b_gain"] * vr**2)
        assert float(vd) == pytest.approx(-k * GAINS["b_gain"] * e1**2 - k * e3**2, abs=1e-12)


def _figure_eight_rates(t, size=1.5, period=30.0):
    W = 2 * np.pi / period
    xd, yd = size * W * ca.cos(W * t), size * W * ca.cos(2 * W * t)
    xdd, ydd = -size * W**2 * ca.sin(W * t), -2 * size * W**2 * ca.sin(2 * W * t)
    v = ca.sqrt(xd**2 + yd**2)
    return v, (xd * ydd - yd * xdd) / v**2


@pytest.mark.parametrize("reference", ["circle", "figure_eight"])
def test_lyapunov_controller_converges_with_nonincreasing_v(reference):
    s = ca.SX.sym("s", 7)  # robot pose, reference pose, time
    pose, ref, t = s[0:3], s[3:6], s[6]
    if reference == "circle":
        v_r, w_r, ref0 = 0.3 + 0 * t, 0.3 + 0 * t, [1.0, 0.0, np.pi / 2]
    else:
        (v_r, w_r), ref0 = _figure_eight_rates(t), [0.0, 0.0, np.pi / 4]
    v, w, e = tracking_commands("lyapunov", pose, ref, v_r, w_r, GAINS)
    ode = ca.vertcat(unicycle(pose, v, w), unicycle(ref, v_r, w_r), 1)
    grid = np.linspace(0, 40, 401)
    sim = ca.integrator(
        "sim", "cvodes", {"x": s, "ode": ode}, 0, grid[1:], {"abstol": 1e-12, "reltol": 1e-11}
    )
    s0 = [ref0[0] - 0.5, ref0[1] + 0.4, ref0[2] + 1.0] + ref0 + [0.0]
    traj = np.hstack([np.array(s0)[:, None], np.array(sim(x0=s0)["xf"])])
    Vf = ca.Function("V", [s], [lyapunov_function(e, GAINS["b_gain"]), e])
    Vs = np.array([float(Vf(traj[:, k])[0]) for k in range(traj.shape[1])])
    assert np.all(np.diff(Vs) <= 1e-10 * Vs[0])
    assert Vs[-1] < 1e-6 * Vs[0]
    assert np.max(np.abs(np.array(Vf(traj[:, -1])[1]))) < 2e-3


@pytest.mark.parametrize("kind", ["linear", "scaled", "lyapunov"])
@pytest.mark.parametrize("reference", [circle(1.0, 0.3, 40.0), figure_eight(duration=40.0)])
def test_sampled_diff_drive_loop_converges(kind, reference):
    sys_ = diff_drive_tracking(kind=kind, reference=reference)
    res = simulate(sys_, 40.0, dt=0.01)
    wmax = DIFF_DRIVE_DATA["omega_max"]
    assert np.max(np.abs(res["omega_l_cmd"])) <= wmax
    assert np.max(np.abs(res["omega_r_cmd"])) <= wmax
    assert np.hypot(res["e1"][-1], res["e2"][-1]) < 2e-3
    assert abs(res["e3"][-1]) < 2e-3
    if kind == "lyapunov":
        assert res["V"][-1] < 1e-3 * res["V"][0]


def test_controller_is_a_pure_sampled_function_with_safe_outputs():
    sys_ = load("diff_drive_tracking")
    d = sys_.discrete
    assert d.Ts == 0.01 and d.states == ()
    for name in ("omega_l_cmd", "omega_r_cmd"):
        sig = next(s for s in d.outputs if s.name == name)
        assert (sig.min, sig.max, sig.safe) == (-20.0, 20.0, 0.0)
    assert set(sys_.metadata["stimuli"]) == {"x_r", "y_r", "theta_r", "v_r", "w_r"}
    # same inputs, same outputs: G(z, u, p) with no hidden state
    u = np.array([0.3, 0.1, 0.2, 0.4, 0.1, 0.0, 0.0, 0.0])
    y1 = np.array(d.G([], u, sys_.p0))
    y2 = np.array(d.G([], u, sys_.p0))
    np.testing.assert_array_equal(y1, y2)


def test_cli_simulates_the_tracking_loop(capsys):
    assert main(["simulate", "diff_drive_tracking", "--stop", "2", "--dt", "0.01"]) == 0
    assert "omega_l_cmd" in capsys.readouterr().out


def test_unknown_controller_kind():
    with pytest.raises(UnknownController, match="'pid'.*linear, scaled, lyapunov"):
        diff_drive_tracking(kind="pid")
