"""The HIL plant of a model with events (mbd/hil/event_plant.py) against MIL of the same
closed loop on the compiled event engine: stepped in lock-step by the model's controller
it is MIL bit for bit (trace and event log); a session over udp_multicast with the
generated controller on its target agrees with MIL to the lock-step tolerance of the
session report (1e-9 absolute + 1e-9 relative).  The plants: a ball imported from
Modelica (``when h < 0 then reinit(v, -e*pre(v))``, its start height bound to a
parameter) under a PD controller written in mbd, and the library's SCARA cell with
stiction (BearingFriction modes) under its computed-torque controller."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import load
from mbd.codegen import simulate_compiled
from mbd.hil.bus import parse_bus
from mbd.hil.event_plant import EventPlant
from mbd.hil.plant import PlantError, PlantSimulator
from mbd.hil.report import LOCKSTEP_TOLERANCE, summarize
from mbd.hil.session import HilConfig, run_session
from mbd.models.modelica import import_class
from mbd.simulation import ModelController
from mbd.system import Discrete, Signal, System

BALL = """\
model Ball
  parameter Real h0 = 1;
  parameter Real e = 0.8;
  parameter Real g = 9.81;
  input Real F "the controller's lift force per unit mass";
  output Real y;
  Real h(start = h0, fixed = true);
  Real v(start = 0, fixed = true);
equation
  der(h) = v;
  der(v) = F - g;
  y = h;
  when h < 0 then
    reinit(v, -e*pre(v));
  end when;
end Ball;
"""


def ball_loop(folder, h0: float = 2.0) -> System:
    """The Modelica ball (dropped from ``h0``) under a PD controller written in mbd, sampled
    every 10 ms, its lift force limited to [0, 30]: too weak a hold at 0.2 m to keep the
    ball off the floor, so it bounces (state events with re-initialisation) between samples."""
    path = folder / "Ball.mo"
    path.write_text(BALL)
    plant = import_class(f"{path}:Ball", parameters={"h0": h0})
    Ts, y, z = 0.01, ca.SX.sym("y"), ca.SX.sym("z")
    force = 8.0 * (0.2 - y) - 0.5 * (y - z) / Ts + 9.81
    ctrl = Discrete.from_sx(
        Ts=Ts, states=[Signal("z", unit="m")], inputs=["y"],
        outputs=[Signal("F", min=0.0, max=30.0)], z=z, u=y,
        p=ca.SX.sym("p", len(plant.parameters)), z_next=y, y=ca.fmin(ca.fmax(force, 0.0), 30.0),
    )  # fmt: skip
    return System(
        "ball_loop", parameters=plant.parameters, continuous=plant.continuous, discrete=ctrl
    )


def lockstep(system: System, duration: float) -> EventPlant:
    """The plant stepped as a lock-step session steps it, the model's controller (CasADi,
    behind its guard) in place of the target."""
    plant = PlantSimulator(system)
    ctrl = ModelController(system.discrete)
    ctrl.reset(np.array([s.start for s in system.discrete.states]), system.parameter_vector())
    for _ in range(round(duration / plant.period)):
        u = plant.measure()
        plant.actuate(ctrl.step(u)[1])
        plant.advance()
    return plant


def _events(log) -> list[tuple]:
    return [(e.t, e.kind, e.causes, e.modes_after, e.states_after) for e in log]


def _assert_mil_bit_for_bit(system: System, duration: float) -> EventPlant:
    plant = lockstep(system, duration)
    trace = plant.trace()
    mil = simulate_compiled(system, duration, dt=plant.dt)
    n = len(trace.t)
    assert n == round(duration / plant.dt) and trace.meta["source"] == "compiled rk4 with events"
    common = [name for name in trace.signals if name in mil.signals]
    assert set(plant.signal_names) - set(common) == set(), "every recorded signal is MIL's"
    for name in common:
        np.testing.assert_array_equal(trace[name], mil[name][:n], err_msg=name)
    assert _events(trace.events) == _events([e for e in mil.events if e.t < n * plant.dt])
    return plant


def test_the_modelica_ball_in_lockstep_is_mil_bit_for_bit(tmp_path):
    plant = _assert_mil_bit_for_bit(ball_loop(tmp_path), 3.0)
    impacts = [e.t for e in plant.events if e.kind == "state"]
    assert len(impacts) >= 4, "the ball bounces"
    # before the controller's first sample lifts it (F starts at 0): free fall from h0 = 2
    trace = plant.trace()
    first = trace.t < 0.01
    np.testing.assert_allclose(trace["h"][first], 2.0 - 9.81 / 2 * trace.t[first] ** 2, rtol=1e-14)


@pytest.mark.slow
def test_the_scara_stiction_cell_in_lockstep_is_mil_bit_for_bit():
    plant = _assert_mil_bit_for_bit(load("scara_stiction_pick_place"), 0.3)
    assert any(e.kind == "state" for e in plant.events), "a joint changes between stick and slip"


def test_a_plant_with_events_is_stepped_by_the_compiled_event_engine_only(tmp_path):
    system = ball_loop(tmp_path)
    with pytest.raises(PlantError, match="'ball_loop' has events: .*compiled event engine only"):
        PlantSimulator(system, engine="python")
    assert type(PlantSimulator(system)) is EventPlant


UDP = parse_bus("udp_multicast")


def _session_against_mil(system: System, duration: float, work, name: str) -> dict:
    cfg = HilConfig(bus=UDP, duration=duration, workdir=work / name, record_dir=work / name / "r")
    result = run_session(system, cfg)
    assert result.exit_reason == "duration" and result.target_returncode == 0
    trace = result.trace
    mil = simulate_compiled(system, duration, dt=trace.meta["dt"])
    n = len(trace.t)
    assert n == round(duration / trace.meta["dt"])
    tol = LOCKSTEP_TOLERANCE
    for s in (*system.continuous.states, *system.discrete.outputs):
        ref = mil[s.name][:n]
        err = np.abs(trace[s.name] - ref)
        assert np.all(err <= tol.abs + tol.rel * np.abs(ref)), (s.name, float(err.max()))
    ours, theirs = trace.events, [e for e in mil.events if e.t < n * trace.meta["dt"]]
    assert [(e.kind, e.causes) for e in ours] == [(e.kind, e.causes) for e in theirs]
    np.testing.assert_allclose([e.t for e in ours], [e.t for e in theirs], rtol=0, atol=1e-9)
    summary = summarize(result)
    assert summary["plant_events"]["count"] == len(ours)
    assert summary["plant_events"]["first"][0] == ours[0].line()
    return summary


@pytest.mark.slow
@pytest.mark.netns
def test_hil_of_the_imported_modelica_ball_under_an_mbd_controller_equals_mil(work, tmp_path):
    summary = _session_against_mil(ball_loop(tmp_path), 3.0, work, "ball")
    assert summary["plant_events"]["by_kind"]["state"] >= 4


@pytest.mark.slow
@pytest.mark.netns
def test_hil_of_the_scara_stiction_cell_equals_mil(work):
    _session_against_mil(load("scara_stiction_pick_place"), 0.2, work, "scara_stiction")


@pytest.mark.slow
@pytest.mark.netns
def test_mbd_hil_runs_an_event_loop_and_lists_its_plant_events(work, tmp_path, capsys):
    from mbd.cli import main

    model = tmp_path / "ball_loop.json"
    model.write_text(ball_loop(tmp_path).to_json())
    args = ["hil", str(model), "--duration", "1", "--workdir", str(work / "ball_cli"), "--json"]
    assert main(args) == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out)
    assert summary["sil"]["passed"] and summary["plant_events"]["by_kind"]["state"] >= 2
