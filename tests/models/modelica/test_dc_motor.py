"""mbd's DC motor (mbd/models/dc_motor.py) written with MSL 4.1.0 components
(mbd/models/modelica/DCMotorDrive.mo) and imported: the same System up to names and state
coordinates, and the same simulation to 1e-10.

State selection may pick other coordinates (MSL's Damper prefers its relative angle and
speed as states, a linear image of the load's), so the Systems are compared where that
does not matter: their parameters by name, their inputs and outputs, the transfer
function of their linearisation, and the outputs of a simulation, which RK4 computes
identically in linearly related coordinates up to rounding.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mbd.models.modelica
from mbd.models.dc_motor import dc_motor
from mbd.models.modelica import import_class
from mbd.simulation import simulate

MO = Path(mbd.models.modelica.__file__).with_name("DCMotorDrive.mo")


@pytest.fixture(scope="module")
def systems(msl_path):
    # variables=[]: no variables recorded beyond the interface, as in mbd's dc_motor
    imported = import_class(f"{MO}:DCMotorDrive.Drive", modelica_path=[msl_path], variables=[])
    return dc_motor(), imported


@pytest.mark.slow
def test_same_system_up_to_names(systems):
    mbd_sys, mo_sys = systems
    assert len(mo_sys.states) == len(mbd_sys.states) == 3
    assert [s.name for s in mo_sys.inputs] == [s.name for s in mbd_sys.inputs] == ["u"]
    assert list(mo_sys.output_names) == list(mbd_sys.output_names) == ["phi", "w", "i"]
    mo_params = {p.name: p for p in mo_sys.parameters}
    for p in mbd_sys.parameters:  # same names (the MSL adds thermal ones), same values
        assert mo_params[p.name].value == p.value, p.name
    # the same input-output dynamics: linearisations with equal transfer functions,
    # compared through their Markov parameters C A^k B and D
    for x_load in (0.0, 0.3):
        A1, B1, C1, D1 = mbd_sys.linear_matrices(x0=[0.5, 0.0, x_load], u0=[12.0])
        x0 = _coordinates(mo_sys, phi=0.0, w=x_load, i=0.5)
        A2, B2, C2, D2 = mo_sys.linear_matrices(x0=x0, u0=[12.0])
        np.testing.assert_allclose(D1, D2, atol=1e-14)
        for k in range(6):
            m1 = C1 @ np.linalg.matrix_power(A1, k) @ B1
            m2 = C2 @ np.linalg.matrix_power(A2, k) @ B2
            np.testing.assert_allclose(m2, m1, rtol=1e-9, atol=1e-12 * np.abs(m1).max())


def _coordinates(system, phi, w, i):
    """The Modelica import's state vector for a load angle, load speed and current."""
    ratio = system.parameter("gear_ratio").value
    values = {"motor_inductor_i": i, "motor_bearing_phi_rel": ratio * phi,
              "motor_bearing_w_rel": ratio * w, "load_phi": phi, "load_w": w}  # fmt: skip
    return [values[s.name] for s in system.states]


@pytest.mark.slow
def test_same_simulation_to_1e_10(systems):
    mbd_sys, mo_sys = systems
    u = {"u": lambda t: 12.0 * np.sin(20 * t) + 6.0}
    a = simulate(mbd_sys, 0.5, dt=1e-3, inputs=u)
    b = simulate(mo_sys, 0.5, dt=1e-3, inputs=u)
    for name in ("phi", "w", "i"):
        scale = max(1.0, np.abs(a[name]).max())
        np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-10 * scale)
    assert np.abs(a["w"]).max() > 1.0  # the motor really turned


@pytest.mark.slow
def test_msl_drive_under_mbds_speed_pi_equals_dc_motor_speed_pi(msl_path, monkeypatch):
    from mbd.models.dc_motor import dc_motor_speed_pi
    from mbd.models.modelica.msl_drive import msl_dc_motor_speed_pi

    monkeypatch.setenv("MODELICAPATH", str(msl_path))
    mbd_loop, msl_loop = dc_motor_speed_pi(), msl_dc_motor_speed_pi()
    assert msl_loop.discrete.Ts == mbd_loop.discrete.Ts == 1e-3
    ref = {"w_ref": lambda t: 20.0 if t < 0.25 else -30.0}  # a step into the voltage limit
    a = simulate(mbd_loop, 0.5, inputs=ref)
    b = simulate(msl_loop, 0.5, inputs=ref)
    for name in ("w", "i"):
        scale = max(1.0, np.abs(a[name]).max())
        np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-10 * scale)
    assert np.abs(a["pi_u"]).max() == 24.0  # the limit was reached: anti-windup exercised


def test_msl_drive_without_the_msl_says_so(tmp_path, monkeypatch):
    from mbd.models.modelica import ClassNotFound
    from mbd.models.modelica.msl_drive import msl_dc_motor_speed_pi

    monkeypatch.setenv("MODELICAPATH", str(tmp_path))
    with pytest.raises(ClassNotFound, match="needs the MSL 4.1.0: no package 'Modelica'"):
        msl_dc_motor_speed_pi()
