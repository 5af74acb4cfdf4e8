"""Electric power steering: boost-curve assist, prescribed torque, steer-by-wire angle loop,
and the lane-keeping closed loop with the car."""

import math

import control
import numpy as np
import pytest
import scipy.linalg

from mbd.catalog import load
from mbd.models.vehicles.eps import (
    UnknownEPSMode,
    angle_gains,
    boost_curve,
    eps,
    eps_lane_keeping,
    eps_plant,
)
from mbd.simulation import simulate


def assist_torque(sys_, res):
    """Torque the motor puts on the column, from the measured current (plant side)."""
    G = sys_.parameter("gear_ratio").value * sys_.parameter("motor_K_t").value
    return G * res["i_meas"]


def test_boost_curve_shape():
    b = lambda T, v: float(boost_curve(T, v, 4.0, 15.0, 0.3, 30.0))  # noqa: E731
    assert b(0.25, 0.0) == 0.0 and b(-0.29, 5.0) == 0.0  # dead zone
    assert b(2.3, 0.0) == pytest.approx(4.0 * 2.0)
    assert b(2.3, 15.0) == pytest.approx(2.0 * 2.0)  # gain halves at v_0
    assert b(-2.3, 30.0) == pytest.approx(-4.0 / 3 * 2.0)
    assert b(20.0, 0.0) == 30.0 and b(-20.0, 0.0) == -30.0  # torque limit


@pytest.mark.slow
def test_steady_state_assist_ratio_follows_the_boost_curve():
    sys_ = eps("assist", Ts=2e-3)
    levels = [(0.0, 0.25, 0.0), (6.0, 3.0, 0.0), (14.0, 3.0, 20.0), (22.0, -1.5, 20.0)]
    t = np.array([a for lv in levels for a in (lv[0], lv[0] + 1e-6)][1:] + [30.0])
    torque = np.repeat([lv[1] for lv in levels], 2)
    speed = np.repeat([lv[2] for lv in levels], 2)
    res = simulate(sys_, 30.0, dt=2e-3, inputs={"T_driver": (t, torque), "speed": (t, speed)})
    for t_end, T_d, v in [
        (6.0, 0.25, 0.0),
        (14.0, 3.0, 0.0),
        (22.0, 3.0, 20.0),
        (30.0, -1.5, 20.0),
    ]:
        k = int(round(t_end / 2e-3)) - 1
        T_s = res["T_sensor"][k]
        assert T_s == pytest.approx(T_d, rel=2e-3)  # at rest the driver's torque is the sensor's
        T_a = assist_torque(sys_, res)[k]
        want = float(boost_curve(T_s, v, 4.0, 15.0, 0.3, 30.0))
        assert T_a == pytest.approx(want, rel=1e-4, abs=1e-9)
        # the ratio the driver feels: total torque at the pinion over the driver's share
        if want:
            assert (T_s + T_a) / T_s == pytest.approx(
                1 + 4.0 / (1 + v / 15.0) * (1 - 0.3 / abs(T_s)), rel=1e-3
            )


def test_prescribed_driver_torque_is_reached():
    sys_ = eps("driver_torque", Ts=2e-3)
    res = simulate(sys_, 6.0, dt=2e-3)  # hand ramps to 0.3 rad, T_ref = 1.5 N m
    assert res["T_sensor"][-1] == pytest.approx(1.5, abs=1e-3)
    assert res["T_hand"][-1] == pytest.approx(1.5, abs=1e-3)


def _closed_loop(sys_):
    """Discrete-time closed loop of the angle controller and the ZOH-sampled plant."""
    Ts = sys_.discrete.Ts
    lin = sys_.linearize()
    iu = lin.input_labels.index("i_ref")
    cy = [lin.output_labels.index(n) for n in ("delta", "delta_rate")]
    n = lin.nstates
    M = scipy.linalg.expm(np.block([[lin.A, lin.B[:, [iu]]], [np.zeros((1, n + 1))]]) * Ts)
    Ad, Bd = M[:n, :n], M[:n, n:]
    Cy = lin.C[cy, :]
    d = sys_.discrete
    import casadi as ca

    z, u = ca.SX.sym("z", 1), ca.SX.sym("u", 3)
    F, G = d.F(z, u, sys_.p0), d.G(z, u, sys_.p0)
    jac = ca.Function(
        "j", [z, u], [ca.jacobian(F, z), ca.jacobian(F, u), ca.jacobian(G, z), ca.jacobian(G, u)]
    )
    Fz, Fu, Gz, Gu = (np.array(m) for m in jac([0.0], [0.0, 0.0, 0.0]))
    A = np.block([[Ad + Bd @ Gu[:, 1:] @ Cy, Bd @ Gz], [Fu[:, 1:] @ Cy, Fz]])
    B = np.vstack([Bd @ Gu[:, :1], Fu[:, :1]])
    C = np.hstack([Cy[:1], np.zeros((1, 1))])
    return control.ss(A, B, C, 0, Ts)


def test_steer_by_wire_angle_loop_meets_bandwidth_and_damping():
    sys_ = eps("angle")
    cl = _closed_loop(sys_)
    Ts = sys_.discrete.Ts
    w = np.linspace(0.1, 2 * math.pi * 20, 4000)
    mag = np.abs(cl(np.exp(1j * w * Ts)))
    assert mag[0] == pytest.approx(1.0, abs=1e-3)  # integral action: no steady-state error
    bw = w[np.argmax(mag < 1 / math.sqrt(2))] / (2 * math.pi)
    assert bw >= 3.0  # spec: bandwidth >= 3 Hz
    # poles that delta_ref -> delta sees (the disconnected hand wheel's do not show)
    s = np.log(seen_poles(cl.A, cl.B, cl.C).astype(complex)) / Ts
    slow = s[np.abs(s) < 2 * math.pi * 50]
    assert len(slow) == 3
    assert np.all(-slow.real / np.abs(slow) >= 0.7)  # spec: damping >= 0.7


def seen_poles(A, B, C):
    """Eigenvalues of A that the input-output map B -> C sees (modal residues)."""
    lam, V = np.linalg.eig(A)
    residue = np.abs((C @ V).ravel() * (np.linalg.inv(V) @ B).ravel())
    return lam[residue > 1e-9 * residue.max()]


def test_angle_gains_place_the_polynomial_on_the_component_model():
    """Continuous I-PD on the flattened component model (ideal current loop): the
    rack-side reduction behind angle_gains must give exactly the designed poles."""
    plant = eps_plant(steer_by_wire=True).with_parameters(motor_tau_i=1e-8)
    pv = {p.name: p.value for p in plant.parameters}
    kp, ki, kd = angle_gains(pv, 6.0, 0.8)
    lin = plant.linearize()
    Bi = lin.B[:, [lin.input_labels.index("i_ref")]]
    Cd = lin.C[[lin.output_labels.index("delta")], :]
    Cr = lin.C[[lin.output_labels.index("delta_rate")], :]
    A = np.block([[lin.A - Bi @ (kp * Cd + kd * Cr), ki * Bi], [-Cd, np.zeros((1, 1))]])
    B = np.vstack([np.zeros((lin.nstates, 1)), [[1.0]]])
    C = np.hstack([Cd, np.zeros((1, 1))])
    poles = seen_poles(A, B, C)
    slow = np.sort_complex(poles[np.abs(poles) < 1e4])
    wn = 2 * math.pi * 6.0
    want = np.sort_complex(np.roots(np.polymul([1, wn], [1, 1.6 * wn, wn**2])))
    np.testing.assert_allclose(slow, want, rtol=1e-4)


def test_angle_step_response():
    res = simulate(
        eps("angle"),
        2.0,
        dt=1e-3,
        inputs={"delta_ref": lambda t: 0.01 * (t >= 0.1), "F_yf": 1500.0},
    )
    d = res["delta"]
    assert np.max(d) <= 0.01 * 1.05  # overshoot below 5 %
    assert d[-1] == pytest.approx(0.01, abs=1e-5)  # the aligning load is rejected


@pytest.mark.slow
def test_lane_keeping_converges_and_follows_a_curve():
    sys_ = load("eps_lane_keeping")
    curve = (np.array([0.0, 5.0, 5.001, 12.0]), np.array([0.0, 0.0, 1 / 250, 1 / 250]))
    res = simulate(sys_, 12.0, dt=1e-3, inputs={"kappa": curve})  # starts 0.5 m off centre
    k5 = int(5.0 / 1e-3)
    assert abs(res["lateral_offset"][k5]) < 1e-2
    assert abs(res["lateral_offset"][-1]) < 2e-2
    v = sys_.parameter("v").value
    assert res["yaw_rate"][-1] == pytest.approx(v / 250.0, rel=1e-2)
    assert res["F_yf"][-1] > 500.0  # the tyre force loads the rack in the curve
    assert np.max(np.abs(res["i_ref"])) <= 80.0
    # the yaw stabiliser acts while entering the curve and vanishes in steady cornering
    assert np.max(np.abs(res["delta_yaw"][k5:])) > 1e-4
    assert abs(res["delta_yaw"][-1]) < 1e-5


@pytest.mark.slow
def test_yaw_stabilisation_reduces_the_lane_offset_entering_a_curve():
    """Pacejka tyres, 20 m/s into a 100 m curve (4 m/s^2): with the additional steering
    angle the car leaves the lane centre less than with lane keeping alone."""
    sys_ = eps_lane_keeping(tyre="pacejka")
    curve = (np.array([0.0, 1.0, 1.001, 6.0]), np.array([0.0, 0.0, 0.01, 0.01]))
    peak = {}
    for k_yaw in (0.0, 0.05):
        res = simulate(
            sys_, 6.0, dt=1e-3, inputs={"kappa": curve}, params={"k_yaw": k_yaw}, x0={"y": 0.0}
        )
        peak[k_yaw] = np.max(np.abs(res["lateral_offset"]))
    assert peak[0.05] < 0.85 * peak[0.0]


def test_unknown_mode():
    with pytest.raises(UnknownEPSMode, match="'park'.*assist, driver_torque, angle"):
        eps("park")
