"""MIL simulation: integrator accuracy and order, inputs, hybrid sampling, CSV and plots."""

import csv

import casadi as ca
import numpy as np
import pytest

from mbd.simulation import SimulationError, simulate
from mbd.system import Continuous, Discrete, Parameter, Signal, System


def lag(stimuli=None):
    """x' = -a x + u, y = x."""
    x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    plant = Continuous.from_sx(
        states=[Signal("x", "m", start=1.0)], inputs=[Signal("u", "m/s", start=0.0)],
        outputs=[Signal("y", "m")], x=x, u=u, p=a, xdot=-a * x + u, y=x,
    )  # fmt: skip
    meta = {"stimuli": stimuli} if stimuli else {}
    return System("lag", parameters=[Parameter("a", 2.0, "1/s")], continuous=plant, metadata=meta)


def oscillator():
    x = ca.SX.sym("x", 2)
    w = ca.SX.sym("w")
    plant = Continuous.from_sx(
        states=[Signal("q", start=1.0), Signal("qd")], inputs=[], outputs=["q"],
        x=x, u=None, p=w, xdot=ca.vertcat(x[1], -w * w * x[0]), y=x[0],
    )  # fmt: skip
    return System("osc", parameters=[Parameter("w", 3.0)], continuous=plant)


def test_rk4_is_fourth_order_and_deterministic():
    sys = oscillator()
    errs = []
    for dt in (0.02, 0.01, 0.005):
        res = simulate(sys, 2.0, dt=dt)
        errs.append(abs(res["q"][-1] - np.cos(3.0 * 2.0)))
    assert 14 < errs[0] / errs[1] < 18 and 14 < errs[1] / errs[2] < 18
    a, b = simulate(sys, 1.0, dt=0.01), simulate(sys, 1.0, dt=0.01)
    assert np.array_equal(a["q"], b["q"]) and np.array_equal(a["qd"], b["qd"])


def test_cvodes_reaches_the_analytic_solution():
    res = simulate(oscillator(), 2.0, dt=0.05, method="cvodes", params={"w": 2.0})
    assert np.allclose(res["q"], np.cos(2.0 * res.t), atol=1e-9)


def test_input_forms_and_default_stimuli():
    sys = lag()
    t_end = 1.0
    # constant input: x = u/a + (1 - u/a) e^{-a t}
    res = simulate(sys, t_end, dt=1e-3, inputs={"u": 4.0}, method="cvodes")
    assert np.allclose(res["y"], 2.0 + (1 - 2.0) * np.exp(-2.0 * res.t), atol=1e-9)
    assert np.array_equal(res["u"], np.full_like(res.t, 4.0))
    series = ([0.0, 0.5, 1.0], [0.0, 1.0, 3.0])
    res = simulate(sys, t_end, dt=0.1, inputs={"u": series})
    assert np.allclose(res["u"], np.interp(res.t, *series))
    res = simulate(sys, t_end, dt=0.1, inputs={"u": lambda t: np.sin(t)})
    assert np.allclose(res["u"], np.sin(res.t))
    stim = lag({"u": {"t": [0.0, 1.0], "value": [1.0, 2.0]}})
    assert np.allclose(simulate(stim, t_end, dt=0.1)["u"], 1.0 + np.linspace(0, 1, 11))
    with pytest.raises(SimulationError, match=r"no input\(s\) \['v'\]"):
        simulate(sys, 1.0, inputs={"v": 1.0})
    with pytest.raises(SimulationError, match="non-decreasing"):
        simulate(sys, 1.0, inputs={"u": ([1.0, 0.0], [0.0, 1.0])})
    with pytest.raises(SimulationError, match="stop time"):
        simulate(sys, -1.0)


def test_initial_state_and_parameter_overrides():
    sys = lag()
    res = simulate(sys, 1.0, dt=1e-3, x0={"x": 3.0}, params={"a": 1.0}, method="cvodes")
    assert np.allclose(res["y"], 3.0 * np.exp(-res.t), atol=1e-9)
    with pytest.raises(SimulationError, match="no state 'q'"):
        simulate(sys, 1.0, x0={"q": 1.0})


def sample_and_hold(Ts):
    """Plant: a clock c' = 1 and h' = held; controller: held = sampled clock (ZOH)."""
    x = ca.SX.sym("x", 2)
    held = ca.SX.sym("held")
    plant = Continuous.from_sx(
        states=["c", "h"], inputs=["held"], outputs=["clock"],
        x=x, u=held, p=None, xdot=ca.vertcat(1.0, held), y=x[0],
    )  # fmt: skip
    z, clock = ca.SX.sym("z"), ca.SX.sym("clock")
    ctrl = Discrete.from_sx(
        Ts=Ts, states=["n"], inputs=["clock"], outputs=["held"],
        z=z, u=clock, p=None, z_next=z + 1, y=clock,
    )  # fmt: skip
    return System("sah", continuous=plant, discrete=ctrl, outputs=["clock", "held"])


def test_hybrid_sampling_holds_controller_outputs():
    Ts, dt = 0.1, 0.01
    res = simulate(sample_and_hold(Ts), 1.0, dt=dt)
    t = res.t
    k = np.floor(t / Ts + 1e-9)
    assert np.allclose(res["held"], k * Ts, atol=1e-12)  # the clock sampled at t_k, held
    assert np.allclose(res["n"], k)  # the sample counter z_k
    # h integrates the staircase: sum of whole steps plus the current partial one
    h_ref = Ts * Ts * k * (k - 1) / 2 + k * Ts * (t - k * Ts)
    assert np.allclose(res["h"], h_ref, atol=1e-12)
    with pytest.raises(SimulationError, match="integer multiple"):
        simulate(sample_and_hold(Ts), 1.0, dt=0.03)


def test_csv_and_png(tmp_path):
    res = simulate(lag(), 0.5, dt=0.1, inputs={"u": 1.5})
    path = res.to_csv(tmp_path / "run.csv")
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["time", "x", "y", "u"] and rows[1] == ["s", "m", "m", "m/s"]
    data = np.array(rows[2:], dtype=float)
    assert np.array_equal(data[:, 0], res.t) and np.array_equal(data[:, 2], res["y"])
    png = res.plot(tmp_path / "run.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.hostile
def test_streamed_csv_equals_the_in_memory_result_written_afterwards(tmp_path):
    sys_ = sample_and_hold(0.1)
    full = simulate(sys_, 1.0, dt=0.01)
    ref = full.to_csv(tmp_path / "ref.csv")
    streamed = simulate(sys_, 1.0, dt=0.01, stream_to=tmp_path / "stream.csv")
    assert (tmp_path / "stream.csv").read_bytes() == ref.read_bytes()
    assert streamed.meta["rows"] == 101 and streamed.t.tolist() == [full.t[-1]]
    assert streamed["held"][0] == full["held"][-1]


@pytest.mark.hostile
def test_an_output_step_records_every_kth_step_of_the_same_run():
    sys_ = sample_and_hold(0.1)
    full = simulate(sys_, 1.0, dt=0.01)
    coarse = simulate(sys_, 1.0, dt=0.01, output_step=0.05)
    assert np.array_equal(coarse.t, full.t[::5])
    for name in full.signals:
        assert np.array_equal(coarse[name], full[name][::5]), name
    with pytest.raises(SimulationError, match="not a positive multiple"):
        simulate(sys_, 1.0, dt=0.01, output_step=0.015)


@pytest.mark.hostile
def test_sizes_are_estimated_before_anything_is_allocated(tmp_path):
    from mbd.budget import TooLarge
    from mbd.simulation import result_size

    size = result_size(lag(), 1e9, 1e-3)
    assert size.rows == 10**12 + 1 and size.columns == 3
    assert size.memory_bytes == 8.0 * (10**12 + 1) * 4
    with pytest.raises(TooLarge, match="TiB"):
        simulate(lag(), 1e9, dt=1e-3)
    with pytest.raises(TooLarge, match="free on its file system"):
        simulate(lag(), 1e12, dt=1e-3, stream_to=tmp_path / "x.csv")
    with pytest.raises(SimulationError, match="more than any run can take"):
        simulate(lag(), 1.0, dt=1e-300)


@pytest.mark.hostile
def test_ctrl_c_keeps_the_rows_simulated_until_then(tmp_path):
    from mbd.simulation import SimulationInterrupted

    def pressed_at_half(t):
        if t >= 0.5:
            raise KeyboardInterrupt
        return 1.0

    full = simulate(lag(), 1.0, dt=0.01, inputs={"u": 1.0})
    with pytest.raises(SimulationInterrupted) as stop:
        simulate(lag(), 1.0, dt=0.01, inputs={"u": pressed_at_half})
    part = stop.value.result
    n = part.t.size
    assert 45 <= n <= 50 and np.array_equal(part.t, full.t[:n])
    assert np.array_equal(part["y"], full["y"][:n])
    with pytest.raises(KeyboardInterrupt):  # streamed: the file keeps the rows
        simulate(lag(), 1.0, dt=0.01, inputs={"u": pressed_at_half}, stream_to=tmp_path / "p.csv")
    rows = (tmp_path / "p.csv").read_text().splitlines()[2:]
    assert [float(r.split(",")[0]) for r in rows] == full.t[: len(rows)].tolist()
    assert len(rows) >= 45


def test_a_state_and_an_output_of_the_same_name_are_one_column_holding_the_output(tmp_path):
    """The grid is ``k * dt`` exactly, and an output named like a state replaces the
    state's value in its column, in memory and streamed alike."""
    x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    plant = Continuous.from_sx(
        states=[Signal("x", "m", start=1.0)], inputs=[Signal("u", "m/s", start=0.0)],
        outputs=[Signal("x", "m"), Signal("y", "m")], x=x, u=u, p=a,
        xdot=-a * x + u, y=ca.vertcat(2 * x, x),
    )  # fmt: skip
    twice = System("twice", parameters=[Parameter("a", 2.0, "1/s")], continuous=plant)
    res = simulate(twice, 1.0, dt=0.01)
    assert list(res.signals) == ["x", "y", "u"]
    assert np.array_equal(res.t, np.arange(101) * 0.01)
    assert np.array_equal(res["x"], 2 * res["y"])  # doubling is exact
    assert abs(res["y"][-1] - np.exp(-2.0)) < 1e-9  # x' = -2 x, x(0) = 1
    simulate(twice, 1.0, dt=0.01, stream_to=tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_bytes() == res.to_csv(tmp_path / "m.csv").read_bytes()
