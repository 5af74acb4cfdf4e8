"""RobotArm as a plant System: structure, parameters, energy, catalog and CLI."""

from __future__ import annotations

import numpy as np
import pytest

from mbd.catalog import CATALOG, load
from mbd.cli import main
from mbd.models.robots import puma560, scara
from mbd.simulation import simulate
from mbd.system import System


def test_plant_signals_units_and_parameters(scara_arm):
    sys_ = scara_arm.plant()
    assert [s.name for s in sys_.states] == ["q1", "q2", "q3", "q4", "qd1", "qd2", "qd3", "qd4"]
    assert [s.unit for s in sys_.states] == [
        "rad",
        "rad",
        "m",
        "rad",
        "rad/s",
        "rad/s",
        "m/s",
        "rad/s",
    ]
    assert [(s.name, s.unit) for s in sys_.inputs] == [
        ("tau1", "N m"), ("tau2", "N m"), ("tau3", "N"), ("tau4", "N m")
    ]  # fmt: skip
    assert sys_.output_names == tuple(s.name for s in sys_.states)
    payload = sys_.parameter("payload")
    assert payload.uncertain and payload.min == 0 and payload.max == 5.5
    assert sys_.parameter("B_q1").value == scara_arm.links[0].B
    assert sys_.parameter("Tc_minus_q3").value == scara_arm.links[2].Tc[1]


def test_plant_dynamics_equal_the_arm(puma):
    sys_ = puma.plant()
    rng = np.random.default_rng(41)
    q, qd, tau = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-20, 20, 6)
    xdot = np.array(sys_.f(np.r_[q, qd], tau, sys_.p0)).ravel()
    np.testing.assert_allclose(xdot[:6], qd)
    np.testing.assert_allclose(xdot[6:], puma.forward_dynamics(q, qd, tau), atol=1e-9)
    np.testing.assert_allclose(np.array(sys_.g(np.r_[q, qd], tau, sys_.p0)).ravel(), np.r_[q, qd])


def test_friction_parameters_act_like_the_arm_data():
    rigid = puma560(friction=False)
    sys_ = rigid.plant()
    assert sys_.parameter("B_q2").value == 0.0
    ref = puma560()
    values = {f"B_q{i + 1}": link.B for i, link in enumerate(ref.links)}
    values |= {f"Tc_plus_q{i + 1}": link.Tc[0] for i, link in enumerate(ref.links)}
    values |= {f"Tc_minus_q{i + 1}": link.Tc[1] for i, link in enumerate(ref.links)}
    p = sys_.parameter_vector(values)
    q, qd, tau = np.full(6, 0.3), np.array([0.5, -0.4, 0.3, -0.2, 0.1, -0.6]), np.ones(6)
    xdot = np.array(sys_.f(np.r_[q, qd], tau, p)).ravel()
    np.testing.assert_allclose(xdot[6:], ref.forward_dynamics(q, qd, tau), atol=1e-9)


def test_payload_static_load_is_j_transpose_f(puma):
    """Holding a payload m at the tool point costs J^T (0, 0, m g, 0, 0, 0) more torque."""
    sys_ = puma.plant()
    m = 2.0
    q = np.array([0.3, 0.7, -2.4, 0.5, 0.8, -0.3])
    F = np.array([0, 0, m * 9.81, 0, 0, 0])
    tau = puma.gravity(q) + puma.jacobian(q).T @ F
    xdot = np.array(sys_.f(np.r_[q, np.zeros(6)], tau, sys_.parameter_vector({"payload": m})))
    np.testing.assert_allclose(xdot.ravel()[6:], 0.0, atol=1e-9)


@pytest.mark.parametrize("make", [puma560, scara], ids=["puma560", "scara"])
def test_energy_conserved_in_frictionless_free_motion(make):
    """E = 1/2 q'^T H q' + P stays constant up to RK4's O(dt^4) error."""
    arm = make(friction=False)
    sys_ = arm.plant()
    potential = arm.lagrange.functions()["potential"]
    x0 = np.r_[np.linspace(0.2, -0.3, arm.n) * (1 if arm.n == 6 else [1, 1, -0.3, 1]),
               np.linspace(1.0, -0.8, arm.n)]  # fmt: skip

    def energy(x):
        q, qd = x[: arm.n], x[arm.n :]
        return 0.5 * qd @ arm.mass_matrix(q) @ qd + float(potential(q))

    drifts = []
    for dt in (4e-3, 2e-3):
        res = simulate(sys_, 0.4, dt=dt, x0=x0)
        x = np.array([res[s.name] for s in sys_.states]).T
        E = np.array([energy(xi) for xi in x[:: max(1, len(x) // 20)]])
        drifts.append(np.abs(E - E[0]).max())
    E0 = abs(energy(x0)) + 1.0
    assert drifts[1] < 1e-6 * E0
    # fourth order: halving dt divides the error by ~16, unless it is rounding already
    assert drifts[0] < 1e-12 * E0 or drifts[0] / drifts[1] > 8


def test_catalog_and_cli_list_and_print_the_equations(capsys):
    for name in ("puma560", "stanford", "scara"):
        assert name in CATALOG
    sys_ = load("scara")
    assert isinstance(sys_, System) and sys_.name == "scara"
    assert main(["info", "scara", "--equations"]) == 0
    out = capsys.readouterr().out
    assert "Christoffel D_ijk:" in out and "D_11 = " in out and "gravity D_i:" in out
    assert main(["models"]) == 0
    assert "stanford" in capsys.readouterr().out


def test_plant_serialises_and_keeps_behaviour(scara_arm):
    sys_ = scara_arm.plant()
    back = System.from_json(sys_.to_json())
    assert back.hash == sys_.hash
    x, u = np.r_[0.1, 0.2, -0.1, 0.3, 0.5, -0.5, 0.1, 0.2], np.array([1.0, -1.0, 5.0, 0.1])
    np.testing.assert_allclose(np.array(back.f(x, u, back.p0)), np.array(sys_.f(x, u, sys_.p0)))
