"""Closed loops on the arms with stiction: ``scara_stiction_pick_place`` and
``puma560_stiction_computed_torque`` (computed torque, 1 ms) in MIL with events and in SIL.

References: the MSL ``BearingFriction`` semantics (Otter, Elmqvist and Mattsson, CACSD
1999; docs/THEORY.md §8.4): a stuck joint has zero speed and needs a friction torque
within its static limits ``[|G| Ts_minus, |G| Ts_plus]``, a sliding one carries
``|G| (B |G| q' + Tc(mode))``; the work-energy theorem: the drives' work equals the
change of kinetic and potential energy plus the work done against friction (the drive
torque is held between samples, so its work over a step is ``tau_k . (q_(k+1) - q_k)``
exactly; on the SCARA, whose joint axes are vertical, gravity acts on the quill alone,
with a constant force, so ``dV = G_3 dq_3``).
"""

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import load
from mbd.models.robots.library import puma560, scara
from mbd.models.robots.newton_euler import Payload
from mbd.sil.runner import run_sil
from mbd.sil.scenario import Scenario
from mbd.simulation import simulate

pytestmark = pytest.mark.slow

CELLS = {
    "scara_stiction_pick_place": (scara, 0.5),
    "puma560_stiction_computed_torque": (puma560, 0.3),
}


@pytest.fixture(scope="module")
def runs():
    """Each cell and its MIL run (1e-4 s output grid) over the first part of its plan."""
    out = {}
    for name, (make, stop) in CELLS.items():
        model = load(name)
        out[name] = model, make(), simulate(model, stop, dt=1e-4)
    return out


def _columns(res, fmt, n):
    return np.array([res[fmt.format(i + 1)] for i in range(n)]).T


@pytest.mark.parametrize("name", CELLS)
def test_mil_runs_the_cell_with_events(runs, name):
    model, arm, res = runs[name]
    assert model.continuous.has_events and model.discrete.Ts == 1e-3
    assert "event location" in res.meta["method"]
    changes = [ev for ev in res.events if ev.modes_after != ev.modes_before]
    assert changes, "no joint changed between stuck and sliding"
    modes = _columns(res, "mode_q{}", arm.n)
    assert set(np.unique(modes)) <= {-1.0, 0.0, 1.0}
    assert np.any(modes == 0) and np.any(modes != 0)


@pytest.mark.parametrize("name", CELLS)
def test_stuck_joints_rest_within_their_static_limits_and_sliding_ones_carry_coulomb(runs, name):
    model, arm, res = runs[name]
    p = {par.name: par.value for par in model.parameters}
    n = arm.n
    qd, modes = _columns(res, "qd{}", n), _columns(res, "mode_q{}", n)
    friction = _columns(res, "friction_q{}", n)
    for i, (link, k) in enumerate(zip(arm.links, arm.joint_names)):
        gear = abs(link.G)
        stuck, forward, backward = modes[:, i] == 0, modes[:, i] > 0, modes[:, i] < 0
        assert np.max(np.abs(qd[stuck, i]), initial=0.0) <= 1e-9, k
        upper, lower = gear * p[f"Ts_plus_{k}"], gear * p[f"Ts_minus_{k}"]
        slack = 1e-9 * upper
        assert np.all(friction[stuck, i] <= upper + slack), k
        assert np.all(friction[stuck, i] >= lower - slack), k
        for sliding, level in ((forward, p[f"Tc_plus_{k}"]), (backward, p[f"Tc_minus_{k}"])):
            law = gear * (p[f"B_{k}"] * gear * qd[sliding, i] + level)
            np.testing.assert_allclose(friction[sliding, i], law, rtol=1e-12, atol=1e-12)


def test_scara_joints_whose_references_rest_stay_stuck_to_1e_9(runs):
    model, arm, res = runs["scara_stiction_pick_place"]
    stimuli = model.metadata.stimuli
    for j in (1, 2, 4):  # their references start moving at 1.368 s, after the window
        ref = stimuli[f"q{j}_ref"]
        window = np.asarray(ref.t) <= res.t[-1]
        assert np.ptp(np.asarray(ref.value)[window]) == 0.0
        assert np.max(np.abs(res[f"qd{j}"])) <= 1e-9
        assert np.max(np.abs(res[f"q{j}"] - res[f"q{j}"][0])) <= 1e-9
        assert np.all(res[f"mode_q{j}"] == 0)
    assert np.ptp(res["q3"]) > 0.05  # while the quill goes down the first 0.1 m


def test_scara_cell_work_energy_balance(runs):
    model, arm, res = runs["scara_stiction_pick_place"]
    n, payload = arm.n, model.parameter("payload").value
    q, qd = _columns(res, "q{}", n), _columns(res, "qd{}", n)
    tau, friction = _columns(res, "tau{}", n), _columns(res, "friction_q{}", n)
    qs, zero = ca.SX.sym("q", n), ca.SX.zeros(n)
    load_ = Payload(payload, arm.tool[:3, 3])
    H = ca.Function("H", [qs], [arm.symbolic_mass_matrix(qs, payload=load_)])
    G = ca.Function(
        "G", [qs], [arm.symbolic_dynamics(qs, zero, zero, payload=load_, friction=False)]
    )
    gravity = np.array([G(x).full().ravel() for x in q])
    assert np.ptp(gravity, axis=0).max() == 0.0 and gravity[0, 2] > 0  # the quill only
    kinetic = np.array([0.5 * v @ H(x).full() @ v for x, v in zip(q, qd)])
    work = float(np.sum(tau[:-1] * np.diff(q, axis=0)))
    power = np.sum(friction * qd, axis=1)
    dissipated = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(res.t)))
    potential = float(gravity[0] @ (q[-1] - q[0]))
    assert abs(work) > 1.0 and dissipated > 0.05
    assert work == pytest.approx(kinetic[-1] - kinetic[0] + potential + dissipated, rel=1e-7)


@pytest.mark.parametrize("name", CELLS)
def test_sil_of_the_controller_against_the_stiction_plant_passes(name, tmp_path):
    model = load(name)
    res = run_sil(model, Scenario(duration=0.1), workdir=tmp_path)
    assert res.passed, [v.name for v in res.failures]
    assert any(ev.modes_after != ev.modes_before for ev in res.mil.events)
    for s in model.discrete.outputs:
        np.testing.assert_allclose(res.sil[s.name], res.mil[s.name], rtol=1e-12, atol=1e-12)
