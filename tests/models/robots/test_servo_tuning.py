"""Servo tuning: a tuned joint's closed-loop step meets the spec the tuner was given."""

import control
import numpy as np
import pytest

from mbd.models.robots.servo import DCDrive, servo_loop
from mbd.models.robots.servo_tuning import (
    OVERSHOOT_TOLERANCE,
    ServoSpec,
    TuningError,
    tune_cascade,
)
from mbd.simulation import simulate

DRIVE = DCDrive()
J_LOAD = 1.0
NO_COULOMB = {"F_c_j": 0.0, "F_s_j": 0.0}  # the linear design leaves Coulomb to the integrators
STEP = 0.01  # small enough to stay clear of the current and voltage limits


def step_metrics(t, y, final):
    """Overshoot (fraction) and 2 % settling time of a sampled step response."""
    overshoot = max(0.0, (np.max(y) - final) / final)
    outside = np.flatnonzero(np.abs(y - final) > 0.02 * abs(final))
    settling = t[outside[-1] + 1] if outside.size else 0.0
    return overshoot, settling


@pytest.mark.parametrize(
    "spec, Ts",
    [
        (ServoSpec(bandwidth=20.0, overshoot=0.05, settling_time=0.3), None),
        (ServoSpec(bandwidth=20.0, overshoot=0.05, settling_time=0.3), 1e-3),
        (ServoSpec(bandwidth=12.0, overshoot=0.0), 1e-3),
        (ServoSpec(bandwidth=30.0, overshoot=0.15), 5e-4),
    ],
)
def test_simulated_step_of_the_tuned_ir_loop_meets_the_spec(spec, Ts):
    design = tune_cascade(DRIVE, J_LOAD, spec, Ts=Ts, joint="q1")
    loop = servo_loop(DRIVE, J_LOAD, design.gains, Ts=Ts)
    dt = 1e-4 if Ts is None else Ts
    res = simulate(loop, 0.8, dt=dt, inputs={"q_ref": STEP}, params=NO_COULOMB)
    overshoot, settling = step_metrics(res.t, res["q"], STEP)
    assert overshoot <= spec.overshoot + OVERSHOOT_TOLERANCE
    if spec.settling_time is not None:
        assert settling <= spec.settling_time
    # the simulation of the nonlinear IR agrees with the tuner's python-control model
    assert overshoot == pytest.approx(design.metrics["overshoot"], abs=2e-3)
    assert settling == pytest.approx(design.metrics["settling_time"], abs=2 * dt + 0.01)
    assert design.metrics["bandwidth"] >= spec.bandwidth
    assert design.metrics["phase_margin_deg"] > 20 and design.metrics["gain_margin"] > 2


@pytest.mark.parametrize("Ts", [None, 1e-3])
def test_step_metrics_agree_with_python_control_step_info(Ts):
    design = tune_cascade(DRIVE, J_LOAD, ServoSpec(bandwidth=20.0, overshoot=0.1), Ts=Ts)
    fine = np.linspace(0, 1.5, 150001) if Ts is None else None  # python-control's default
    info = control.step_info(design.closed_loop, timepts=fine)  # grid is coarse in continuous
    assert design.metrics["overshoot"] == pytest.approx(info["Overshoot"] / 100, abs=1e-4)
    assert design.metrics["settling_time"] == pytest.approx(info["SettlingTime"], rel=0.02)
    assert design.metrics["rise_time"] == pytest.approx(info["RiseTime"], rel=0.02)


def test_bandwidth_of_the_linearised_ir_loop_meets_the_spec():
    spec = ServoSpec(bandwidth=25.0, overshoot=0.05)
    design = tune_cascade(DRIVE, J_LOAD, spec)
    lin = servo_loop(DRIVE, J_LOAD, design.gains).linearize(params=NO_COULOMB)
    # the smoothed Coulomb term is gone with F_c = F_s = 0, so this is the design's plant
    G = control.ss2tf(lin[lin.output_labels.index("q_meas"), lin.input_labels.index("q_ref")])
    bw = control.bandwidth(G)
    assert bw >= spec.bandwidth
    assert bw == pytest.approx(design.metrics["bandwidth"], rel=1e-6)


def test_ideal_current_loop_places_the_prototype_poles():
    """With a very fast current loop the outer poles are the prototype's."""
    spec = ServoSpec(bandwidth=20.0, overshoot=0.05, separation=400.0)
    d = tune_cascade(DRIVE, J_LOAD, spec)
    w, z = d.metrics["omega"], d.metrics["zeta"]
    want = np.roots(np.polymul([1, w], [1, 2 * z * w, w**2]))
    poles = control.poles(d.closed_loop)
    slow = poles[np.argsort(np.abs(poles))][:3]
    for p in want:
        assert np.min(np.abs(slow - p)) < 0.01 * w


def test_overshoot_allowance_is_used_and_respected():
    tight = tune_cascade(DRIVE, J_LOAD, ServoSpec(bandwidth=20.0, overshoot=0.0))
    loose = tune_cascade(DRIVE, J_LOAD, ServoSpec(bandwidth=20.0, overshoot=0.10))
    assert tight.metrics["zeta"] == 1.0
    assert loose.metrics["zeta"] < 0.7
    assert 0.02 < loose.metrics["overshoot"] <= 0.10


def test_unreachable_specs_raise_naming_the_joint():
    with pytest.raises(TuningError, match=r"joint 'q2'.*Ts = 0.01"):
        tune_cascade(DRIVE, J_LOAD, ServoSpec(bandwidth=20.0), Ts=1e-2, joint="q2")
    with pytest.raises(TuningError, match=r"joint 'q3'.*damping"):
        tune_cascade(DCDrive(F_v=500.0), J_LOAD, ServoSpec(bandwidth=5.0), joint="q3")
