"""The plant simulator closed with the model's controller in Python reproduces MIL, and
its sensor emulation, actuator limits and pacing do what they say."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mbd.hil.plant import Pacer, PlantError, PlantSimulator, Sensors
from mbd.simulation import ModelController, SimulationError, simulate


def _closed_loop(system, plant, steps, params=None):
    ctrl = ModelController(system.discrete)
    ctrl.reset(system.discrete.x0, system.parameter_vector(params))
    for _ in range(steps):
        _, y = ctrl.step(plant.measure())
        plant.actuate(y)
        plant.advance()
    return plant.trace()


@pytest.mark.parametrize("engine", ["compiled", "python"])
@pytest.mark.parametrize("Ts", [0.001, 0.004])
def test_stepped_plant_is_the_mil_loop_bit_for_bit(servo, Ts, engine):
    from hil_support import servo_loop

    system = servo if Ts == 0.001 else servo_loop(Ts)
    plant = PlantSimulator(system, engine=engine)
    assert plant.sub == round(Ts / 1e-3)
    assert plant.source == f"{'compiled' if engine == 'compiled' else 'casadi'} rk4"
    trace = _closed_loop(system, plant, 200)
    mil = simulate(system, 200 * Ts)
    n = len(trace.t)
    assert n == 200 * plant.sub
    np.testing.assert_array_equal(trace.t, mil.t[:n])
    for name in ("theta", "w", "theta_meas", "u", "theta_ref"):
        np.testing.assert_array_equal(trace[name], mil[name][:n], err_msg=name)


@pytest.mark.slow
def test_the_compiled_scara_plant_equals_the_python_one_bit_for_bit():
    """The SCARA cell's plant (12 states, 12 external inputs) under its controller: the
    compiled engine's trace is the CasADi one, every signal, every step."""
    from mbd.catalog import load

    system = load("scara_pick_place")
    compiled = _closed_loop(system, PlantSimulator(system), 300)
    python = _closed_loop(system, PlantSimulator(system, engine="python"), 300)
    assert list(compiled.signals) == list(python.signals)
    for name in python.signals:
        np.testing.assert_array_equal(compiled[name], python[name], err_msg=name)


def test_a_non_finite_plant_state_stops_both_engines_at_the_same_step(servo):
    for engine in ("compiled", "python"):
        plant = PlantSimulator(servo, engine=engine)
        plant.measure()
        plant.actuate(np.array([np.inf]))
        with pytest.raises(SimulationError, match="non-finite at t = 0.001 s"):
            plant.advance()
        assert plant.step_index == 1 and len(plant.trace().t) == 1


def test_parameter_and_input_overrides_follow_mil(servo):
    params, inputs = {"Kp": 35.0}, {"theta_ref": lambda t: np.sin(5 * t)}
    plant = PlantSimulator(servo.with_parameters(**params), inputs=inputs)
    trace = _closed_loop(servo, plant, 150, params)
    mil = simulate(servo, 0.15, params=params, inputs=inputs)
    np.testing.assert_array_equal(trace["theta"], mil["theta"][:150])


def test_sensor_quantisation_noise_and_delay(servo):
    ideal = PlantSimulator(servo)
    q = PlantSimulator(servo, sensors=Sensors(quantum={"theta_meas": 0.01}))
    u = np.array([3.0])
    seen_ideal, seen_q = [], []
    for _ in range(100):
        for p, seen in ((ideal, seen_ideal), (q, seen_q)):
            seen.append(p.measure())
            p.actuate(u)
            p.advance()
    a, b = np.array(seen_ideal), np.array(seen_q)
    np.testing.assert_allclose(b[:, 1], np.round(a[:, 1] / 0.01) * 0.01, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(a[:, [0, 2]], b[:, [0, 2]])  # reference and w untouched

    delayed = PlantSimulator(servo, sensors=Sensors(delay=3))
    d = []
    for _ in range(100):
        d.append(delayed.measure())
        delayed.actuate(u)
        delayed.advance()
    d = np.array(d)
    np.testing.assert_array_equal(d[3:, 1:], a[:-3, 1:])  # sensors 3 samples late
    np.testing.assert_array_equal(d[:, 0], a[:, 0])  # the reference is not a sensor

    noisy = PlantSimulator(servo, sensors=Sensors(noise={"*": 0.05}, seed=7))
    n = []
    for _ in range(2000):
        n.append(noisy.measure())
        noisy.actuate(np.zeros(1))
        noisy.advance()
    err = np.array(n)[:, 1]  # the plant rests at 0: the sensor shows the noise alone
    assert abs(np.std(err) - 0.05) < 0.005 and abs(np.mean(err)) < 0.005


def test_actuator_limits_clamp_and_count(servo):
    plant = PlantSimulator(servo, actuator_limits={"u": (-1.0, 2.0)})
    plant.measure()
    plant.actuate(np.array([5.0]))
    assert plant.yd[0] == 2.0 and plant.actuator_saturations == 1
    plant.actuate(np.array([-0.5]))
    assert plant.yd[0] == -0.5 and plant.actuator_saturations == 1


def test_bad_options_name_the_problem(servo):
    with pytest.raises(PlantError, match="'nope'.*not sensors"):
        PlantSimulator(servo, sensors=Sensors(noise={"nope": 1.0}))
    with pytest.raises(PlantError, match="'w'.*not a command"):
        PlantSimulator(servo, actuator_limits={"w": (0, 1)})
    with pytest.raises(PlantError, match="integer multiple"):
        PlantSimulator(servo, period=0.0015, dt=0.001)
    with pytest.raises(PlantError, match="plant engine 'c' is not 'compiled' or 'python'"):
        PlantSimulator(servo, engine="c")


def test_pacer_catch_up_and_skip_policies():
    for policy in ("catch-up", "skip"):
        pacer = Pacer(0.002, policy)
        for k in range(6):
            pacer.wait()
            if k == 1:
                time.sleep(0.009)  # more than four periods late
            pacer.done()
        assert pacer.misses >= 1
        assert len(pacer.wake_latency) == 6 and pacer.wake_latency.min_ns >= 0
        if policy == "skip":
            assert pacer.skipped >= 4 and pacer.k == 6 + pacer.skipped
        else:
            assert pacer.skipped == 0 and pacer.k == 6


def _servo_measuring(system, measured):
    """The servo loop with ``theta_meas = measured(theta, w, u)``."""
    import casadi as ca

    from mbd.system import Continuous, System

    cont = system.continuous
    th, w, u = ca.SX.sym("theta"), ca.SX.sym("w"), ca.SX.sym("u")
    p = ca.SX.sym("p", len(system.parameters))
    plant = Continuous.from_sx(
        states=list(cont.states),
        inputs=list(cont.inputs),
        outputs=list(cont.outputs),
        x=[th, w],
        u=[u],
        p=[p[i] for i in range(p.numel())],
        xdot=list(ca.vertsplit(cont.f(ca.vertcat(th, w), u, p))),
        y=[measured(th, w, u), w],
    )
    return System(
        "servo_feedthrough",
        parameters=list(system.parameters),
        continuous=plant,
        discrete=system.discrete,
        metadata=dict(system.metadata),
    )


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_measurement_with_feedthrough_sees_the_new_commands(servo, engine):
    """A real-time session applies the newest commands, then measures: the plant skips
    re-evaluating its outputs after new commands only when they cannot read them.  With a
    direct feedthrough (also through a condition only) the measurement is the formula's
    at the new command, and the lock-step order still equals MIL bit for bit."""
    import casadi as ca

    from mbd.hil.plant import _outputs_read_commands

    assert not _outputs_read_commands(servo)
    loops = {
        "sum": (lambda th, w, u: th + 1e-3 * u, lambda th, u: th + 1e-3 * u),
        "condition": (
            lambda th, w, u: ca.if_else(u > 1.0, th, 0.9 * th),
            lambda th, u: th if u > 1.0 else 0.9 * th,
        ),
    }
    commands = np.random.default_rng(1).uniform(-3.0, 3.0, 200)
    for name, (measured, formula) in loops.items():
        system = _servo_measuring(servo, measured)
        assert _outputs_read_commands(system), name
        plant = PlantSimulator(system, engine=engine)
        for u in commands:  # the real-time order: actuate, measure, advance
            plant.actuate([u])
            assert plant.measure()[1] == formula(plant.x[0], u), name
            plant.advance()
        trace = _closed_loop(system, PlantSimulator(system, engine=engine), 300)
        mil = simulate(system, 0.3)
        for signal in ("theta_meas", "u", "theta"):
            np.testing.assert_array_equal(trace[signal], mil[signal][:300], err_msg=name)


def test_a_compiled_period_is_the_python_engines_actuate_measure_advance(servo):
    """One C call per period on the compiled engine against the reference (CasADi's
    virtual machine and numpy.clip, step by step): the same measurements, trace,
    saturation count and held commands, bit for bit, over more periods than one block of
    recorded rows and one window of the input table, forgetting rows as a session does."""
    ts = np.linspace(0.0, 6.0, 601)
    inputs = {"theta_ref": (ts, np.sin(3 * ts))}
    limits = {"u": (-1.5, 2.0)}
    commands = np.random.default_rng(3).uniform(-3.0, 3.0, 5000)
    commands[::97] = 0.0
    commands[1::97] = -0.0
    commands[2::97] = 2.0  # on the bound: not a saturation
    compiled = PlantSimulator(servo, inputs=inputs, actuator_limits=limits)
    python = PlantSimulator(servo, inputs=inputs, actuator_limits=limits, engine="python")
    got = [compiled.run_period([u]) for u in commands[:1500]]
    want = []
    for u in commands[:1500]:
        python.actuate([u])
        want.append(python.measure())
        python.advance()
    np.testing.assert_array_equal(np.array(got), np.array(want))
    a, b = compiled.trace(), python.trace()
    assert len(a.t) == 1500 > 1024  # two blocks of rows
    for name in b.signals:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    for plant in (compiled, python):  # then as a session that does not keep the trace
        for u in commands[1500:]:
            plant.run_period([u])
            plant.forget_rows()
    assert compiled.step_index == python.step_index == 5000 > 4096  # two input windows
    assert compiled.first_row == python.first_row == 4999
    np.testing.assert_array_equal(compiled.last_row(), python.last_row())
    np.testing.assert_array_equal(compiled.x, python.x)
    np.testing.assert_array_equal(compiled.yd, python.yd)
    expected = np.count_nonzero(np.clip(commands, -1.5, 2.0) != commands)
    assert compiled.actuator_saturations == python.actuator_saturations == expected


def test_compiled_actuator_limits_are_numpys_clip_on_every_edge_value(servo):
    """The clip in C against numpy.clip with array bounds (the reference, the Python
    engine's; numpy's scalar-bound loop keeps -0.0 at a bound of 0.0, its array loop gives
    the bound): NaN stays NaN and counts, an infinite command takes the bound, a command
    on the bound is not a saturation."""
    edges = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e308, -1e-320, 2.0, 0.5, -3.0]
    for lo, hi in ((0.0, 2.0), (-1.0, 0.0), (-np.inf, np.inf), (0.5, 0.5)):
        limits = {"u": (lo, hi)} if np.isfinite(lo) else {}
        plant = PlantSimulator(servo, actuator_limits=limits)
        count = 0
        for v in edges:
            plant.actuate([v])
            want = np.clip(np.array([v]), np.array([lo]), np.array([hi]))
            count += int(np.count_nonzero(want != np.array([v])))
            np.testing.assert_array_equal(plant.yd, want, err_msg=f"{v} in [{lo}, {hi}]")
            assert np.signbit(plant.yd[0]) == np.signbit(want[0]), (v, lo, hi)
            assert plant.actuator_saturations == count, (v, lo, hi)


def test_a_non_finite_state_in_a_compiled_period_is_the_python_engines(servo):
    """An infinite command with no actuator limit reaches the state in the first step on
    both engines: the same error, the same recorded row, the NaN command counted alike."""
    for command in (np.inf, np.nan):
        traces = []
        for engine in ("compiled", "python"):
            plant = PlantSimulator(servo, engine=engine)
            plant.run_period([0.0])
            with pytest.raises(SimulationError, match="non-finite at t = 0.002 s"):
                plant.run_period([command])
            assert plant.step_index == 2 and plant.actuator_saturations == int(command != command)
            traces.append(plant.trace())
        for name in traces[1].signals:
            np.testing.assert_array_equal(traces[0][name], traces[1][name], err_msg=name)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_time_series_input_follows_mil_bit_for_bit(servo, engine):
    """A reference with a jump (a repeated time), breakpoints on step times and between
    them, a NaN-free table that ends before the run: the compiled period interpolates it
    itself (numpy.interp's rules), the Python engine through its table; both equal MIL."""
    ts = np.array([0.0, 0.01, 0.0105, 0.05, 0.05, 0.0733, 0.12])
    vs = np.array([0.0, 0.2, 0.25, 0.25, 1.0, -0.5, 0.7])
    inputs = {"theta_ref": (ts, vs)}
    plant = PlantSimulator(servo, engine=engine, inputs=inputs)
    trace = _closed_loop(servo, plant, 150)
    mil = simulate(servo, 0.15, inputs=inputs)
    n = len(trace.t)
    assert n == 150
    for name in ("theta_ref", "theta", "u"):
        np.testing.assert_array_equal(trace[name], mil[name][:n], err_msg=name)
    assert trace["theta_ref"][-1] == 0.7 and 1.0 in trace["theta_ref"]  # held after its end
