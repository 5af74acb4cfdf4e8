"""The steer-by-wire guided bus: tracking, robust Gamma-stability, sampled loop, SIL."""

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sl

from mbd.analysis.box import ParameterBox
from mbd.analysis.gamma import analyse
from mbd.analysis.polynomial import from_system
from mbd.analysis.regions import gamma_region
from mbd.models.vehicles.bus import MASS_RANGE, SPEED_RANGE, ackermann_bus_matrices
from mbd.models.vehicles.bus_steering import (
    DELTA_MAX,
    I_MAX,
    LANE_WIDTH,
    TRACKING_BOUND,
    ackermann_bus_eps,
    ackermann_bus_eps_closed_loop,
)
from mbd.simulation import simulate


@pytest.fixture(scope="module")
def bus():
    return ackermann_bus_eps()


@pytest.fixture(scope="module")
def loop():
    return ackermann_bus_eps_closed_loop()


def _grid(n_m=8, n_v=25):
    return [(m, v) for m in np.linspace(*MASS_RANGE, n_m) for v in np.linspace(*SPEED_RANGE, n_v)]


def test_interface_limits_safe_values_and_metadata(bus):
    assert (bus.parameter("m").min, bus.parameter("m").max) == MASS_RANGE
    assert (bus.parameter("v").min, bus.parameter("v").max) == SPEED_RANGE
    assert [p.name for p in bus.parameters if p.uncertain] == ["m", "v"]
    outs = {s.name: s for s in bus.discrete.outputs}
    assert (outs["i_ref"].min, outs["i_ref"].max, outs["i_ref"].safe) == (-I_MAX, I_MAX, 0.0)
    assert (outs["delta_ref"].min, outs["delta_ref"].max) == (-DELTA_MAX, DELTA_MAX)
    assert sorted(s.name for s in bus.inputs) == ["kappa", "y_ref"]
    stim = bus.metadata["stimuli"]
    assert set(stim) == {"kappa", "y_ref"}
    assert max(stim["y_ref"]["value"]) == pytest.approx(LANE_WIDTH)
    assert max(stim["kappa"]["value"]) == pytest.approx(1 / 60)
    gamma_region(**bus.metadata["gamma_region"])  # valid keywords
    # the IR round-trips through JSON unchanged
    assert type(bus).from_json(bus.to_json()).hash == bus.hash


def test_bus_part_equals_the_benchmark_matrices(loop):
    """With the actuator frozen, the bus rows of the loop are the SLICOT matrices."""
    for m, v in [(9950.0, 1.0), (16000.0, 10.0), (32000.0, 20.0)]:
        A = np.array(loop.linearize(params={"m": m, "v": v}).A)
        Ab = np.asarray(ackermann_bus_matrices(m, v)[0], dtype=float)
        assert np.allclose(A[:2, :2], Ab[:2, :2], rtol=1e-12)
        assert A[0, 0] == pytest.approx(-668.0 / (m / 1000 * v), rel=1e-12)
        # SLICOT prints c_r l_r - c_f l_f = 180.44 kN m/rad rounded to 180.4
        assert A[0, 1] == pytest.approx(-1 + 180.44 / (m / 1000 * v**2), rel=1e-12)


def test_controller_is_the_euler_emulation_of_the_continuous_design(bus, loop):
    """``(F(z, w) - z)/Ts`` of the sampled controller equals the design's ``z'``."""
    rng = np.random.default_rng(1)
    c, d, Ts = loop.continuous, bus.discrete, bus.discrete.Ts
    p = bus.p0
    nx = len(bus.continuous.states)
    for _ in range(20):
        x = rng.normal(scale=[0.01, 0.01, 0.3, 0.01, 5, 2e-5, 2e-4, 0.1, 2e-3, 5e-7])
        kappa, y_ref = rng.normal(scale=[1e-3, 0.5])
        yc = np.asarray(bus.continuous.g(x[:nx], [kappa, 0.0], p)).ravel()
        by = dict(zip(bus.continuous.output_names, yc)) | {"kappa": kappa, "y_ref": y_ref}
        w = [by[n] for n in d.input_names]
        z = x[nx:]
        assert abs(float(d.G(z, w, p)[0])) < I_MAX  # the linear range (no anti-windup)
        zdot_sampled = (np.asarray(d.F(z, w, p)).ravel() - z) / Ts
        zdot_design = np.asarray(c.f(x, [kappa, y_ref], p)).ravel()[nx:]
        assert np.allclose(zdot_sampled, zdot_design, rtol=1e-9, atol=1e-12)


def test_closed_loop_polynomial_equals_the_loop_eigenvalues(loop):
    poly = from_system(loop, ["m", "v"])
    for m, v in [(9950.0, 1.0), (20000.0, 7.5), (32000.0, 20.0)]:
        coeffs = poly.coefficients(np.array([[m, v]]))[0]
        roots = np.sort_complex(np.roots(coeffs[::-1]))
        eig = np.sort_complex(np.linalg.eigvals(loop.linearize(params={"m": m, "v": v}).A))
        assert np.allclose(roots, eig, rtol=1e-6, atol=1e-6)


@pytest.mark.slow
def test_gamma_stable_over_the_whole_mass_speed_box(loop):
    poly = from_system(loop, ["m", "v"])
    box = ParameterBox.from_ranges({"m": MASS_RANGE, "v": SPEED_RANGE})
    region = gamma_region(**loop.metadata["gamma_region"])
    result = analyse(poly, region, box, grid=41)
    assert result.stable
    # independent checks on a dense grid: numpy roots of the polynomial, and the
    # eigenvalues of the linearised loop (which does not go through the polynomial)
    sigma, zeta = loop.metadata["gamma_region"]["sigma"], loop.metadata["gamma_region"]["zeta"]
    grid = _grid()
    coeffs = poly.coefficients(np.array(grid))
    for (m, v), c in zip(grid, coeffs):
        for ev in (np.roots(c[::-1]), np.linalg.eigvals(loop.linearize(params={"m": m, "v": v}).A)):
            assert ev.real.max() < -sigma, (m, v)
            assert (-ev.real / np.abs(ev)).min() > zeta, (m, v)


def _sampled_loop_matrix(system, m, v):
    """The linearised sampled loop: exact ZOH plant, the controller's own F and G."""
    p = system.parameter_vector({"m": m, "v": v})
    c, d = system.continuous, system.discrete
    nx, nz = len(c.states), len(d.states)
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", len(c.inputs))
    z, w = ca.SX.sym("z", nz), ca.SX.sym("w", len(d.inputs))
    f, g, F, G = c.f(x, u, p), c.g(x, u, p), d.F(z, w, p), d.G(z, w, p)
    jac = ca.Function(
        "sampled_loop",
        [x, u, z, w],
        [ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(g, x), ca.jacobian(g, u)]
        + [ca.jacobian(F, z), ca.jacobian(F, w), ca.jacobian(G, z), ca.jacobian(G, w)],
    )
    A, B, C, D, Fz, Fw, Gz, Gw = (np.array(j) for j in jac(0, 0, 0, 0))
    assert not D.any()  # no feed-through from the current command: no algebraic loop
    M = sl.expm(np.block([[A, B], [np.zeros((B.shape[1], nx + B.shape[1]))]]) * d.Ts)
    Ad, Bd = M[:nx, :nx], M[:nx, nx:]
    W = np.array([C[c.output_names.index(n)] if n in c.output_names else 0 * C[0]
                  for n in d.input_names])  # fmt: skip
    U = np.array([[float(n == o) for o in d.output_names] for n in c.input_names])
    return np.block([[Ad + Bd @ U @ Gw @ W, Bd @ U @ Gz], [Fw @ W, Fz]])


def test_sampled_loop_is_stable_and_as_fast_as_the_design(bus, loop):
    """The 10 ms sampled loop keeps the continuous design's slowest decay rate (within 5 %)."""
    for m, v in _grid(4, 8):
        rho = np.abs(np.linalg.eigvals(_sampled_loop_matrix(bus, m, v))).max()
        ev = np.linalg.eigvals(loop.linearize(params={"m": m, "v": v}).A)
        assert rho < 1.0
        assert np.log(rho) / bus.discrete.Ts == pytest.approx(ev.real.max(), rel=0.05)


@pytest.mark.slow
def test_tracks_the_lane_change_and_the_curve(bus):
    res = simulate(bus, 30.0)
    err = res["y_s"] - res["y_ref"]
    assert np.max(np.abs(err)) < TRACKING_BOUND
    assert abs(err[-1]) < 1e-3  # back on the wire after the curve
    assert np.max(np.abs(res["i_ref"])) < I_MAX  # no saturation needed
    assert np.max(np.abs(res["y_cg"])) == pytest.approx(LANE_WIDTH, rel=0.15)
    # every signal that crosses the bus has a range, and the run stays inside it
    for sig in bus.discrete.inputs + bus.discrete.outputs:
        assert sig.min is not None and sig.max is not None, sig.name
        assert sig.min <= res[sig.name].min() and res[sig.name].max() <= sig.max, sig.name


@pytest.mark.slow
def test_heavy_bus_tracks_within_the_bound(bus):
    """The heaviest bus (worst lane-change lag); 2 ms steps (the 1 ms current loop
    stays well inside RK4's stability region)."""
    res = simulate(bus, 30.0, params={"m": MASS_RANGE[1]}, dt=2e-3)
    err = res["y_s"] - res["y_ref"]
    assert np.max(np.abs(err)) < TRACKING_BOUND


@pytest.mark.slow
def test_sil_passes(bus, tmp_path):
    from mbd.sil.runner import run_sil
    from mbd.sil.scenario import Scenario

    res = run_sil(bus, Scenario(duration=10), workdir=tmp_path, engine="c")
    assert res.passed, [v.name for v in res.failures()]


def test_angle_servo_has_the_designed_poles(bus):
    """The actuator component under the sampled law's gains, with the front tyre's
    aligning load at standstill (``F_yf = c_f delta``) and a near-ideal current loop,
    has the poles ``(s + w)(s^2 + 2 zeta w s + w^2)`` the EPS design rule places."""
    from mbd.models.flatten import flatten
    from mbd.models.vehicles.bus import BUS_DATA
    from mbd.models.vehicles.bus_steering import BusSteerByWireActuator
    from mbd.models.vehicles.eps import angle_gains

    act = flatten(BusSteerByWireActuator(), "actuator").with_parameters(motor_tau_i=1e-7)
    pv = dict(zip(act.parameter_names, act.p0))
    f_n, zeta = bus.parameter("f_n").value, bus.parameter("zeta_n").value
    stiff = pv["linkage_t_trail"] * BUS_DATA["c_f"] / pv["linkage_l_arm"] ** 2
    kp, ki, kd = angle_gains({**pv, "tyre_centring_c": pv["tyre_centring_c"] + stiff}, f_n, zeta)
    # the sampled controller uses exactly these gains
    d, p = bus.discrete, bus.p0
    names = d.input_names
    unit = {n: np.eye(len(names))[names.index(n)] for n in names}
    assert float(d.G([0, 0, 1e-4], np.zeros(len(names)), p)[0]) == pytest.approx(ki * 1e-4)
    assert float(d.G([0, 0, 0], 1e-3 * unit["delta"], p)[0]) == pytest.approx(-kp * 1e-3)
    assert float(d.G([0, 0, 0], 1e-3 * unit["delta_rate"], p)[0]) == pytest.approx(-kd * 1e-3)
    # closed servo loop on the component's own equations
    c = act.continuous
    x, z = ca.SX.sym("x", len(c.states)), ca.SX.sym("z")
    probe = c.g(x, ca.DM.zeros(len(c.inputs)), act.p0)
    delta = probe[c.output_names.index("delta")]
    rate = probe[c.output_names.index("delta_rate")]
    u = {"i_ref": ki * z - kp * delta - kd * rate, "F_yf": BUS_DATA["c_f"] * delta}
    xdot = ca.vertcat(c.f(x, ca.vertcat(*[u[n] for n in c.input_names]), act.p0), -delta)
    xz = ca.vertcat(x, z)
    A = np.array(ca.Function("servo", [xz], [ca.jacobian(xdot, xz)])(0))
    ev = np.linalg.eigvals(A)
    slow = np.sort_complex(ev[np.abs(ev) < 1e4])
    w = 2 * np.pi * f_n
    want = np.sort_complex(
        np.array(
            [
                -w,
                -zeta * w + 1j * w * np.sqrt(1 - zeta**2),
                -zeta * w - 1j * w * np.sqrt(1 - zeta**2),
            ]
        )
    )
    assert np.allclose(slow, want, rtol=1e-4)
