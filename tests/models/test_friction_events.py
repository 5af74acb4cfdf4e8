"""Coupled stick-slip written with mbd's own components: the relations of the mode update.

One pass of the mode update of :mod:`mbd.models.event_flattening` gives the held relations
their values in the configuration of the pass, and changes the other modes only in a pass
where no relation changed.  Where a component's equations read a relation on a variable
that depends on the modes (MSL ``PartialFriction``: ``startForward`` holds ``sa > Fs``,
and the torque reads ``startForward``), a mode advanced in the same pass as the relations
goes ``Backward -> Stuck -> Forward`` on the break-away comparison of the previous
configuration and chatters: the defect of MSL ``Rotational.Examples.Friction`` in the
Modelica import, here in native form.

References (closed forms, no simulation of ours):

- ``CatchUp``: a light inertia (0.05) at rest dragged through a clutch (Coulomb torque
  ``Fk = 0.8``, break-away ``Fs = 1``) up to a free one (1) spinning at 1 rad/s.  The
  relative speed falls at ``Fk (1/1 + 1/0.05)`` to zero at ``t* = 1/16.8 s``, where the
  clutch locks for good (the torque that keeps it locked is zero) with both at the speed
  that conservation of angular momentum gives, ``1/1.05 rad/s``.  Three clutches: the
  library's :class:`~mbd.models.library.friction.RotationalStiction`; one whose mode
  equation tests ``sa > Fs`` ungated by the stuck mode (``sa`` is the acceleration while
  sliding: it locks only if the mode equation reads its relations in the pass's
  configuration, not held from the pass before); and MSL ``PartialFriction``'s equations,
  whose torque reads ``startForward`` (it locks only with the separation above, the
  relations' swap ``sa > Fs`` / ``sa < -Fs`` settled by the cycle resolution).
- ``Oscillator``: a unit inertia on a unit spring with a stiction bearing (``Fk = 0.12``,
  ``Fs = 0.2``), released at 1 rad.  Each half period ``pi`` it oscillates about
  ``+-Fk`` (the harmonic solution), the amplitude falling by ``2 Fk`` at each reversal:
  1, -0.76, 0.52, -0.28 reverse through a stuck instant (spring torque above ``Fs``), and at
  0.04 (``t = 4 pi``) the speed reverses under a torque below ``Fs``: it sticks for good
  (Den Hartog, *Mechanical Vibrations*, 4th ed. 1956, Sec. 8.2, Coulomb damping).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from mbd.codegen.compiled_loop import simulate_compiled
from mbd.codegen.fmu import export_fmu
from mbd.models import flatten
from mbd.models.component import Component, der
from mbd.models.connectors import RotationalFlange
from mbd.models.library.friction import RotationalStiction
from mbd.models.library.rotational import Fixed, Inertia, Spring
from mbd.models.relations import if_else, pre
from mbd.simulation import simulate

FS, FK = 1.0, 0.8
#: MSL PartialFriction's w_small: the speed past which a reversal starts the other way.
W_SMALL = 1e-4
#: Lock instant and common speed of CatchUp: 1/(Fk (1/1 + 1/0.05)), 1/(1 + 0.05).
T_LOCK, W_COMMON = 1.0 / (FK * 21.0), 1.0 / 1.05
#: The oscillator's bearing and the closed-form amplitudes at its reversals.
OSC_FS, OSC_FK = 0.2, 0.12


class UngatedClutch(Component):
    """The library's :class:`~mbd.models.library.friction.Stiction` modes (``mode`` +-1
    sliding, 0 stuck, +-2 starting; ``sa`` the torque while stuck and the acceleration
    otherwise) with the break-away relation ``sa > Fs`` not gated by the stuck mode."""

    def build(self) -> None:
        self.flange_a, self.flange_b = RotationalFlange(), RotationalFlange()
        v = self.variable("v", "rad/s", "relative speed b - a")
        f = self.variable("f", "N.m", "friction torque on flange_b")
        sa = self.variable("sa", "", "stuck: the torque; else the relative acceleration")
        mode = self.mode_variable("mode", -1, "1", "+-1 sliding, 0 stuck, +-2 starting",
                                  values=(-2, -1, 0, 1, 2))  # fmt: skip
        stuck = mode == 0
        self.equation(v == der(self.flange_b.phi - self.flange_a.phi))
        self.equation(self.flange_b.tau == f)
        self.equation(self.flange_a.tau == -f)
        self.equation(der(v) == ca.if_else(stuck, 0, sa))
        self.equation(f == ca.if_else(stuck, sa, ca.if_else(mode > 0, FK, -FK)))
        m = pre(mode)
        starts = if_else(sa > FS, 2, if_else(sa < -FS, -2, 0))
        self.mode_equation(
            mode,
            ca.if_else(m == 0, starts,
            ca.if_else(m == 1, if_else(v < 0, 0, 1),
            ca.if_else(m == -1, if_else(v > 0, 0, -1),
            ca.if_else(m == 2, if_else(v > 0, 1, 2), if_else(v < 0, -1, -2))))),
        )  # fmt: skip


class PartialFrictionClutch(Component):
    """The equations of MSL ``PartialFriction`` (``free = false``, constant ``tau0``,
    ``tau0_max``): ``startForward``/``startBackward`` and ``locked`` are expressions of the
    relations, and the torque and acceleration read them."""

    def build(self) -> None:
        self.flange_a, self.flange_b = RotationalFlange(), RotationalFlange()
        v = self.variable("v", "rad/s", "relative speed b - a")
        f = self.variable("f", "N.m", "friction torque on flange_b")
        sa = self.variable("sa", "", "locked: the torque; else the relative acceleration")
        mode = self.mode_variable("mode", -1, "1", "+1 forward, 0 stuck, -1 backward",
                                  values=(-1, 0, 1))  # fmt: skip
        m = mode  # pre(mode): between events and in the mode update they are the same
        start_forward = ca.logic_or(ca.logic_and(m == 0, sa > FS),
                                    ca.logic_and(m == -1, v > W_SMALL))  # fmt: skip
        start_backward = ca.logic_or(ca.logic_and(m == 0, sa < -FS),
                                     ca.logic_and(m == 1, v < -W_SMALL))  # fmt: skip
        forward, backward = ca.logic_or(m == 1, start_forward), ca.logic_or(m == -1, start_backward)
        locked = ca.logic_not(ca.logic_or(forward, backward))
        self.equation(v == der(self.flange_b.phi - self.flange_a.phi))
        self.equation(self.flange_b.tau == f)
        self.equation(self.flange_a.tau == -f)
        self.equation(der(v) == if_else(locked, 0, sa))
        self.equation(
            f == if_else(locked, sa, if_else(start_forward, FK, ca.if_else(m == 1, FK, -FK)))
        )
        self.mode_equation(
            mode,
            if_else(ca.logic_and(forward, v > 0), 1, if_else(ca.logic_and(backward, v < 0), -1, 0)),
        )


class CatchUp(Component):
    """The spinning inertia, the clutch, the light inertia (see the module docs)."""

    def __init__(self, clutch: str, **modifiers) -> None:
        self.clutch_kind = clutch
        super().__init__(**modifiers)

    def build(self) -> None:
        self.spinning = Inertia(J=1.0, phi={"start": 0.0, "fixed": True},
                                w={"start": 1.0, "fixed": True})  # fmt: skip
        if self.clutch_kind == "library":  # backward sliding: flange_b is the slower one
            self.clutch = RotationalStiction(F_C=FK, F_S=FS, stick_mode=-1)
        elif self.clutch_kind == "ungated":
            self.clutch = UngatedClutch()
        else:
            self.clutch = PartialFrictionClutch()
        self.light = Inertia(J=0.05, phi={"start": 0.0, "fixed": True},
                             w={"start": 0.0, "fixed": True})  # fmt: skip
        self.connect(self.spinning.flange_b, self.clutch.flange_a)
        self.connect(self.clutch.flange_b, self.light.flange_a)


class Oscillator(Component):
    """A unit inertia on a unit spring with a stiction bearing, released at 1 rad."""

    def build(self) -> None:
        self.wall, self.ground = Fixed(), Fixed()
        self.spring = Spring(c=1.0)
        self.rotor = Inertia(J=1.0, phi={"start": 1.0, "fixed": True},
                             w={"start": 0.0, "fixed": True})  # fmt: skip
        self.bearing = RotationalStiction(F_C=OSC_FK, F_S=OSC_FS)
        self.connect(self.wall.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.rotor.flange_a)
        self.connect(self.ground.flange, self.bearing.flange_a)
        self.connect(self.bearing.flange_b, self.rotor.flange_b)


MODE = {"library": "clutch_stick_mode", "ungated": "clutch_mode", "partial_friction": "clutch_mode"}
CLUTCHES = list(MODE)


def catch_up(clutch: str):
    return flatten(CatchUp(clutch), f"catch_up_{clutch}", outputs=["spinning.w", "light.w"])


def oscillator():
    return flatten(Oscillator(), "stiction_oscillator", outputs=["rotor.phi", "rotor.w"])


def oscillator_phases() -> tuple[list[tuple[float, float, int]], float]:
    """``(start, amplitude, direction)`` of each sliding half period, and the angle at
    which the rotor sticks for good (the closed form of the module docs)."""
    phases, t, amplitude = [], 0.0, 1.0
    while abs(amplitude) > OSC_FS:  # the spring torque breaks the bearing away
        direction = -int(math.copysign(1, amplitude))
        phases.append((t, amplitude, direction))
        center = -direction * OSC_FK
        t, amplitude = t + math.pi, 2 * center - amplitude
    return phases, amplitude


def oscillator_angle(t: np.ndarray) -> np.ndarray:
    phases, rest = oscillator_phases()
    phi = np.full_like(t, rest)
    for start, amplitude, direction in phases:
        inside = (t >= start) & (t < start + math.pi)
        center = -direction * OSC_FK
        phi[inside] = center + (amplitude - center) * np.cos(t[inside] - start)
    return phi


def _mode_changes(result, mode: str) -> list[tuple[float, float]]:
    return [(e.t, e.modes_after[mode]) for e in result.events
            if e.modes_after[mode] != e.modes_before[mode]]  # fmt: skip


def _check_catch_up(t, spinning, light, w_tol: float) -> None:
    sliding, locked = t < T_LOCK - 1e-3, t > T_LOCK + 1e-3
    assert np.max(np.abs(spinning[sliding] - (1.0 - FK * t[sliding]))) < w_tol
    assert np.max(np.abs(light[sliding] - FK / 0.05 * t[sliding])) < w_tol
    assert np.max(np.abs(spinning[locked] - W_COMMON)) < w_tol  # momentum conserved
    assert np.max(np.abs(light[locked] - W_COMMON)) < w_tol


def test_the_closed_forms_are_those_the_cases_are_built_for():
    """The references themselves: the lock instant, and the oscillator's four reversals
    through a stuck instant above the break-away torque before it sticks below it."""
    assert abs((1.0 - FK * T_LOCK) - FK / 0.05 * T_LOCK) < 1e-15  # the speeds meet
    phases, rest = oscillator_phases()
    assert [round(a, 12) for _, a, _ in phases] == [1.0, -0.76, 0.52, -0.28]
    assert rest == pytest.approx(0.04, abs=1e-12) and abs(rest) < OSC_FS


@pytest.mark.parametrize("clutch", CLUTCHES)
def test_a_native_clutch_locks_where_the_speeds_meet_in_mil_and_the_c_engine(clutch):
    """Locked once at ``t*`` and for good (no forward start from the backward sliding
    ``sa``), both speeds the closed forms, in MIL and in the compiled event engine."""
    system = catch_up(clutch)
    for res in (
        simulate(system, 0.3, dt=1e-3, method="dop853", rtol=1e-10, atol=1e-12),
        simulate_compiled(system, 0.3, dt=1e-4),
    ):
        changes = _mode_changes(res, MODE[clutch])
        assert [m for _, m in changes] == [0.0], changes
        assert changes[0][0] == pytest.approx(T_LOCK, abs=1e-9)
        t = np.asarray(res.t)
        _check_catch_up(t, np.asarray(res["spinning_w"]), np.asarray(res["light_w"]), 1e-9)


def test_a_bearing_reverses_through_stuck_instants_and_sticks_below_break_away():
    """MIL and the C engine: the break-away at release, the reversals at ``k pi`` through a
    stuck instant (``-1 -> +1`` at one event, no dwell), the stick at ``4 pi`` for good, the
    angle the closed form."""
    system = oscillator()
    stop = 18.0
    for res, tol in (
        (simulate(system, stop, dt=1e-2, method="dop853", rtol=1e-10, atol=1e-12), 1e-8),
        (simulate_compiled(system, stop, dt=1e-3), 1e-9),
    ):
        changes = _mode_changes(res, "bearing_stick_mode")  # at 0: break-away, slide
        assert [m for _, m in changes] == [-2.0, -1.0, 1.0, -1.0, 1.0, 0.0], changes
        expected = [0.0, 0.0, *(k * math.pi for k in (1, 2, 3, 4))]
        np.testing.assert_allclose([t for t, _ in changes], expected, atol=1e-8)
        t = np.asarray(res.t)
        assert np.max(np.abs(np.asarray(res["rotor_phi"]) - oscillator_angle(t))) < tol
        stuck = t > 4 * math.pi + 1e-3
        assert np.max(np.abs(np.asarray(res["rotor_w"])[stuck])) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
def test_fmus_of_the_native_cases_meet_the_closed_forms(fmi_type, tmp_path):
    """FMI 2 (fmpy's CVode on Model Exchange, the FMU's own solver on Co-Simulation)."""
    fmpy = pytest.importorskip("fmpy")
    tolerance = {"ModelExchange": {"relative_tolerance": 1e-11},
                 "CoSimulation": {"start_values": {"cs_tolerance": 1e-10}}}[fmi_type]  # fmt: skip
    for clutch in CLUTCHES:
        path = export_fmu(catch_up(clutch), tmp_path / f"catch_up_{clutch}.fmu", fmi=2)
        res = fmpy.simulate_fmu(str(path), fmi_type=fmi_type, stop_time=0.3,
                                output_interval=1e-3, output=["spinning_w", "light_w"],
                                **tolerance)  # fmt: skip
        _check_catch_up(res["time"], res["spinning_w"], res["light_w"], 1e-7)
    path = export_fmu(oscillator(), tmp_path / "oscillator.fmu", fmi=2)
    res = fmpy.simulate_fmu(str(path), fmi_type=fmi_type, stop_time=18.0, output_interval=1e-2,
                            output=["rotor_phi", "rotor_w"], **tolerance)  # fmt: skip
    t = res["time"]
    far = np.ones(len(t), dtype=bool)
    for k in range(5):
        far &= np.abs(t - k * math.pi) > 0.02
    assert np.max(np.abs(res["rotor_phi"] - oscillator_angle(t))[far]) < 1e-6
    stuck = t > 4 * math.pi + 0.02
    assert np.max(np.abs(res["rotor_phi"][stuck] - 0.04)) < 1e-6  # stuck, not sliding back
