"""Coulomb friction with stiction, MSL's ``Rotational.Interfaces.PartialFriction``,
against the analytic solution, in MIL, the compiled C event engine and an FMU.

The friction element (:data:`STICK_SLIP`, ``CoulombBearing``) is PartialFriction with a
constant break-away torque ``Fs = 1`` and sliding torque ``Fk = 0.8``, so between its
events the motion has a closed form (Coulomb's law with stiction; e.g. Pfeiffer and
Glocker, *Multibody Dynamics with Unilateral Contacts*, Wiley 1996, ch. 5):

- ``Dwell`` and ``Reversal``: an inertia ``J = 1`` at rest driven by ``F0 sin t``
  against the bearing.  It is stuck until ``|F| > Fs`` (``t1 = asin(Fs/F0)``, forward),
  slides with ``w(t) = F0 (cos t0 - cos t) - d Fk (t - t0)`` (``d`` the direction, ``t0``
  where the phase began) until ``w`` returns to zero, and there sticks if ``|F| <= Fs``
  (``Dwell``, ``F0 = 1.5``: stuck from 3.709 s until ``F = -Fs`` at ``pi + t1``) or, where
  ``F < -Fs`` (``Reversal``, ``F0 = 2``), passes through one stuck instant into backward
  sliding at once (:func:`coulomb_phases` computes the phases from these formulas);
- ``CatchUp``: a light inertia (0.05) at rest dragged by the bearing, used as a clutch,
  up to a free one (1) spinning at 1 rad/s.  The relative velocity rises linearly at
  ``Fk (1/J1 + 1/J2)`` until it is zero at ``t* = 1/16.8 s``; there the clutch locks
  (the torque that keeps it locked is zero) for good, both turning at the common speed
  that the conservation of angular momentum gives, ``1/1.05 rad/s``.  At ``t*`` the
  backward sliding element's ``sa`` exceeds the break-away level while the stuck one's
  does not: a relation evaluated in the configuration of the previous pass of the event
  iteration starts forward sliding there and chatters, so this case fails unless the
  discrete variables change only from a consistent solution of the relations (the
  relation semantics of :mod:`mbd.models.modelica.events`).
"""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from scipy.optimize import brentq

from mbd.codegen.compiled_loop import simulate_compiled
from mbd.codegen.fmu import export_fmu
from mbd.models.modelica import import_class
from mbd.models.modelica.translate import PREVIOUS_PREFIX
from mbd.simulation import simulate

STICK_SLIP = """
package StickSlip "Coulomb friction with stiction under a sinusoidal torque"
  model CoulombBearing "MSL's PartialFriction with constant static and kinetic torques"
    extends Modelica.Mechanics.Rotational.Interfaces.PartialCompliantWithRelativeStates;
    extends Modelica.Mechanics.Rotational.Interfaces.PartialFriction;
    parameter Modelica.Units.SI.Torque tau_static = 1 "Break-away torque";
    parameter Modelica.Units.SI.Torque tau_kinetic = 0.8 "Sliding torque";
  equation
    w_relfric = w_rel;
    a_relfric = a_rel;
    free = false;
    tau0 = tau_kinetic;
    tau0_max = tau_static;
    tau = if locked then sa*unitTorque elseif startForward then tau0
      elseif startBackward then -tau0 elseif pre(mode) == Forward then tau0 else -tau0;
  end CoulombBearing;

  model Dwell "An inertia at rest driven by 1.5 sin(t) against the bearing"
    parameter Modelica.Units.SI.Torque amplitude = 1.5;
    Modelica.Mechanics.Rotational.Components.Inertia inertia(
      J = 1, phi(start = 0, fixed = true), w(start = 0, fixed = true));
    CoulombBearing bearing;
    Modelica.Mechanics.Rotational.Components.Fixed fixed;
    Modelica.Mechanics.Rotational.Sources.Torque torque;
    Modelica.Blocks.Sources.Sine sine(amplitude = amplitude, f = 1/(2*Modelica.Constants.pi));
  equation
    connect(fixed.flange, bearing.flange_a);
    connect(bearing.flange_b, inertia.flange_a);
    connect(sine.y, torque.tau);
    connect(torque.flange, inertia.flange_b);
  end Dwell;

  model Reversal "Dwell under 2 sin(t): the velocity reverses through a stuck instant"
    extends Dwell(amplitude = 2);
  end Reversal;

  model CatchUp "A light inertia dragged up to a spinning one by the bearing as a clutch"
    Modelica.Mechanics.Rotational.Components.Inertia spinning(
      J = 1, phi(start = 0, fixed = true), w(start = 1, fixed = true));
    CoulombBearing clutch;
    Modelica.Mechanics.Rotational.Components.Inertia light(
      J = 0.05, phi(start = 0, fixed = true), w(start = 0, fixed = true));
  equation
    connect(spinning.flange_b, clutch.flange_a);
    connect(clutch.flange_b, light.flange_a);
  end CatchUp;
end StickSlip;
"""
FS, FK = 1.0, 0.8
AMPLITUDES = {"Dwell": 1.5, "Reversal": 2.0}
STOP = 8.0
#: Lock instant and common speed of CatchUp: 1/(Fk (1/1 + 1/0.05)), 1/(1 + 0.05).
T_LOCK, W_COMMON = 1.0 / (FK * 21.0), 1.0 / 1.05
#: The located crossing lands past zero by the relations' hysteresis (translate.HYSTERESIS).
W_AT_REST = 1e-9


def coulomb_phases(f0: float, stop: float) -> list[tuple[float, int]]:
    """The phases ``(start, direction)`` (0 stuck, +-1 sliding) of a unit inertia at rest
    under ``f0 sin t`` with Coulomb friction ``FS``/``FK``, from the closed forms."""
    phases, t, d = [(0.0, 0)], 0.0, 0
    base = math.asin(FS / f0)
    while t < stop:
        if d == 0:  # stuck until |F| rises through FS: base + 2k pi forward, pi + base back
            k = math.floor((t - base) / math.pi) + 1
            t, d = base + k * math.pi, 1 if k % 2 == 0 else -1
        else:
            s, args = t + 1e-6, (f0, t, d)
            while d * _speed(s + 1e-3, *args) > 0:
                s += 1e-3
            t = brentq(_speed, s, s + 1e-3, args=args, xtol=1e-14, rtol=1e-15)
            force = f0 * math.sin(t)
            d = 0 if abs(force) <= FS else int(math.copysign(1, force))
        phases.append((t, d))
    return phases


def _speed(t, f0: float, t0: float, d: int):
    """The speed at ``t`` of a phase sliding in direction ``d`` from rest at ``t0``."""
    return f0 * (np.cos(t0) - np.cos(t)) - d * FK * (t - t0)


def analytic_speed(phases: list[tuple[float, int]], f0: float, t: np.ndarray) -> np.ndarray:
    w = np.zeros_like(t)
    for (t0, d), (t1, _) in zip(phases, phases[1:]):
        inside = (t >= t0) & (t < t1)
        w[inside] = _speed(t[inside], f0, t0, d) if d else 0.0
    return w


@pytest.fixture(scope="module")
def stick_slip(msl_path, tmp_path_factory):
    """``stick_slip(name)``: the imported class, imported once."""
    path = tmp_path_factory.mktemp("modelica") / "StickSlip.mo"
    path.write_text(STICK_SLIP)
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            cache[name] = import_class(f"{path}:StickSlip.{name}", modelica_path=[msl_path])
        return cache[name]

    return get


@pytest.fixture(scope="module")
def stick_slip_fmu(stick_slip, tmp_path_factory):
    """``stick_slip_fmu(name)``: the FMI 2 FMU (Model Exchange and Co-Simulation) of the
    class, exported once."""
    folder = tmp_path_factory.mktemp("fmu")
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            cache[name] = export_fmu(stick_slip(name), folder / f"{name}.fmu", fmi=2)
        return cache[name]

    return get


def _ir(system) -> dict[str, str]:
    return {modelica: ir for ir, modelica in system.metadata["paths"].items()}


def _mode_changes(system, result, element: str) -> list[tuple[float, float]]:
    """``(t, new mode)`` of the friction element ``element`` at each event after the
    initial one that changes it (the initial one takes it from Unknown)."""
    mode = PREVIOUS_PREFIX + _ir(system)[f"{element}.mode"]
    return [(e.t, e.modes_after[mode]) for e in result.events
            if e.kind != "initial" and e.modes_after[mode] != e.modes_before[mode]]  # fmt: skip


def _away_from(instants, t: np.ndarray, margin: float) -> np.ndarray:
    far = np.ones(len(t), dtype=bool)
    for s in instants:
        far &= np.abs(t - s) > margin
    return far


def _check_against_the_phases(system, res, name: str, t_tol: float, w_tol: float) -> None:
    f0, ir = AMPLITUDES[name], _ir(system)
    phases = coulomb_phases(f0, STOP)
    expected = [(t, float(d)) for t, d in phases[1:] if t < STOP]
    got = _mode_changes(system, res, "bearing")
    assert [m for _, m in got] == [m for _, m in expected], (got, expected)
    np.testing.assert_allclose([t for t, _ in got], [t for t, _ in expected], atol=t_tol)
    far = _away_from([t for t, _ in phases], res.t, 0.02)
    w = np.asarray(res[ir["inertia.w"]])
    assert np.max(np.abs(w - analytic_speed(phases, f0, res.t))[far]) < w_tol
    mode = np.asarray(res[ir["bearing.mode"]])
    index = np.searchsorted([t for t, _ in phases], res.t, side="right") - 1
    assert np.array_equal(mode[far], np.array([phases[k][1] for k in index])[far])


def test_the_analytic_phases_are_those_the_model_is_built_for():
    """The reference itself: Dwell sticks for an interval, Reversal only for an instant."""
    dwell, reversal = coulomb_phases(1.5, STOP), coulomb_phases(2.0, STOP)
    assert [d for _, d in dwell[:5]] == [0, 1, 0, -1, 0]
    assert dwell[1][0] == pytest.approx(math.asin(1 / 1.5), abs=1e-15)
    assert dwell[3][0] - dwell[2][0] == pytest.approx(0.1626, abs=1e-4)  # stuck 3.709..3.871 s
    assert [d for _, d in reversal[:4]] == [0, 1, -1, 1]
    assert reversal[2][0] == pytest.approx(4.108428725714739, abs=1e-12)
    assert 2.0 * math.sin(reversal[2][0]) < -FS  # past the break-away torque: no dwell


@pytest.mark.slow
@pytest.mark.parametrize("name", AMPLITUDES)
def test_mil_sticks_slips_and_reverses_as_the_analytic_solution(name, stick_slip):
    system = stick_slip(name)
    res = simulate(system, STOP, dt=0.01, method="dop853", rtol=1e-10, atol=1e-12)
    _check_against_the_phases(system, res, name, t_tol=1e-8, w_tol=1e-7)


@pytest.mark.slow
@pytest.mark.parametrize("name", AMPLITUDES)
def test_the_c_event_engine_sticks_slips_and_reverses_as_mil(name, stick_slip):
    """The compiled engine (RK4 at 1 ms, event location on the step) meets the analytic
    phases and logs the events of MIL: same causes and modes, times to 1e-9 s."""
    system = stick_slip(name)
    compiled = simulate_compiled(system, STOP, dt=1e-3)
    _check_against_the_phases(system, compiled, name, t_tol=1e-8, w_tol=1e-7)
    mil = simulate(system, STOP, dt=1e-3, method="dop853", rtol=1e-10, atol=1e-12)
    assert [(e.kind, e.causes, e.modes_after) for e in compiled.events] == [
        (e.kind, e.causes, e.modes_after) for e in mil.events
    ]
    np.testing.assert_allclose([e.t for e in compiled.events], [e.t for e in mil.events],
                               atol=1e-9)  # fmt: skip


def _catch_up_checks(system, t, spinning, light, changes, w_tol) -> None:
    locked = t > T_LOCK + 1e-3
    sliding = t < T_LOCK - 1e-3
    assert spinning[sliding] == pytest.approx(1.0 - FK * t[sliding], abs=w_tol)
    assert light[sliding] == pytest.approx(FK / 0.05 * t[sliding], abs=w_tol)
    assert spinning[locked] == pytest.approx(W_COMMON, abs=w_tol)  # momentum conserved
    assert light[locked] == pytest.approx(W_COMMON, abs=w_tol)
    if changes is not None:  # from backward sliding stuck for good: no forward start
        assert [m for _, m in changes] == [0.0]
        assert changes[0][0] == pytest.approx(T_LOCK, abs=1e-9)


@pytest.mark.slow
def test_a_clutch_locks_where_the_speeds_meet_in_mil_and_the_c_engine(stick_slip):
    system = stick_slip("CatchUp")
    ir = _ir(system)
    for res in (
        simulate(system, 0.3, dt=1e-3, method="dop853", rtol=1e-10, atol=1e-12),
        simulate_compiled(system, 0.3, dt=1e-4),
    ):
        changes = _mode_changes(system, res, "clutch")
        t = np.asarray(res.t)
        spinning, light = np.asarray(res[ir["spinning.w"]]), np.asarray(res[ir["light.w"]])
        _catch_up_checks(system, t, spinning, light, changes, W_AT_REST)


@pytest.mark.slow
@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
def test_an_fmu_sticks_slips_and_locks_as_the_analytic_solution(
    fmi_type, stick_slip, stick_slip_fmu
):
    """The FMU of each case (fmpy's CVode on Model Exchange, mbd's Dormand-Prince on
    Co-Simulation) against the same analytic phases: the speed, and the element's mode."""
    tolerance = {"ModelExchange": {"relative_tolerance": 1e-11},
                 "CoSimulation": {"start_values": {"cs_tolerance": 1e-10}}}[fmi_type]  # fmt: skip
    for name in (*AMPLITUDES, "CatchUp"):
        system = stick_slip(name)
        ir = _ir(system)
        path = stick_slip_fmu(name)
        if name == "CatchUp":
            outputs = [ir["spinning.w"], ir["light.w"]]
            res = fmpy.simulate_fmu(str(path), fmi_type=fmi_type, stop_time=0.3,
                                    output_interval=1e-3, output=outputs, **tolerance)  # fmt: skip
            t = res["time"]
            _catch_up_checks(system, t, res[outputs[0]], res[outputs[1]], None, 1e-7)
            continue
        outputs = [ir["inertia.w"], ir["bearing.mode"]]
        res = fmpy.simulate_fmu(str(path), fmi_type=fmi_type, stop_time=STOP,
                                output_interval=0.01, output=outputs, **tolerance)  # fmt: skip
        phases = coulomb_phases(AMPLITUDES[name], STOP)
        t = res["time"]
        far = _away_from([s for s, _ in phases], t, 0.02)
        w = analytic_speed(phases, AMPLITUDES[name], t)
        assert np.max(np.abs(res[outputs[0]] - w)[far]) < 1e-6, name
        index = np.searchsorted([s for s, _ in phases], t, side="right") - 1
        expected = np.array([phases[k][1] for k in index])
        assert np.array_equal(res[outputs[1]][far], expected[far]), name
