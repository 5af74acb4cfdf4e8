"""The compiled engine with state and time events (mbd.codegen.event_loop).

References: the closed-form solutions of tests/models/hybrid_references.py (bouncing ball,
stick-slip; derivations in tests/models/test_hybrid.py), elementary ones below (a
sawtooth, a staircase of time events), and the Python event loop
(:func:`mbd.event_simulation.simulate_events`, DOP853 at rtol 1e-10), which the compiled
engine agrees with to the error of its RK4 steps, not bit for bit (a different
integrator; mbd/codegen/event_loop.py states the semantics).
"""

import math
import re
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from cycling_modes import coupled_modes, diode_like, flipping_modes
from hybrid_references import assert_stick_slip_result, ball_impacts

from mbd.catalog import load
from mbd.codegen.compiled_loop import simulate_compiled
from mbd.codegen.event_loop import LocalErrorExceeded
from mbd.event_simulation import ChatteringError
from mbd.events import Indicator, TimeEvent, hybrid_continuous
from mbd.models.hybrid import bouncing_ball, stick_slip
from mbd.simulation import SimulationError, simulate
from mbd.system import Discrete, Parameter, Signal, System

MBD = Path(sys.executable).with_name("mbd")


def sawtooth(c=0.3049, m_next=None, modes=(), direction=+1):
    """x' = 1, reset to 0 when x rises through c: resets at t = c, 2c, ... (analytic),
    inside steps of 0.01 s for the default c."""
    x, m, p = ca.SX.sym("x"), ca.SX.sym("m", len(modes)), ca.SX.sym("c")
    cont = hybrid_continuous(
        states=[Signal("x")], inputs=[], outputs=["y"], modes=list(modes),
        indicators=[Indicator("top", direction)], x=x, u=None, p=p, m=m,
        xdot=1.0, y=x, zc=x - p, m_next=None if m_next is None else m_next(m),
        x_next=ca.if_else(x >= p, 0.0, x),
    )  # fmt: skip
    return System("sawtooth", parameters=[Parameter("c", c)], continuous=cont)


def staircase_under_control():
    """x' = mode + u with mode = floor(t / T) set at the time events t = k T, and a
    controller u = z, z+ = z + 1 every 0.1 s (z0 = 0): a staircase of exact slopes."""
    x, m, t, T = ca.SX.sym("x"), ca.SX.sym("mode"), ca.SX.sym("t"), ca.SX.sym("T")
    u, z = ca.SX.sym("u"), ca.SX.sym("z")
    plant = hybrid_continuous(
        states=[Signal("x")], inputs=["u"], outputs=["x_meas"], modes=[Signal("mode")],
        indicators=[], x=x, u=u, p=T, m=m, t=t, xdot=m + u, y=x, zc=[],
        m_next=ca.floor(t / T), time_events=[TimeEvent("tick", 0.0, "T")],
    )  # fmt: skip
    ctrl = Discrete.from_sx(
        Ts=0.1, states=[Signal("z")], inputs=["x_meas"], outputs=["u"],
        z=z, u=ca.SX.sym("xm"), p=T, z_next=z + 1.0, y=z,
    )  # fmt: skip
    return System("staircase", parameters=[Parameter("T", 0.25, "s")], continuous=plant,
                  discrete=ctrl)  # fmt: skip


@pytest.mark.parametrize("h0,e", [(1.0, 0.8), (2.5, 0.6)])
def test_bouncing_ball_impacts_equal_the_analytic_ones(h0, e):
    g = 9.81
    times, speeds, _ = ball_impacts(h0, e, g, 11)
    # dt = 1 ms: without location inside the step the impacts would be up to 1e-3 s late
    res = simulate_compiled(bouncing_ball(h0=h0, e=e), (times[-2] + times[-1]) / 2)
    assert res.meta["engine"] == "compiled" and res.meta["dt"] == 1e-3
    assert 0 < res.meta["local_error"]["ratio"] <= 1  # the proof that dt was fine enough
    impacts = [ev for ev in res.events if ev.causes == ("floor",)]
    assert len(impacts) == 10
    got = np.array([ev.t for ev in impacts])
    np.testing.assert_allclose(got, times[:10], rtol=1e-6)
    before = np.array([ev.states_before["v"] for ev in impacts])
    after = np.array([ev.states_after["v"] for ev in impacts])
    np.testing.assert_allclose(-before, speeds[:10], rtol=1e-6)
    np.testing.assert_allclose(after**2 / before**2, e**2, rtol=1e-9)  # energy per impact
    assert [ev.modes_after["impacts"] for ev in impacts] == list(range(1, 11))
    energy, t = res["energy"], res.t
    for k in range(9):  # conserved in each flight, e^2 of the one before
        flight = (t > got[k] + 1e-9) & (t < got[k + 1] - 1e-9)
        np.testing.assert_allclose(energy[flight], 0.5 * (e * speeds[k]) ** 2, rtol=1e-8)


@pytest.mark.parametrize(
    "params",
    [{}, {"m": 2.0, "k": 50.0, "F_s": 2.5, "F_c": 1.5, "v_belt": 0.1}],
    ids=["default", "heavier"],
)
def test_stick_slip_phases_equal_the_analytic_solution(params):
    model = load("stick_slip")
    values = {p.name: p.value for p in model.parameters} | params
    res = simulate_compiled(model, 5.0, params=params)
    assert res.meta["dt"] == 1e-3 and 0 < res.meta["local_error"]["ratio"] <= 1
    assert_stick_slip_result(res, values, 5.0)


def test_state_events_are_located_inside_the_step_on_the_crossed_side():
    """Resets at k c with c = 0.3049 fall inside steps of 0.01 s: located to rounding (the
    RK4 solution of x' = 1 is exact), on the crossed side, and the grid follows t - k c."""
    res = simulate_compiled(sawtooth(), 1.0, dt=0.01)
    times = [e.t for e in res.events]
    np.testing.assert_allclose(times, [0.3049, 0.6098, 0.9147], rtol=1e-12)
    assert all(e.causes == ("top",) and e.states_before["x"] >= 0.3049 for e in res.events)
    last = np.array([max([0.0] + [te for te in times if te <= t]) for t in res.t])
    np.testing.assert_allclose(res["x"], res.t - last, atol=1e-12)
    falling = simulate_compiled(sawtooth(direction=-1), 1.0, dt=0.01)
    assert falling.events == [] and falling["x"][-1] == pytest.approx(1.0, abs=1e-12)


def test_time_events_and_a_sampled_controller_are_hit_exactly():
    """Slope mode + u: mode k on [k T, (k+1) T) from the time events, u = j on
    [0.1 j, 0.1 (j+1)) from the controller; x(t) is the sum of exact areas."""
    res = simulate_compiled(staircase_under_control(), 1.1, dt=0.01)
    ticks = [e for e in res.events if e.kind == "time"]
    assert [e.t for e in ticks] == [0.25, 0.5, 0.75, 1.0]
    assert [e.modes_after["mode"] for e in ticks] == [1.0, 2.0, 3.0, 4.0]

    def exact(t):
        modes = sum(min(max(t - 0.25 * k, 0.0), 0.25) * k for k in range(5))
        return modes + sum(min(max(t - 0.1 * j, 0.0), 0.1) * j for j in range(12))

    np.testing.assert_allclose(res["x"], [exact(t) for t in res.t], atol=1e-12)
    reference = simulate(staircase_under_control(), 1.1, dt=0.01)
    np.testing.assert_allclose(res["x"], reference["x"], atol=1e-12)
    assert [(e.t, e.kind) for e in res.events] == [(e.t, e.kind) for e in reference.events]
    np.testing.assert_array_equal(res["u"], reference["u"])


@pytest.mark.parametrize(
    "name, stop, dt, tolerance",
    [
        ("stick_slip", 5.0, 1e-3, 1e-9),
        # the gear's contact (c = 1e4 N m/rad on 1e-4 kg m^2) rings at about 1e4 rad/s:
        # RK4 at 1 ms is far off there (58 events in 0.5 s instead of 78) and refused by
        # the local error estimate, as at 0.1 ms and 20 us; 10 us passes it
        ("backlash_drive", 0.2, 1e-5, 1e-7),
        ("scara_stiction", 0.5, 1e-3, 1e-6),
        # the stiction arm under its sampled computed-torque controller
        ("scara_stiction_pick_place", 0.5, 1e-3, 1e-9),
    ],
)
def test_the_compiled_engine_agrees_with_the_python_event_loop(name, stop, dt, tolerance):
    """Same events in the same order; event times and every recorded signal agree to
    ``tolerance`` relative to the signal's range (the RK4 error at ``dt`` against DOP853
    at rtol 1e-10)."""
    system = load(name)
    compiled, reference = simulate_compiled(system, stop, dt=dt), simulate(system, stop, dt=dt)
    assert list(compiled.signals) == list(reference.signals)
    assert compiled.units == reference.units
    assert [(e.kind, e.causes) for e in compiled.events] == [
        (e.kind, e.causes) for e in reference.events
    ]
    assert [e.modes_after for e in compiled.events] == [e.modes_after for e in reference.events]
    np.testing.assert_allclose(
        [e.t for e in compiled.events], [e.t for e in reference.events], rtol=tolerance
    )
    # away from the events (a velocity that jumps at an event differs between the two
    # event times): every signal, relative to its range
    near = np.zeros(len(reference.t), dtype=bool)
    for e in reference.events:
        near |= np.abs(reference.t - e.t) <= 2 * dt
    assert (~near).sum() > len(near) // 2
    for n, ref in reference.signals.items():
        scale = max(float(np.ptp(ref)), float(np.max(np.abs(ref))), 1e-12)
        assert np.max(np.abs(compiled[n] - ref)[~near]) <= tolerance * scale, n


def test_a_step_too_coarse_for_the_model_is_refused_with_the_way_out():
    """backlash_drive at 1 ms: without the local error estimate the run would end with 58
    events where the Python event loop (DOP853, rtol 1e-10) finds 78; the estimate refuses
    it at the first contact, naming the time, the estimate and the way out."""
    with pytest.raises(LocalErrorExceeded) as info:
        simulate_compiled(load("backlash_drive"), 0.5, dt=1e-3)
    message = str(info.value)
    assert re.search(r"dt = 0\.001 s is too coarse at t = [0-9.e-]+ s", message), message
    assert "state 'load_w'" in message and "use a smaller --dt or --engine python" in message
    assert info.value.ratio > 1e3 and 0 < info.value.t < 0.5 and "\n" not in message
    fine = simulate_compiled(load("backlash_drive"), 0.5, dt=1e-5)
    assert fine.meta["local_error"]["ratio"] <= 1
    assert len(fine.events) == len(simulate(load("backlash_drive"), 0.5).events) == 78


def dip(c=0.505, w=1e-3):
    """x' = 1 with the indicator (x - c)^2 - w^2, below zero for |t - c| < w only: a pair of
    crossings (at c - w falling, c + w rising) inside one step of 0.01 s, on RK4's exact
    solution (its local error estimate is rounding)."""
    x, p = ca.SX.sym("x"), ca.SX.sym("c")
    cont = hybrid_continuous(
        states=[Signal("x")], inputs=[], outputs=["y"], modes=[], indicators=[Indicator("gap")],
        x=x, u=None, p=p, m=ca.SX.sym("m", 0), xdot=1.0, y=x, zc=(x - p) ** 2 - w**2,
        m_next=None, x_next=x,
    )  # fmt: skip
    return System("dip", parameters=[Parameter("c", c)], continuous=cont)


def test_a_pair_of_crossings_inside_one_step_is_refused_not_missed():
    with pytest.raises(LocalErrorExceeded, match="indicator 'gap' crosses zero twice"):
        simulate_compiled(dip(), 1.0, dt=0.01)
    res = simulate_compiled(dip(), 1.0, dt=1e-4)  # the pair in two steps: both located
    np.testing.assert_allclose([e.t for e in res.events], [0.504, 0.506], rtol=1e-12)


def test_chattering_is_reported_by_name_as_the_python_loop_does():
    _, _, t_inf = ball_impacts(1.0, 0.8, 9.81, 1)
    with pytest.raises(ChatteringError, match="indicator 'floor'") as info:
        simulate_compiled(load("bouncing_ball"), 5.0)
    t_stop = float(str(info.value).split("t = ")[1].split(" s")[0])
    assert t_stop == pytest.approx(t_inf, abs=1e-5)
    with pytest.raises(ChatteringError) as compiled:
        simulate_compiled(stick_slip(stiction=False), 3.0)
    with pytest.raises(ChatteringError) as reference:
        simulate(stick_slip(stiction=False), 3.0)
    shape = r"'coulomb_slip' chatters at t = ([0-9.e-]+) s: 50 events within .* 'slip_velocity'"
    assert "modes taking [-1.0, 1.0]" in str(compiled.value) and "\n" not in str(compiled.value)
    times = [float(re.search(shape, str(v.value)).group(1)) for v in (compiled, reference)]
    assert times[0] == pytest.approx(times[1], abs=1e-6)


def test_event_iteration_bounds_and_mode_values_give_the_python_loops_messages():
    toggling = sawtooth(m_next=lambda m: 1 - m, modes=["m"])
    half = sawtooth(m_next=lambda m: m + 0.5, modes=["m"])
    for model, message in [
        (toggling, r"event iteration at t = 0 s \(initial\) did not settle in 20 "
                   r"iterations \(still changing: m\)"),
        (half, r"mode 'm' is 0\.5 in the mode update h \(initial\) at t = 0 s; modes are"),
    ]:  # fmt: skip
        for run in (simulate, simulate_compiled):
            with pytest.raises(SimulationError, match=message):
                run(model, 1.0, dt=0.01)


def test_more_events_than_a_step_can_hold_are_refused_by_name():
    """Resets every 1e-5 s (c = 1e-5) are 1000 events per step of 10 ms: too many for one
    step (mbd.codegen.event_loop.STEP_EVENTS), not chattering (each 1e-5 s apart)."""
    with pytest.raises(SimulationError, match="more than 256 events in the step of dt = 0.01"):
        simulate_compiled(sawtooth(c=1e-5), 1.0, dt=0.01)


def test_a_streamed_run_writes_the_csv_of_the_held_one(tmp_path):
    for system, stop in ((load("stick_slip"), 3.0), (load("dc_motor_speed_pi"), 0.5)):
        held = simulate_compiled(system, stop, output_step=0.002)
        streamed = simulate_compiled(
            system, stop, output_step=0.002, stream_to=tmp_path / "streamed.csv"
        )
        assert streamed.meta["rows"] == len(held.t) and streamed.t.tolist() == [held.t[-1]]
        assert len(streamed.events) == len(held.events)
        held.to_csv(tmp_path / "held.csv")
        assert (tmp_path / "streamed.csv").read_bytes() == (tmp_path / "held.csv").read_bytes()


def _mbd(*args):
    return subprocess.run([str(MBD), *args], capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_mbd_simulate_prints_the_events_of_the_compiled_engine(tmp_path):
    """``auto`` runs an event model on the compiled engine (no note) and prints the event
    log the Python loop prints; ``compiled`` with a SciPy method is refused by name."""
    runs = {e: _mbd("simulate", "bouncing_ball", "--stop", "2", "--events", "--engine", e)
            for e in ("auto", "python")}  # fmt: skip
    assert all(r.returncode == 0 for r in runs.values()), runs
    assert "note:" not in runs["auto"].stderr
    lines = {e: [s for s in r.stdout.splitlines() if s.startswith("t = ")] for e, r in runs.items()}
    assert len(lines["auto"]) == 3 and lines["auto"] == lines["python"]
    t1 = float(lines["auto"][0].split()[2])
    assert t1 == pytest.approx(math.sqrt(2 / 9.81), rel=1e-8)
    refused = _mbd("simulate", "bouncing_ball", "--engine", "compiled", "--method", "dop853",
                   "--stop", "1")  # fmt: skip
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    assert "rk4 only, not 'dop853'" in refused.stderr


@pytest.mark.slow
def test_mbd_simulate_falls_back_where_the_fixed_step_is_too_coarse(tmp_path):
    """backlash_drive at the default 1 ms: ``auto`` says in one note why it leaves the
    compiled engine and prints the Python event loop's 78 events; ``compiled`` refuses in
    one line with the way out."""
    auto = _mbd("simulate", "backlash_drive", "--stop", "0.5", "--events")
    assert auto.returncode == 0, auto.stderr
    notes = [s for s in auto.stderr.splitlines() if s.startswith("note:")]
    assert len(notes) == 1 and "dt = 0.001 s is too coarse at t = " in notes[0], auto.stderr
    assert notes[0].endswith("simulating with the Python event loop")
    printed = [s for s in auto.stdout.splitlines() if s.startswith("t = ")]
    assert len(printed) == len(simulate(load("backlash_drive"), 0.5).events) == 78
    refused = _mbd("simulate", "backlash_drive", "--stop", "0.5", "--engine", "compiled")
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and "use a smaller --dt or --engine python" in lines[0], lines


@pytest.mark.slow
def test_ctrl_c_keeps_the_streamed_rows_of_an_event_model(tmp_path):
    """``--out run.csv`` of a model with events streams from the compiled engine: a long
    run stopped by SIGINT leaves every row computed until then, on the dt grid."""
    import signal
    import time

    out = tmp_path / "long.csv"
    proc = subprocess.Popen(
        [str(MBD), "simulate", "stick_slip", "--stop", "1e5", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 200_000):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and b"Traceback" not in err, err
    assert b"keeps the rows computed until then" in stdout
    rows = out.read_text().splitlines()
    assert rows[0].startswith("time,") and rows[1].startswith("s,")
    times = [float(r.split(",")[0]) for r in rows[2:]]
    assert len(times) > 1000 and times == [k * 0.001 for k in range(len(times))]


def test_a_cycling_event_iteration_resolves_as_the_python_loop_does():
    """The coupled modes (tests/models/cycling_modes.py) cycle between (a, b) = (0, 0)
    and (1, 1) at t = 1: the compiled engine's cycle rule takes the consistent set (1, 0)
    as the Python loop's does, with the same event log and w = max(0, t - 1)."""
    reference = simulate(coupled_modes(), 2.0, dt=0.1)
    compiled = simulate_compiled(coupled_modes(), 2.0, dt=0.1)
    assert [(e.kind, e.causes, e.modes_after, e.iterations) for e in compiled.events] == [
        (e.kind, e.causes, e.modes_after, e.iterations) for e in reference.events
    ]
    (event,) = [e for e in compiled.events if e.kind == "state"]
    assert event.t == pytest.approx(1.0, abs=1e-12)
    assert event.modes_after == {"a": 1.0, "b": 0.0, "c": 1.0}
    np.testing.assert_allclose(compiled["w"], np.maximum(0.0, compiled.t - 1.0), atol=1e-12)
    np.testing.assert_allclose(compiled["w"], reference["w"], atol=1e-9)


def test_a_cycle_without_a_consistent_set_is_refused_as_the_python_loop_refuses_it():
    messages = []
    for run in (simulate, simulate_compiled):
        with pytest.raises(SimulationError) as refused:
            run(coupled_modes(frustrated=True), 2.0, dt=0.1)
        messages.append(str(refused.value))
    assert "no combination of the modes a, b is consistent" in messages[1], messages[1]
    assert messages[0] == messages[1]


def test_a_one_mode_cycle_whose_indicator_moves_takes_the_crossings_set_in_both_engines():
    """The ideal-diode rule (no consistent set, the indicator moves with the mode): the
    crossing's set d = 1 at t = 1 - delta, then w = t - (1 - delta), in both engines."""
    reference = simulate(diode_like(), 2.0, dt=0.1)
    compiled = simulate_compiled(diode_like(), 2.0, dt=0.1)
    summary = [[(e.kind, e.causes, e.modes_after) for e in r.events] for r in (reference, compiled)]
    assert summary[0] == summary[1]
    first = next(e for e in compiled.events if e.kind == "state")
    assert first.t == pytest.approx(1.0 - 1e-9, abs=1e-12) and first.modes_after == {"d": 1.0}
    np.testing.assert_allclose(compiled["w"], np.maximum(0.0, compiled.t - 1.0 + 1e-9), atol=1e-12)


def test_a_cycle_with_too_many_combinations_is_refused_in_the_python_loops_words():
    messages = []
    for run in (simulate, simulate_compiled):
        with pytest.raises(SimulationError) as refused:
            run(flipping_modes(), 2.0, dt=0.1)
        messages.append(str(refused.value))
    assert "more combinations of their values than the 64 searched" in messages[1], messages[1]
    assert messages[0] == messages[1]
