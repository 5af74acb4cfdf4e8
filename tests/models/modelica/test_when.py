"""``when`` clauses, ``pre``, ``reinit`` and discrete variables imported from Modelica onto
the events of :mod:`mbd.events`, checked against analytic solutions and against the
same model written with mbd's own event API."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from mbd.cli import main
from mbd.models.hybrid import bouncing_ball
from mbd.models.modelica import ModelicaError, UnsupportedConstruct, import_class
from mbd.models.modelica.importer import modelica_result
from mbd.simulation import simulate

BALL = """\
model Ball
  parameter Real e = 0.8 "coefficient of restitution";
  parameter Real g = 9.81;
  parameter Real h0 = 1 "drop height";
  Real h(start = h0, fixed = true);
  Real v(start = 0, fixed = true);
  Integer n(start = 0, fixed = true) "impacts so far";
  discrete Real t_impact(start = -1, fixed = true) "time of the last impact";
equation
  der(h) = v;
  der(v) = -g;
  when h <= 0 then
    reinit(v, -e*pre(v));
    n = pre(n) + 1;
    t_impact = time;
  end when;
  annotation(experiment(StopTime = 3));
end Ball;
"""

#: Trapezoid's period counter (Modelica.Blocks.Sources, MSL 4.1.0): an initial algorithm
#: sets the discrete start values, a when-equation with pre() counts the periods.
SAWTOOTH = """\
model Saw
  parameter Real period = 0.3;
  parameter Real startTime = -0.1;
  Integer count;
  discrete Real T_start;
  Real y;
initial algorithm
  count := integer((time - startTime)/period);
  T_start := startTime + count*period;
equation
  when time >= (pre(count) + 1)*period + startTime then
    count = pre(count) + 1;
    T_start = time;
  end when;
  y = if time < T_start + 0.5*period then 1 else 0;
end Saw;
"""


def _mo(tmp_path, text: str, name: str) -> str:
    path = tmp_path / f"{name}.mo"
    path.write_text(textwrap.dedent(text))
    return f"{path}:{name}"


def _impacts(h0: float, e: float, g: float, n: int) -> list[float]:
    """Impact instants of a ball dropped from rest: t1 = sqrt(2 h0 / g), then flights of
    2 e^k v1 / g (v1 = g t1)."""
    t, v, out = math.sqrt(2 * h0 / g), math.sqrt(2 * g * h0), []
    for _ in range(n):
        out.append(t)
        v *= e
        t += 2 * v / g
    return out


def test_bouncing_ball_meets_the_analytic_impacts_and_mbds_own_model(tmp_path):
    system = import_class(_mo(tmp_path, BALL, "Ball"))
    assert [s.name for s in system.states][:3] == ["h", "v", "t_impact"]
    res = simulate(system, 3.0, dt=0.01, method="dop853", rtol=1e-10, atol=1e-12)
    fired = [ev.t for ev in res.events if "n" in ev.line() and "reinit v" in ev.line()]
    expected = _impacts(1.0, 0.8, 9.81, len(fired))
    assert len(fired) == 6
    np.testing.assert_allclose(fired, expected, atol=1e-6)
    # the counter and the discrete Real keep their values between events
    final = {k: res.signals[k][-1] for k in ("n", "t_impact")}
    assert final == {"n": 6.0, "t_impact": pytest.approx(expected[-1], abs=1e-6)}
    before = res.t < expected[0]
    assert np.all(res["n"][before] == 0) and np.all(res["t_impact"][before] == -1)
    # mbd's own bouncing ball (written with the event IR by hand) on the same grid
    own = simulate(bouncing_ball(1.0, 0.8, 9.81), 3.0, dt=0.01, method="dop853",
                   rtol=1e-10, atol=1e-12)  # fmt: skip
    theirs = [ev.t for ev in own.events if ev.kind == "state"]
    np.testing.assert_allclose(fired, theirs[: len(fired)], atol=1e-6)
    np.testing.assert_allclose(res["h"], own["h"], atol=1e-6)
    np.testing.assert_allclose(res["v"], own["v"], atol=1e-6)
    # recorded under their Modelica names; the fired flags and relations are internal
    assert set(modelica_result(system, res).signals) == {"h", "v", "n", "t_impact"}


def test_an_initial_algorithm_and_pre_count_periods_as_the_trapezoid_does(tmp_path):
    system = import_class(_mo(tmp_path, SAWTOOTH, "Saw"))
    res = simulate(system, 1.0, dt=0.001, method="dop853", rtol=1e-10, atol=1e-12)
    period, start = 0.3, -0.1
    # at t = 0: integer(0.1 / 0.3) = 0 periods, T_start = -0.1; then one per period
    assert res["count"][0] == 0 and res["T_start"][0] == pytest.approx(start)
    counts = [ev.t for ev in res.events if "count" in ev.line()]
    np.testing.assert_allclose(counts, [start + k * period for k in (1, 2, 3)], atol=1e-6)
    k = np.floor((res.t - start) / period)
    # a sample at an event instant may be taken on either side of it
    off = np.min(np.abs(res.t[:, None] - np.array(counts)[None, :]), axis=1) > 1e-6
    np.testing.assert_array_equal(res["count"][off], k[off])
    np.testing.assert_allclose(res["T_start"][off], (start + k * period)[off], atol=1e-6)
    phase = res.t - (start + k * period)
    away = off & (np.abs(phase - 0.5 * period) > 1e-6)  # the pulse's falling edges too
    np.testing.assert_array_equal(res["y"][away], (phase < 0.5 * period)[away].astype(float))


@pytest.mark.parametrize("h0", [1.0, 2.5])
def test_a_start_bound_to_a_parameter_follows_set(tmp_path, h0, capsys):
    """``h(start = h0)``: ``--set h0=...`` moves the initial state and so the impacts."""
    spec = _mo(tmp_path, BALL, "Ball")
    out = tmp_path / "ball.csv"
    args = ["simulate", spec, "--stop", "2", "--dt", "0.001", "--out", str(out)]
    assert main([*args, "--set", f"h0={h0}"]) == 0, capsys.readouterr().err
    header, _, *rows = out.read_text().splitlines()
    table = np.array([[float(v) for v in r.split(",")] for r in rows])
    col = {n: k for k, n in enumerate(header.split(","))}
    t, h, n = table[:, 0], table[:, col["h"]], table[:, col["n"]]
    assert h[0] == pytest.approx(h0, abs=1e-12)
    first = _impacts(h0, 0.8, 9.81, 1)[0]
    np.testing.assert_allclose(h[t < first], h0 - 9.81 / 2 * t[t < first] ** 2, atol=1e-5)
    assert np.all(n[t < first - 1e-3] == 0) and n[np.searchsorted(t, first + 1e-3)] == 1
    system = import_class(spec, parameters={"h0": h0})
    assert system.states[0].start == h0 and system.parameter("h0").value == h0
    assert list(system.metadata["modelica"]["start_parameters"]["h"]) == ["h0"]
    with pytest.raises(ModelicaError, match="class Ball has no parameter 'h1' to set; its "):
        import_class(spec, parameters={"h1": h0})


#: A two-point controller with hysteresis written as friction elements write their modes:
#: the discrete variable defined at all times from its own pre().
THERMOSTAT = """\
model Thermo
  parameter Real Tlow = 19;
  parameter Real Thigh = 21;
  Real T(start = 20, fixed = true);
  Boolean on(start = true);
equation
  on = if pre(on) then T < Thigh else T < Tlow;
  der(T) = if on then 2 else -1;
end Thermo;
"""


def test_a_mode_defined_from_its_own_pre_switches_at_the_analytic_instants(tmp_path):
    system = import_class(_mo(tmp_path, THERMOSTAT, "Thermo"))
    res = simulate(system, 10.0, dt=0.01, method="dop853", rtol=1e-10, atol=1e-12)
    switched = [ev.t for ev in res.events if "modelica_pre_on" in ev.line()]
    # heating at 2 K/s from 20 to 21 K, then cooling at 1 K/s to 19, heating to 21, ...
    expected = sorted([0.5 + 3 * k for k in range(4)] + [2.5 + 3 * k for k in range(3)])
    np.testing.assert_allclose(switched, expected, atol=1e-6)
    phase = np.mod(res.t - 0.5, 3.0)
    analytic = np.where(res.t < 0.5, 20 + 2 * res.t,
                        np.where(phase < 2, 21 - phase, 19 + 2 * (phase - 2)))  # fmt: skip
    np.testing.assert_allclose(res["T"], analytic, atol=1e-6)


REFUSED = {
    # a plain when sample() is a sampled component now (test_sampled.py); combined with
    # a relation it would need a state event that fires the clause too
    "sample with a relation": (
        """\
        model M
          Real x(start = 1, fixed = true);
          Integer k(start = 0, fixed = true);
        equation
          der(x) = -x;
          when {sample(0, 0.1), x < 0.5} then
            k = pre(k) + 1;
          end when;
        end M;
        """,
        r"^\S*M\.mo:6: class M has a when-condition that combines sample\(\) with other",
    ),
    "vector condition": (
        """\
        model M
          Real x(start = 1, fixed = true);
          Integer k(start = 0, fixed = true);
        equation
          der(x) = -x;
          when {x < 0.5, x < 0.2} then
            k = pre(k) + 1;
          end when;
        end M;
        """,
        r"^\S*M\.mo:6: class M has the event condition .*any_rise",
    ),
    "integer() of a variable": (
        """\
        model M
          Real x(start = 1, fixed = true);
          Real y;
        equation
          der(x) = -x;
          y = integer(10*x);
        end M;
        """,
        r"^\S*M\.mo:6: `integer\(10 \* x\)` in class M reads variables, so integer\(\) ",
    ),
    "new value in a when-equation": (
        """\
        model M
          Real x(start = 1, fixed = true);
          Integer j(start = 0, fixed = true);
          Integer k(start = 0, fixed = true);
        equation
          der(x) = -x;
          when x < 0.5 then
            j = pre(j) + 1;
            k = j + 1;
          end when;
        end M;
        """,
        r"^\S*M\.mo:9: .*reads the new value of 'j'",
    ),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_unsupported_event_constructs_name_the_file_and_line(tmp_path, case, capsys):
    text, pattern = REFUSED[case]
    spec = _mo(tmp_path, text, "M")
    with pytest.raises(UnsupportedConstruct, match=pattern):
        import_class(spec)
    assert main(["info", spec]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "M.mo:" in err and "Traceback" not in err
